//! One health message as text (`smiarc top --once` without `--json`): what the live view
//! shows, for a terminal or a log, in SI units; a value that is not known is "—".

use super::snapshot::state_name;
use smiarc_contract::health::{name_of, LatencyWindow, StackHealth};
use smiarc_contract::messages::role;
use std::fmt::Write;

/// The latency line of the last 100 ms (round trip and controller step), as the text
/// snapshot and the live view both show it.
pub fn latency_line(h: &StackHealth) -> String {
    let (rt, c) = (&h.round_trip, &h.compute);
    format!(
        "last 100 ms: round trip (sample → command) µs p50 {} p90 {} p99 {} max {}; controller step µs p50 {} p99 {}",
        us(rt, rt.p50),
        us(rt, rt.p90),
        us(rt, rt.p99),
        us(rt, rt.max),
        us(c, c.p50),
        us(c, c.p99)
    )
}

/// A latency window's percentile `v`, µs ("—" for an empty window).
fn us(w: &LatencyWindow, v: u64) -> String {
    if w.count == 0 {
        "—".into()
    } else {
        format!("{:.1}", v as f64 / 1e3)
    }
}

/// A number with `prec` decimals, "—" where not finite.
fn num(v: f64, prec: usize) -> String {
    if v.is_finite() {
        format!("{v:.prec$}")
    } else {
        "—".into()
    }
}

/// A length in scientific notation, "—" where not finite.
fn sci(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2e}")
    } else {
        "—".into()
    }
}

/// The snapshot as lines of text (each ends with a newline).
pub fn to_text(prefix: &str, h: &StackHealth) -> String {
    let mut s = String::new();
    let mode = if h.mode == 1 { "lockstep" } else { "realtime" };
    let _ = writeln!(
        s,
        "stack `{prefix}` · run {} · {mode} · {:.0} Hz control · rate {:.0} Hz · t = {:.2} s of {:.1} s",
        h.header.run_id,
        1.0 / h.control_period_s,
        h.rate_hz,
        h.t,
        h.duration_s
    );
    for r in &h.roles {
        let heard = if r.silent_ns == u64::MAX {
            "never heard".to_string()
        } else {
            format!("heard {:.1} s ago", r.silent_ns as f64 / 1e9)
        };
        let _ = writeln!(s, "  {:<11} pid {:<8} {:<13} {heard}", role::name(r.role), r.pid, state_name(r));
    }
    let pct = if h.sample_k > 0 { 100.0 * h.late_periods as f64 / h.sample_k as f64 } else { 0.0 };
    let _ = writeln!(
        s,
        "since the start: late periods {} ({pct:.2} %), on the horizon {}, safe stops {} ({} periods), samples lost {}",
        h.late_periods, h.periods_on_horizon, h.safe_stops, h.periods_in_safe_stop, h.samples_lost
    );
    let _ = writeln!(
        s,
        "since the start: identifier {} bounds, {} OBE updates, {} divergences",
        h.bounds_received, h.obe_updates, h.obe_divergences
    );
    let _ = writeln!(s, "{}", latency_line(h));
    let _ =
        writeln!(s, "last 100 ms: max |e| {} m, u now {} N (|u| ≤ {} N)", sci(h.e_abs_max), num(h.u_last, 2), h.u_max);
    for i in 0..(h.p as usize).min(h.names.len()) {
        let _ = writeln!(
            s,
            "  {:<6} {:<6} θ̂ {}  ρ̂ [{}, {}]  β [{}, {}]  true {}",
            name_of(&h.names[i]),
            name_of(&h.units[i]),
            num(h.theta_hat[i], 4),
            num(h.rho_l[i], 4),
            num(h.rho_u[i], 4),
            num(h.beta_l[i], 3),
            num(h.beta_u[i], 3),
            num(h.theta_true[i], 4)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use smiarc_contract::health::name_bytes;

    #[test]
    fn text_names_every_process_count_and_parameter() {
        let mut h = StackHealth { control_period_s: 1e-3, rate_hz: 998.0, p: 1, samples_lost: 3, ..Default::default() };
        h.roles[0].role = role::PLANT;
        h.roles[0].silent_ns = 2_000_000;
        h.roles[1].role = role::CONTROLLER;
        h.roles[1].silent_ns = u64::MAX;
        h.names[0] = name_bytes("M");
        h.units[0] = name_bytes("kg");
        h.theta_hat[0] = 0.5;
        h.theta_true[0] = f64::NAN;
        let t = to_text("axis1", &h);
        assert!(t.starts_with("stack `axis1`") && t.contains("1000 Hz control · rate 998 Hz"), "{t}");
        assert!(t.contains("plant") && t.contains("heard 0.0 s ago") && t.contains("never heard"), "{t}");
        assert!(t.contains("samples lost 3") && t.contains("round trip (sample → command) µs p50 —"), "{t}");
        assert!(t.contains("M      kg     θ̂ 0.5000") && t.contains("true —"), "{t}");
        assert!(serde_json::from_str::<serde_json::Value>(&t).is_err(), "text, not JSON: {t}");
    }
}
