//! Fig. 2: per parameter, the controller's estimate θ̂ and bounds ρ̂_l / ρ̂_u, the SMI bounds
//! β_l / β_u and the true value. A controller without an estimate (`pid`) gets no θ̂ or ρ̂
//! lines (its trace columns hold the unused initial values), and the figure says so.

use super::{
    decimate, font, legend_line, minmax, padded_range, render, run_title, sig2, tick, ticks, PlotError, RunInfo, Trace,
    BLUE_, BUCKETS, FIG2_SIZE, GREEN_, GREY_, ORANGE_,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Whether the controller named `controller` (summary.json's `controller`) has an estimate
/// θ̂ and bounds ρ̂ to draw: every one but `pid`.
pub fn controller_has_estimate(controller: &str) -> bool {
    controller != "pid"
}

/// A drawn line: (t, value) points.
type Line = Vec<(f64, f64)>;

/// One parameter's panel.
struct Panel {
    caption: String,
    truth: f64,
    range: (f64, f64),
    /// θ̂ and [ρ̂_l, ρ̂_u]; None for a controller without them.
    estimate: Option<(Line, [Line; 2])>,
    beta: [Line; 2],
    /// The y axis: the parameter and its unit.
    y_desc: String,
}

/// The panel of parameter `i`.
fn panel(trace: &Trace, info: &RunInfo, i: usize, t: &[f64]) -> Result<Panel, PlotError> {
    let name = &info.parameter_names[i];
    let col = |prefix: &str| trace.need(&format!("{prefix}_{name}")).map(|c| minmax(t, c, BUCKETS));
    let estimate = if controller_has_estimate(&info.controller) {
        Some((col("theta_hat")?, [col("rho_l")?, col("rho_u")?]))
    } else {
        None
    };
    let beta = [col("beta_l")?, col("beta_u")?];
    let (l0, u0) = (info.bounds_initial.0[i], info.bounds_initial.1[i]);
    let truth = info.theta_true[i];
    // the initial bounds set the scale; β starts far outside them and is cut off
    let drawn = estimate.iter().flat_map(|(th, rho)| th.iter().chain(rho.iter().flatten()).map(|q| q.1));
    let range = padded_range([l0, u0, truth].into_iter().chain(drawn), 0.08).unwrap_or((-1.0, 1.0));
    let ratio = info.width_ratio_final.as_ref().map(|w| w[i]).filter(|_| estimate.is_some());
    let unit = info.parameter_units.get(i).filter(|u| !u.is_empty()).map(|u| format!(" [{u}]")).unwrap_or_default();
    let caption = match ratio {
        Some(w) if w < 1.0 => format!("{name}{unit} — true {}, final ρ width {} of initial", tick(truth), sig2(w)),
        _ => format!("{name}{unit} — true {}", tick(truth)),
    };
    let y_desc = format!("{name}{unit}");
    Ok(Panel { caption, truth, range, estimate, beta, y_desc })
}

/// Fig. 2 of a run: one panel per parameter.
pub fn fig2(trace: &Trace, info: &RunInfo, out: &Path) -> Result<(), PlotError> {
    let t = trace.need("t")?;
    if t.is_empty() {
        return Err(PlotError::new("the trace has no rows (run with --trace-every 0?)"));
    }
    let p = info.parameter_names.len();
    if p == 0 {
        return Err(PlotError::new("the run has no parameters"));
    }
    let t_end = t[t.len() - 1].max(1e-9);
    let panels = (0..p).map(|i| panel(trace, info, i, t)).collect::<Result<Vec<_>, _>>()?;
    let title = if controller_has_estimate(&info.controller) {
        format!("Fig. 2 — parameter estimates and bounds · {}", run_title(info))
    } else {
        format!("Fig. 2 — SMI bounds β ({} has no θ estimate and no ρ bounds) · {}", info.controller, run_title(info))
    };
    let cols = if p == 1 { 1 } else { 2 };
    let rows = p.div_ceil(cols);
    render(out, FIG2_SIZE, |root| {
        let root = root.titled(&title, font(26))?;
        let areas = root.split_evenly((rows, cols));
        for (k, pn) in panels.iter().enumerate() {
            draw_panel(&areas[k], pn, t_end, k == 0)?;
        }
        Ok(())
    })
}

/// Draws one panel; `legend`: the first panel carries the legend.
fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    pn: &Panel,
    t_end: f64,
    legend: bool,
) -> Result<(), PlotError> {
    let (lo, hi) = pn.range;
    let fx = ticks(t_end);
    let fy = ticks(hi - lo);
    let mut c = ChartBuilder::on(area)
        .caption(&pn.caption, font(19))
        .margin(12)
        .x_label_area_size(38)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    c.configure_mesh()
        .x_desc("t [s]")
        .y_desc(pn.y_desc.as_str())
        .label_style(font(14))
        .axis_desc_style(font(15))
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .light_line_style(RGBColor(238, 238, 238))
        .max_light_lines(2)
        .draw()?;
    let mut first = true;
    for side in &pn.beta {
        for seg in decimate::segments(side, lo, hi) {
            let a = c.draw_series(LineSeries::new(seg, ORANGE_.stroke_width(2)))?;
            if first && legend {
                a.label("β_l, β_u (SMI bounds)").legend(legend_line(ORANGE_));
            }
            first = false;
        }
    }
    if let Some((_, rho)) = &pn.estimate {
        for (j, side) in rho.iter().enumerate() {
            let a = c.draw_series(LineSeries::new(side.iter().copied(), BLACK.stroke_width(2)))?;
            if j == 0 && legend {
                a.label("ρ_l, ρ_u (controller bounds)").legend(legend_line(BLACK));
            }
        }
    }
    let truth = [(0.0, pn.truth), (t_end, pn.truth)];
    let a = c.draw_series(DashedLineSeries::new(truth, 10, 6, GREEN_.stroke_width(2)))?;
    if legend {
        a.label("true θ").legend(legend_line(GREEN_));
    }
    if let Some((theta, _)) = &pn.estimate {
        let a = c.draw_series(LineSeries::new(theta.iter().copied(), BLUE_.stroke_width(2)))?;
        if legend {
            a.label("θ estimate").legend(legend_line(BLUE_));
        }
    }
    if legend {
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(font(14))
            .background_style(WHITE.mix(0.85))
            .border_style(GREY_)
            .draw()?;
    }
    Ok(())
}
