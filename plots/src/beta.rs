//! The SMI bounds β over time (`smiarc identify --plot`): one panel per parameter, β_l and
//! β_u at every SMI step and θ of the scenario where known, in the style of Fig. 2.

use super::{font, legend_line, padded_range, render, PlotError, BLUE_, GREY_, RED_};
use plotters::prelude::*;
use std::path::Path;

/// β at each SMI step of a record.
pub struct BetaHistory {
    pub title: String,
    pub parameter_names: Vec<String>,
    /// SMI instants, s.
    pub t: Vec<f64>,
    /// Per step: β_l and β_u of every parameter.
    pub lower: Vec<Vec<f64>>,
    pub upper: Vec<Vec<f64>>,
    /// θ of the scenario (empty: unknown).
    pub theta: Vec<f64>,
}

/// Draws `h` into a PNG at `out`. The y range leaves out the first 10 % of the record (β
/// starts at the wide initial ellipsoid); what lies beyond it is drawn at the edge.
pub fn beta_history(h: &BetaHistory, out: &Path) -> Result<(), PlotError> {
    let (n, p) = (h.t.len(), h.parameter_names.len());
    if n == 0 || p == 0 {
        return Err(PlotError::new("no SMI step to plot"));
    }
    let (t_min, t_end) = (h.t[0], h.t[n - 1].max(h.t[0] + 1e-9));
    let late = h.t.iter().position(|t| *t >= t_min + 0.1 * (t_end - t_min)).unwrap_or(0);
    let rows = p.div_ceil(2);
    render(out, (1200, 300 * rows as u32 + 60), |root| {
        let root = root.titled(&h.title, font(22))?;
        for (i, area) in root.split_evenly((rows, 2)).iter().enumerate().take(p) {
            let truth = h.theta.get(i).copied();
            let values = h.lower[late..].iter().map(|b| b[i]).chain(h.upper[late..].iter().map(|b| b[i]));
            let (lo, hi) = padded_range(values.chain(truth), 0.1).unwrap_or((-1.0, 1.0));
            let mut c = ChartBuilder::on(area)
                .caption(&h.parameter_names[i], font(18))
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(85)
                .build_cartesian_2d(t_min..t_end, lo..hi)?;
            c.configure_mesh()
                .x_desc("t [s]")
                .y_desc(format!("β of {}", h.parameter_names[i]))
                .label_style(font(13))
                .draw()?;
            let clip = |v: f64| v.clamp(lo, hi);
            for (label, side, colour) in [("β_l", &h.lower, BLUE_), ("β_u", &h.upper, RED_)] {
                let line = h.t.iter().zip(side).map(|(t, b)| (*t, clip(b[i])));
                c.draw_series(LineSeries::new(line, colour.stroke_width(2)))?.label(label).legend(legend_line(colour));
            }
            if let Some(th) = truth {
                let line = LineSeries::new([(t_min, th), (t_end, th)], GREY_.stroke_width(1));
                c.draw_series(line)?.label("θ (scenario)").legend(legend_line(GREY_));
            }
            c.configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(GREY_)
                .label_font(font(13))
                .draw()?;
        }
        Ok(())
    })
}
