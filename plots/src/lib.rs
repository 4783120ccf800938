//! The figures of a smiarc run, as PNG files:
//!
//! * [`fig1`] — the paper's Fig. 1: tracking error e(t) (linear), |e|(t) on a log scale, and
//!   the input u(t) with ±u_max, with the applied force where it differs from the command
//!   (a safe stop, a drive fault);
//! * [`fig2`] — the paper's Fig. 2: one panel per parameter with θ̂, the controller's bounds
//!   ρ̂_l / ρ̂_u (for controllers that have them: not `pid`), the SMI bounds β_l / β_u and
//!   the true value;
//! * [`latency`] — latency against percentile (log 1/(1−q) axis) from a stack run's `.hgrm`
//!   tables, each series its own colour and dash pattern ([`series_style`]);
//! * [`overlay`] — |e|(t) of several runs on one log chart;
//! * [`beta_history`] — the SMI bounds β over time (`smiarc identify --plot`).
//!
//! Text is drawn with plotters' pure-Rust `ab_glyph` path and DejaVu Sans, embedded in the
//! binary (`assets/fonts/`), so no system font is needed. Traces are decimated (min/max per
//! pixel column) before drawing; [`render_run`] draws everything a run folder allows.

mod beta;
pub mod data;
mod decimate;
mod fig2;
mod input;
pub mod series_style;

pub use beta::{beta_history, BetaHistory};
pub use data::{parse_hgrm, read_hgrm, DataError, HgrmPoint, RunInfo, Trace};
pub use decimate::minmax;
pub use fig2::{controller_has_estimate, fig2};

use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt;
use std::path::{Path, PathBuf};

/// Figure sizes in pixels (width, height).
pub const FIG1_SIZE: (u32, u32) = (1200, 1000);
pub const FIG2_SIZE: (u32, u32) = (1200, 900);
pub const LATENCY_SIZE: (u32, u32) = (1100, 650);
pub const OVERLAY_SIZE: (u32, u32) = (1200, 650);

/// File names in a run folder.
pub const FIG1_FILE: &str = "fig1.png";
pub const FIG2_FILE: &str = "fig2.png";
pub const LATENCY_FILE: &str = "latency.png";
pub const OVERLAY_FILE: &str = "overlay.png";

/// The latency tables a stack run leaves, with their legend text.
pub const LATENCY_TABLES: &[(&str, &str)] = &[
    ("plant_round_trip", "plant round trip (sample sent → command received)"),
    ("sample_to_command", "controller: sample stamp → command sent"),
    ("controller_compute", "controller compute"),
    ("plant_wake_late", "plant wake-up lateness"),
];

/// Points per series after decimation (two per bucket).
const BUCKETS: usize = 1500;

/// A plotting failure, as one line of text.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotError(String);

impl PlotError {
    pub fn new(msg: impl Into<String>) -> Self {
        PlotError(msg.into())
    }
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PlotError {}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for PlotError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        PlotError(format!("drawing failed: {e}"))
    }
}

const FONT: &str = "sans-serif";
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the bundled font (once per process).
fn ensure_font() -> Result<(), PlotError> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE.get_or_init(|| plotters::style::register_font(FONT, FontStyle::Normal, DEJAVU_SANS).is_ok());
    if ok {
        Ok(())
    } else {
        Err(PlotError::new("the bundled font DejaVuSans.ttf cannot be loaded"))
    }
}

const BLUE_: RGBColor = RGBColor(31, 94, 196);
const ORANGE_: RGBColor = RGBColor(230, 120, 0);
const GREEN_: RGBColor = RGBColor(0, 150, 70);
const RED_: RGBColor = RGBColor(205, 30, 40);
const GREY_: RGBColor = RGBColor(90, 90, 90);
const PURPLE_: RGBColor = RGBColor(130, 60, 170);
/// Series colours in order.
const PALETTE: [RGBColor; 6] = [BLUE_, ORANGE_, GREEN_, RED_, PURPLE_, GREY_];

/// Draws into an RGB buffer of `size` and writes it to `out` as PNG (via a temporary file,
/// so a reader never sees half a file).
fn render(
    out: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), PlotError>,
) -> Result<(), PlotError> {
    ensure_font()?;
    let (w, h) = size;
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
    }
    write_png(out, size, &buf)
}

