//! Drawing one screen of `smiarc top` (ratatui).

use super::history::History;
use super::snapshot::state_name;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Gauge, Paragraph, Row, Sparkline, Table};
use ratatui::Frame;
use smiarc_contract::health::{name_of, StackHealth};
use smiarc_contract::messages::role;

/// What the screen shows besides the message.
pub struct Scene<'a> {
    pub prefix: &'a str,
    pub health: Option<&'a StackHealth>,
    pub history: &'a History,
    /// Seconds since the last health message (None: none yet).
    pub silent_s: Option<f64>,
}

pub fn draw(f: &mut Frame, s: &Scene) {
    let Some(h) = s.health else {
        let msg = format!(
            "smiarc top: prefix `{}`: no health message yet (no stack runs there, or it is starting) (q quits)",
            s.prefix
        );
        f.render_widget(Paragraph::new(msg).block(Block::default().borders(Borders::ALL)), f.area());
        return;
    };
    let p = h.p as usize;
    let rows = Layout::vertical([
        Constraint::Length(3),
        Constraint::Length(6),
        Constraint::Length(5),
        Constraint::Length(p as u16 + 3),
        Constraint::Min(4),
        Constraint::Length(1),
    ])
    .split(f.area());
    header(f, rows[0], s, h);
    processes(f, rows[1], h, s.silent_s.unwrap_or(0.0));
    stack(f, rows[2], h);
    bounds(f, rows[3], h);
    sparklines(f, rows[4], s.history, h);
    f.render_widget(Paragraph::new("q quit · l list stacks").style(Style::default().fg(Color::DarkGray)), rows[5]);
}

fn header(f: &mut Frame, area: Rect, s: &Scene, h: &StackHealth) {
    let mode = if h.mode == 1 { "lockstep" } else { "realtime" };
    let stale = match s.silent_s {
        Some(x) if x > 1.0 => format!("  (no health for {x:.0} s: stack ended?)"),
        _ => String::new(),
    };
    let title = format!(
        " smiarc top · {} · run {} · {mode} · {:.0} Hz control · rate {:.0} Hz{stale} ",
        s.prefix,
        h.header.run_id,
        1.0 / h.control_period_s,
        h.rate_hz
    );
    let ratio = if h.duration_s > 0.0 { (h.t / h.duration_s).clamp(0.0, 1.0) } else { 0.0 };
    let g = Gauge::default()
        .block(Block::default().borders(Borders::ALL).title(title))
        .gauge_style(Style::default().fg(Color::Green))
        .ratio(ratio)
        .label(format!("t = {:.2} s of {:.1} s", h.t, h.duration_s));
    f.render_widget(g, area);
}

/// The processes; `age_s`: how old the health message is (a stack that ended is heard of
/// no more).
fn processes(f: &mut Frame, area: Rect, h: &StackHealth, age_s: f64) {
    let rows = h.roles.iter().map(|r| {
        let silent = if r.silent_ns == u64::MAX {
            "never".to_string()
        } else {
            format!("{:.1} s ago", r.silent_ns as f64 / 1e9 + age_s)
        };
        let color = match state_name(r) {
            "running" | "finished" => Color::Green,
            "failed" | "safe-stopped" => Color::Red,
            _ => Color::Yellow,
        };
        Row::new(vec![
            Span::raw(role::name(r.role)),
            Span::raw(r.pid.to_string()),
            Span::styled(state_name(r), Style::default().fg(color)),
            Span::raw(silent),
        ])
    });
    let t =
        Table::new(rows, [Constraint::Length(12), Constraint::Length(9), Constraint::Length(14), Constraint::Min(12)])
            .header(
                Row::new(["process", "pid", "state", "last heard"])
                    .style(Style::default().add_modifier(Modifier::BOLD)),
            )
            .block(Block::default().borders(Borders::ALL).title(" processes "));
    f.render_widget(t, area);
}