/// Writes an 8-bit RGB buffer as PNG.
pub fn write_png(out: &Path, (w, h): (u32, u32), rgb: &[u8]) -> Result<(), PlotError> {
    let fail = |e: &dyn fmt::Display| PlotError::new(format!("cannot write {}: {e}", out.display()));
    let tmp = out.with_extension("png.tmp");
    {
        let f = std::fs::File::create(&tmp).map_err(|e| fail(&e))?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(f), w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Best);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut wr = enc.write_header().map_err(|e| fail(&e))?;
        wr.write_image_data(rgb).map_err(|e| fail(&e))?;
        wr.finish().map_err(|e| fail(&e))?;
    }
    std::fs::rename(&tmp, out).map_err(|e| fail(&e))
}

/// Axis tick text: plain decimals in [0.01, 10⁴), otherwise 1.5e-6 style.
fn tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-2..1e4).contains(&a) {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        let s = format!("{v:.1e}");
        s.replace(".0e", "e")
    }
}

/// Tick text for an axis spanning `span`: values that are round-off away from 0 print as 0.
fn ticks(span: f64) -> impl Fn(&f64) -> String {
    move |v: &f64| if v.abs() < span.abs() * 1e-9 { "0".to_string() } else { tick(*v) }
}

/// Two significant digits: 0.0051, 0.11, 0.45.
fn sig2(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let d = (1 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.d$}")
}

/// Log-axis tick text (decades): 1e-6.
fn tick_log(v: f64) -> String {
    let s = format!("{v:.0e}");
    if (1e-2..1e4).contains(&v.abs()) {
        tick(v)
    } else {
        s
    }
}

/// (min, max) of the finite values, padded by `pad` of the span (or a little if flat).
fn padded_range(values: impl Iterator<Item = f64>, pad: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return None;
    }
    let span = hi - lo;
    let m = if span > 0.0 { span * pad } else { lo.abs().max(1e-12) * 0.1 };
    Some((lo - m, hi + m))
}

/// A log range [lo, hi] for positive values spanning at most `decades` decades.
fn log_range(values: impl Iterator<Item = f64>, decades: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for v in values.filter(|v| v.is_finite() && *v > 0.0) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if hi <= 0.0 {
        return None;
    }
    let hi = hi * 2.0;
    let lo = (lo / 2.0).max(hi / 10f64.powf(decades));
    Some((lo, hi))
}

fn font(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().into()
}

fn legend_line(c: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3))
}

/// A legend entry 24 px long (the room plotters leaves before the label) in the series' dash pattern (solid: one dash longer than it).
fn legend_dashed(
    c: RGBColor,
    dash: Option<(u32, u32)>,
) -> impl Fn((i32, i32)) -> plotters::element::DashedPathElement<std::vec::IntoIter<(i32, i32)>, u32> {
    let (d, g) = dash.unwrap_or((64, 1));
    move |(x, y)| plotters::element::DashedPathElement::new(vec![(x, y), (x + 24, y)], d, g, c.stroke_width(3))
}

fn run_title(info: &RunInfo) -> String {
    match &info.mode {
        Some(m) => format!("{} · {} · stack ({m})", info.scenario, info.controller),
        None => format!("{} · {}", info.scenario, info.controller),
    }
}

/// Fig. 1: e(t), |e|(t) on a log scale, u(t) with ±u_max (when given) and, where it
/// differs from the command (a safe stop, a drive fault), the applied force `u_applied`.
pub fn fig1(trace: &Trace, info: &RunInfo, u_max: Option<f64>, out: &Path) -> Result<(), PlotError> {
    let t = trace.need("t")?;
    let e = trace.need("e")?;
    let u = trace.need("u")?;
    if t.is_empty() {
        return Err(PlotError::new("the trace has no rows (run with --trace-every 0?)"));
    }
    let t_end = t[t.len() - 1].max(1e-9);
    let e_pts = minmax(t, e, BUCKETS);
    let abs_e: Vec<f64> = e.iter().map(|v| v.abs()).collect();
    let abs_pts = minmax(t, &abs_e, BUCKETS);
    let input = input::Input::new(t, u, trace.col("u_applied"), info.control_period_s, u_max);
    render(out, FIG1_SIZE, |root| {
        let root = root.titled(&format!("Fig. 1 — tracking error and input · {}", run_title(info)), font(26))?;
        let panels = root.split_evenly((3, 1));
        error_panel(&panels[0], &e_pts, t_end)?;
        abs_error_panel(&panels[1], &abs_pts, t_end)?;
        input.draw(&panels[2], t_end)
    })
}

/// Fig. 1's first panel: e(t), on the scale of the run after its first 10 % (the start-up
/// transient is shown on the log panel): otherwise a 0.1 m transient flattens a 1e-6 m
/// steady state to a line.
fn error_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    e_pts: &[(f64, f64)],
    t_end: f64,
) -> Result<(), PlotError> {
    let full = padded_range(e_pts.iter().map(|p| p.1), 0.05).unwrap_or((-1.0, 1.0));
    let late = padded_range(e_pts.iter().filter(|p| p.0 >= 0.1 * t_end).map(|p| p.1), 0.1).unwrap_or(full);
    let clipped = (full.1 - full.0) > 3.0 * (late.1 - late.0);
    let (lo, hi) = if clipped { late } else { full };
    let caption = if clipped {
        format!(
            "tracking error e(t) = x − x_d  (scale of t ≥ {} s; the start-up transient is off scale)",
            tick(0.1 * t_end)
        )
    } else {
        "tracking error e(t) = x − x_d".to_string()
    };
    let fx = ticks(t_end);
    let fy = ticks(hi - lo);
    let mut c = ChartBuilder::on(area)
        .caption(caption, font(19))
        .margin(12)
        .x_label_area_size(38)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    c.configure_mesh()
        .x_desc("t [s]")
        .y_desc("e [m]")
        .label_style(font(15))
        .axis_desc_style(font(16))
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .light_line_style(RGBColor(238, 238, 238))
        .max_light_lines(2)
        .draw()?;
    for seg in decimate::segments(e_pts, lo, hi) {
        c.draw_series(LineSeries::new(seg, BLUE_.stroke_width(1)))?;
    }
    Ok(())
}

/// Fig. 1's second panel: |e|(t) on a log scale.
fn abs_error_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    abs_pts: &[(f64, f64)],
    t_end: f64,
) -> Result<(), PlotError> {
    let (lo, hi) = log_range(abs_pts.iter().map(|p| p.1), 8.0).unwrap_or((1e-12, 1.0));
    let fx = ticks(t_end);
    let mut c = ChartBuilder::on(area)
        .caption("|e|(t), log scale", font(19))
        .margin(12)
        .x_label_area_size(38)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..t_end, (lo..hi).log_scale())?;
    c.configure_mesh()
        .x_desc("t [s]")
        .y_desc("|e| [m]")
        .label_style(font(15))
        .axis_desc_style(font(16))
        .x_label_formatter(&fx)
        .y_label_formatter(&|v| tick_log(*v))
        .light_line_style(RGBColor(238, 238, 238))
        .max_light_lines(2)
        .draw()?;
    c.draw_series(LineSeries::new(abs_pts.iter().map(|&(x, y)| (x, y.max(lo))), BLUE_.stroke_width(1)))?;
    Ok(())
}

/// Latency text: 850 ns, 12.3 µs, 1.20 ms.
pub fn fmt_ns(ns: f64) -> String {
    if ns < 1e3 {
        format!("{ns:.0} ns")
    } else if ns < 1e6 {
        format!("{:.1} µs", ns / 1e3)
    } else {
        format!("{:.2} ms", ns / 1e6)
    }
}

/// A duration: 33 ms, 1.5 s.
fn fmt_s(s: f64) -> String {
    if s < 1.0 {
        format!("{} ms", sig2(s * 1e3))
    } else {
        format!("{} s", sig2(s))
    }
}

/// The percentile 1 − 1/x as text: 0 %, 90 %, 99.9 %.
fn percentile_label(x: f64) -> String {
    if x < 1.5 {
        return "0%".into();
    }
    let q = 100.0 * (1.0 - 1.0 / x);
    let digits = (x.log10().round() as i32 - 2).max(0) as usize;
    format!("{q:.digits$}%")
}

/// The value at quantile `q` of a table (the first row at or past q).
fn value_at(points: &[HgrmPoint], q: f64) -> Option<f64> {
    points.iter().find(|p| p.quantile >= q).or(points.last()).map(|p| p.value_ns)
}