fn stack(f: &mut Frame, area: Rect, h: &StackHealth) {
    let pct = |n: u64| if h.sample_k > 0 { 100.0 * n as f64 / h.sample_k as f64 } else { 0.0 };
    let lines = vec![
        Line::from(format!(
            "since the start: late periods {} ({:.2} %)  on the horizon {}  safe stops {} ({} periods)  samples lost {}",
            h.late_periods,
            pct(h.late_periods),
            h.periods_on_horizon,
            h.safe_stops,
            h.periods_in_safe_stop,
            h.samples_lost
        )),
        Line::from(super::text::latency_line(h)),
        Line::from(format!(
            "since the start: identifier {} bounds, {} OBE updates, {} divergences",
            h.bounds_received, h.obe_updates, h.obe_divergences
        )),
    ];
    f.render_widget(
        Paragraph::new(lines).block(
            Block::default()
                .borders(Borders::ALL)
                .title(" stack: counts since the start, latency over the last 100 ms "),
        ),
        area,
    );
}

/// One parameter's bar on the scale of ρ̂(0): ░ outside ρ̂, █ ρ̂, [ ] β where on the scale,
/// ◆ θ̂, │ the true value.
fn bar(h: &StackHealth, i: usize, width: usize) -> Vec<Span<'static>> {
    let (lo, hi) = (h.rho_l0[i], h.rho_u0[i]);
    let at = |v: f64| -> Option<usize> {
        let x = (v - lo) / (hi - lo).max(1e-300);
        (v.is_finite() && (0.0..=1.0).contains(&x)).then(|| ((x * (width - 1) as f64).round() as usize).min(width - 1))
    };
    let (rl, ru) = (at(h.rho_l[i]).unwrap_or(0), at(h.rho_u[i]).unwrap_or(width - 1));
    let mut cells: Vec<(char, Color)> =
        (0..width).map(|j| if j >= rl && j <= ru { ('█', Color::Green) } else { ('░', Color::DarkGray) }).collect();
    for (v, ch) in [(h.beta_l[i], '['), (h.beta_u[i], ']')] {
        if let Some(j) = at(v) {
            cells[j] = (ch, Color::Yellow);
        }
    }
    if let Some(j) = at(h.theta_hat[i]) {
        cells[j] = ('◆', Color::Cyan);
    }
    if let Some(j) = at(h.theta_true[i]) {
        cells[j] = ('│', Color::Red);
    }
    cells.into_iter().map(|(c, col)| Span::styled(c.to_string(), Style::default().fg(col))).collect()
}

fn bounds(f: &mut Frame, area: Rect, h: &StackHealth) {
    let width = (area.width as usize).saturating_sub(72).clamp(10, 60);
    let lines: Vec<Line> = (0..h.p as usize)
        .map(|i| {
            let unit = name_of(&h.units[i]);
            let mut spans = vec![Span::raw(format!("{:<6} {:<6} ", name_of(&h.names[i]), unit))];
            spans.extend(bar(h, i, width));
            let t = if h.theta_true[i].is_finite() { format!("{:.4}", h.theta_true[i]) } else { "?".into() };
            spans.push(Span::raw(format!(
                " θ̂ {:.4} ρ̂ [{:.4}, {:.4}] β [{:.3}, {:.3}] true {t}",
                h.theta_hat[i], h.rho_l[i], h.rho_u[i], h.beta_l[i], h.beta_u[i]
            )));
            Line::from(spans)
        })
        .collect();
    let title = " bounds on the scale of ρ̂(0): █ ρ̂  [ ] β  ◆ θ̂  │ true ";
    f.render_widget(Paragraph::new(lines).block(Block::default().borders(Borders::ALL).title(title)), area);
}

fn sparklines(f: &mut Frame, area: Rect, hist: &History, h: &StackHealth) {
    let halves = Layout::vertical([Constraint::Percentage(50), Constraint::Percentage(50)]).split(area);
    let w = halves[0].width.saturating_sub(2) as usize;
    let last_e = hist.e_abs.back().copied().unwrap_or(f64::NAN);
    let e = History::bars(&hist.e_abs, w, true, h.u_max);
    let u = History::bars(&hist.u, w, false, h.u_max);
    let te = format!(" |e| (log, 1e-8 m .. max), now {last_e:.2e} m ");
    let tu = format!(" u in [−{0}, {0}] N, now {1:.2} N ", h.u_max, h.u_last);
    let se = Sparkline::default().block(Block::default().borders(Borders::ALL).title(te)).data(&e).max(100);
    let su = Sparkline::default().block(Block::default().borders(Borders::ALL).title(tu)).data(&u).max(100);
    f.render_widget(se.style(Style::default().fg(Color::Magenta)), halves[0]);
    f.render_widget(su.style(Style::default().fg(Color::Blue)), halves[1]);
}