/// Latency against percentile, one series per table (label, rows): x = 1/(1−q), log scale.
pub fn latency(series: &[(String, Vec<HgrmPoint>)], title: &str, out: &Path) -> Result<(), PlotError> {
    let series: Vec<&(String, Vec<HgrmPoint>)> = series.iter().filter(|(_, p)| !p.is_empty()).collect();
    if series.is_empty() {
        return Err(PlotError::new("no latency samples to plot"));
    }
    let inv = |q: f64| 1.0 / (1.0 - q);
    let x_max = series
        .iter()
        .flat_map(|(_, p)| p.iter().filter(|r| r.quantile < 1.0).map(|r| inv(r.quantile)))
        .fold(10.0f64, f64::max);
    let x_max = 10f64.powf(x_max.log10().ceil()).max(10.0);
    let (lo, hi) = log_range(series.iter().flat_map(|(_, p)| p.iter().map(|r| r.value_ns / 1e3)), 7.0)
        .ok_or_else(|| PlotError::new("latency tables hold no positive value"))?;
    render(out, LATENCY_SIZE, |root| {
        let root = root.titled(title, font(24))?;
        let mut c = ChartBuilder::on(&root)
            .margin(16)
            .margin_right(48)
            .x_label_area_size(50)
            .y_label_area_size(90)
            .build_cartesian_2d((1.0..x_max).log_scale(), (lo..hi).log_scale())?;
        c.configure_mesh()
            .x_desc("percentile (log scale of 1/(1 − q))")
            .y_desc("latency [µs]")
            .label_style(font(15))
            .axis_desc_style(font(16))
            .x_label_formatter(&|v| percentile_label(*v))
            .y_label_formatter(&|v| tick_log(*v))
            .light_line_style(RGBColor(238, 238, 238))
            .max_light_lines(2)
            .draw()?;
        for (i, (label, pts)) in series.iter().enumerate() {
            let style = series_style::latency_style(i);
            let colour = RGBColor(style.colour.0, style.colour.1, style.colour.2);
            let line: Vec<(f64, f64)> = pts
                .iter()
                .filter(|r| r.quantile < 1.0 && r.value_ns > 0.0)
                .map(|r| (inv(r.quantile), (r.value_ns / 1e3).max(lo)))
                .collect();
            let max = pts.iter().map(|r| r.value_ns).fold(0.0, f64::max);
            let text = format!(
                "{label}: p50 {}, p99.9 {}, max {}",
                fmt_ns(value_at(pts, 0.5).unwrap_or(0.0)),
                fmt_ns(value_at(pts, 0.999).unwrap_or(0.0)),
                fmt_ns(max)
            );
            let anno = match style.dash {
                None => c.draw_series(LineSeries::new(line, colour.stroke_width(2)))?,
                Some((dash, gap)) => c.draw_series(DashedLineSeries::new(line, dash, gap, colour.stroke_width(2)))?,
            };
            anno.label(text).legend(legend_dashed(colour, style.dash));
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font(font(15))
            .background_style(WHITE.mix(0.85))
            .border_style(GREY_)
            .draw()?;
        Ok(())
    })
}

/// Windows of the overlay's envelope.
const OVERLAY_WINDOWS: usize = 600;

/// |e|(t) of several runs (label, trace with `t` and `e`) on one log chart: the upper
/// envelope (maximum of |e| over each of 600 windows), which stays readable where the raw
/// |e| of four runs, with a zero crossing every few ms, would be a solid block.
pub fn overlay(runs: &[(String, Trace)], title: &str, out: &Path) -> Result<(), PlotError> {
    let mut lines = vec![];
    let mut window = 0.0f64;
    for (label, tr) in runs {
        let t = tr.need("t")?;
        let e: Vec<f64> = tr.need("e")?.iter().map(|v| v.abs()).collect();
        if t.is_empty() {
            return Err(PlotError::new(format!("the trace of {label} has no rows (run with --trace-every 0?)")));
        }
        window = window.max((t[t.len() - 1] - t[0]) / OVERLAY_WINDOWS as f64);
        lines.push((label.clone(), decimate::envelope_max(t, &e, OVERLAY_WINDOWS)));
    }
    if lines.is_empty() {
        return Err(PlotError::new("no runs to overlay"));
    }
    let t_end = lines.iter().filter_map(|(_, p)| p.last().map(|q| q.0)).fold(1e-9, f64::max);
    let (lo, hi) = log_range(lines.iter().flat_map(|(_, p)| p.iter().map(|q| q.1)), 8.0).unwrap_or((1e-12, 1.0));
    render(out, OVERLAY_SIZE, |root| {
        let fx = ticks(t_end);
        let root = root.titled(title, font(24))?;
        let mut c = ChartBuilder::on(&root)
            .caption(format!("maximum of |e| over windows of {}", fmt_s(window)), font(17))
            .margin(16)
            .x_label_area_size(45)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..t_end, (lo..hi).log_scale())?;
        c.configure_mesh()
            .x_desc("t [s]")
            .y_desc("|e| [m]")
            .label_style(font(15))
            .axis_desc_style(font(16))
            .x_label_formatter(&fx)
            .y_label_formatter(&|v| tick_log(*v))
            .light_line_style(RGBColor(238, 238, 238))
            .max_light_lines(2)
            .draw()?;
        let line = |pts: &[(f64, f64)], colour: RGBColor| {
            LineSeries::new(pts.iter().map(|&(x, y)| (x, y.max(lo))).collect::<Vec<_>>(), colour.stroke_width(2))
        };
        for (i, (label, pts)) in lines.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            c.draw_series(line(pts, colour))?.label(label.as_str()).legend(legend_line(colour));
        }
        // the first run (smi-arc in `compare`) once more, on top of the others
        if lines.len() > 1 {
            c.draw_series(line(&lines[0].1, PALETTE[0]))?;
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(font(16))
            .background_style(WHITE.mix(0.85))
            .border_style(GREY_)
            .draw()?;
        Ok(())
    })
}

/// Draws every figure a run folder allows: Fig. 1 and Fig. 2 from `trace.csv` and
/// `summary.json`, and the latency plot when the folder has `.hgrm` tables (stack runs).
/// Returns the files written. `u_max`: the ±u_max lines of Fig. 1 (None: none drawn).
pub fn render_run(dir: &Path, u_max: Option<f64>) -> Result<Vec<PathBuf>, PlotError> {
    let trace = Trace::read_columns(&dir.join("trace.csv"), figure_column)?;
    render_run_from(dir, trace, u_max)
}

/// The trace columns the run figures use.
pub fn figure_column(c: &str) -> bool {
    !(c == "x_d" || c == "x" || c == "xdot" || (c.starts_with('x') && c[1..].parse::<u32>().is_ok()))
}

/// [`render_run`] with the trace already read (e.g. from the run's `run.mcap`).
pub fn render_run_from(dir: &Path, trace: Trace, u_max: Option<f64>) -> Result<Vec<PathBuf>, PlotError> {
    let info = RunInfo::read(&dir.join("summary.json"))?;
    let mut written = vec![];
    let f1 = dir.join(FIG1_FILE);
    fig1(&trace, &info, u_max, &f1)?;
    written.push(f1);
    let f2 = dir.join(FIG2_FILE);
    fig2(&trace, &info, &f2)?;
    written.push(f2);
    drop(trace);
    if let Some(f) = render_latency(dir, &info)? {
        written.push(f);
    }
    Ok(written)
}

/// The latency plot of a stack run folder, if it has `.hgrm` tables.
pub fn render_latency(dir: &Path, info: &RunInfo) -> Result<Option<PathBuf>, PlotError> {
    let mut series = vec![];
    for (name, label) in LATENCY_TABLES {
        let f = dir.join(format!("{name}.hgrm"));
        if f.exists() {
            series.push((label.to_string(), read_hgrm(&f)?));
        }
    }
    if series.is_empty() {
        return Ok(None);
    }
    let out = dir.join(LATENCY_FILE);
    let title = format!("Latency percentiles · {}", run_title(info));
    latency(&series, &title, &out)?;
    Ok(Some(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_texts() {
        assert_eq!(tick(0.0), "0");
        assert_eq!(tick(0.25), "0.25");
        assert_eq!(tick(20.0), "20");
        assert_eq!(tick(-2e-4), "-2e-4");
        assert_eq!(tick(1.5e-6), "1.5e-6");
        assert_eq!(percentile_label(1.0), "0%");
        assert_eq!(percentile_label(10.0), "90%");
        assert_eq!(percentile_label(100.0), "99%");
        assert_eq!(percentile_label(1000.0), "99.9%");
        assert_eq!(percentile_label(10000.0), "99.99%");
        assert_eq!(fmt_ns(850.0), "850 ns");
        assert_eq!(fmt_ns(12_300.0), "12.3 µs");
        assert_eq!(fmt_ns(2_500_000.0), "2.50 ms");
    }
}
