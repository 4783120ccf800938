//! The input panel of Fig. 1: the command u(t) with ±u_max and, where it differs from the
//! command, the force the plant applied (`u_applied`: in a safe stop, during a drive
//! fault). The trace's `u_applied` of row k is the force held over [t_{k−1}, t_k], so in a
//! healthy run it is the command of row k − 1; it is drawn when it differs from that by
//! more than [`VISIBLE_SHARE`] of the panel's height anywhere (a drive's quantisation does
//! not count: it would not be visible).

use super::{font, legend_line, minmax, padded_range, tick, ticks, PlotError, BLUE_, BUCKETS, GREY_, ORANGE_, RED_};
use plotters::coord::Shift;
use plotters::prelude::*;

/// A difference between applied force and command smaller than this share of the panel's
/// height is not drawn (about 1.4 px of Fig. 1's input panel).
pub const VISIBLE_SHARE: f64 = 0.005;

/// What the panel draws.
pub struct Input {
    command: Vec<(f64, f64)>,
    /// The applied force, when it differs from the command somewhere.
    applied: Option<Vec<(f64, f64)>>,
    /// Rows whose applied force differs from the previous row's command.
    differing: usize,
    /// Rows compared (both values finite).
    compared: usize,
    range: (f64, f64),
    u_max: Option<f64>,
}

/// Consecutive rows of a sub-sampled trace whose applied force must differ before they
/// count: the command's own jumps between recorded rows, in the start-up transient of
/// the paper scenario, give stretches of up to 4 (`--trace-every 2`); a safe stop or a
/// drive fault lasts far longer.
pub const SUB_SAMPLED_STRETCH: usize = 5;

/// (rows whose `u_applied` differs from the command by more than `tol`, rows compared).
/// Row k's applied force is the one held after the command of period k − 1: where the row
/// before is that period (one `h` earlier), it is compared with that row's `u`. In a
/// trace that records every N-th period (or across a gap) the command of period k − 1 is
/// not in the trace: the row differs when its applied force lies outside the commands of
/// the two rows around it (± `tol`), and counts only in a stretch of at least
/// [`SUB_SAMPLED_STRETCH`] such rows.
pub fn differing_rows(t: &[f64], u: &[f64], u_applied: &[f64], h: Option<f64>, tol: f64) -> (usize, usize) {
    let n = t.len().min(u.len()).min(u_applied.len());
    let next_period = |i: usize| h.is_some_and(|h| (t[i] - t[i - 1] - h).abs() <= h / 100.0);
    let (mut differ, mut compared, mut stretch) = (0, 0, 0);
    for i in 1..n {
        let (ua, prev, cur) = (u_applied[i], u[i - 1], u[i]);
        if !(ua.is_finite() && prev.is_finite() && cur.is_finite()) {
            stretch = 0;
            continue;
        }
        compared += 1;
        if next_period(i) {
            stretch = 0;
            differ += usize::from((ua - prev).abs() > tol);
        } else if ua < prev.min(cur) - tol || ua > prev.max(cur) + tol {
            stretch += 1;
            // the stretch counts once it is long enough, with the rows before
            differ += match stretch {
                SUB_SAMPLED_STRETCH => SUB_SAMPLED_STRETCH,
                s if s > SUB_SAMPLED_STRETCH => 1,
                _ => 0,
            };
        } else {
            stretch = 0;
        }
    }
    (differ, compared)
}

impl Input {
    /// The panel of command `u` and applied force `u_applied` (None: an old trace without
    /// it); `h`: the control period (summary.json's `control_period_s`).
    pub fn new(t: &[f64], u: &[f64], u_applied: Option<&[f64]>, h: Option<f64>, u_max: Option<f64>) -> Input {
        let u_max = u_max.filter(|m| m.is_finite() && *m > 0.0);
        let command = minmax(t, u, BUCKETS);
        let applied_pts = u_applied.map(|ua| minmax(t, ua, BUCKETS));
        let range = match u_max {
            Some(m) => (-1.15 * m, 1.15 * m),
            None => padded_range(command.iter().chain(applied_pts.iter().flatten()).map(|p| p.1), 0.05)
                .unwrap_or((-1.0, 1.0)),
        };
        let tol = VISIBLE_SHARE * (range.1 - range.0);
        let (differing, compared) = u_applied.map_or((0, 0), |ua| differing_rows(t, u, ua, h, tol));
        let applied = applied_pts.filter(|_| differing > 0);
        Input { command, applied, differing, compared, range, u_max }
    }

    /// Whether the applied force is drawn (it differs from the command somewhere).
    #[cfg(test)]
    pub fn draws_applied(&self) -> bool {
        self.applied.is_some()
    }

    fn caption(&self) -> String {
        if self.applied.is_some() {
            format!(
                "input: command u(t) and the applied force u_applied(t) (they differ in {} of {} rows)",
                self.differing, self.compared
            )
        } else {
            "control input u(t)".to_string()
        }
    }

    /// Draws the panel into `area` over [0, t_end].
    pub fn draw(&self, area: &DrawingArea<BitMapBackend<'_>, Shift>, t_end: f64) -> Result<(), PlotError> {
        let (lo, hi) = self.range;
        let (fx, fy) = (ticks(t_end), ticks(hi - lo));
        let mut c = ChartBuilder::on(area)
            .caption(self.caption(), font(19))
            .margin(12)
            .x_label_area_size(38)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..t_end, lo..hi)?;
        c.configure_mesh()
            .x_desc("t [s]")
            .y_desc("u [N]")
            .label_style(font(15))
            .axis_desc_style(font(16))
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .light_line_style(RGBColor(238, 238, 238))
            .max_light_lines(2)
            .draw()?;
        // the applied force under the command (one pixel wide, as the command: a wider line
        // of plotters draws spikes at sharp turns): it shows where the two differ
        if let Some(a) = &self.applied {
            c.draw_series(LineSeries::new(a.iter().copied(), ORANGE_.stroke_width(1)))?
                .label("u_applied (applied force)")
                .legend(legend_line(ORANGE_));
        }
        let label = if self.applied.is_some() { "u (command)" } else { "u" };
        c.draw_series(LineSeries::new(self.command.iter().copied(), BLUE_.stroke_width(1)))?
            .label(label)
            .legend(legend_line(BLUE_));
        if let Some(m) = self.u_max {
            for (i, s) in [m, -m].into_iter().enumerate() {
                let a = c.draw_series(DashedLineSeries::new([(0.0, s), (t_end, s)], 10, 6, RED_.stroke_width(2)))?;
                if i == 0 {
                    a.label(format!("±u_max = ±{}", tick(m))).legend(legend_line(RED_));
                }
            }
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(font(15))
            .background_style(WHITE.mix(0.85))
            .border_style(GREY_)
            .draw()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_applied_force_is_compared_with_the_previous_command() {
        let h = Some(1e-3);
        let t = [0.0, 1e-3, 2e-3, 3e-3];
        // healthy: u_applied of row k is u of row k − 1
        let u = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(differing_rows(&t, &u, &[0.0, 1.0, 2.0, 3.0], h, 0.01), (0, 3));
        // a safe stop from row 2 on: the applied force is 0
        assert_eq!(differing_rows(&t, &u, &[0.0, 1.0, 0.0, 0.0], h, 0.01), (2, 3));
        // a quantised echo within the tolerance is not a difference; NaN is not compared
        assert_eq!(differing_rows(&t, &u, &[0.0, 1.004, f64::NAN, 3.0], h, 0.01), (0, 2));
    }

    #[test]
    fn a_sub_sampled_trace_counts_only_lasting_differences() {
        // every 10th period of h = 1 ms: u_applied is the command one period before the row
        let t: Vec<f64> = (0..12).map(|i| i as f64 * 1e-2).collect();
        // a switch of the command between rows 2 and 3, with an overshoot: row 3's applied
        // force (the command of the period before it) is outside rows 2's and 3's, once
        let mut u = vec![20.0, 20.0, 20.0, -8.0];
        u.resize(12, -10.0);
        let mut ua = vec![0.0, 20.0, 20.0, -13.0];
        ua.resize(12, -10.0);
        assert_eq!(differing_rows(&t, &u, &ua, Some(1e-3), 0.2), (0, 11));
        // a slope: the applied force between the neighbouring commands is no difference
        let ramp: Vec<f64> = (0..12).map(|i| i as f64).collect();
        let ramp_applied: Vec<f64> = ramp.iter().map(|v| v - 0.1).collect();
        assert_eq!(differing_rows(&t, &ramp, &ramp_applied, Some(1e-3), 0.01).0, 0);
        // a safe stop from row 6 on: six rows in a row differ, counted from the first
        for v in &mut ua[6..] {
            *v = 0.0;
        }
        assert_eq!(differing_rows(&t, &u, &ua, Some(1e-3), 0.2), (6, 11));
        // one row shorter than the stretch: not counted
        assert_eq!(differing_rows(&t[..10], &u[..10], &ua[..10], Some(1e-3), 0.2), (0, 9));
    }

    #[test]
    fn the_panel_draws_the_applied_force_only_where_it_differs() {
        let t: Vec<f64> = (0..100).map(|i| i as f64 * 1e-3).collect();
        let u: Vec<f64> = t.iter().map(|t| 10.0 * t).collect();
        let mut ua = vec![0.0];
        ua.extend_from_slice(&u[..99]);
        let h = Some(1e-3);
        assert!(!Input::new(&t, &u, Some(&ua), h, Some(30.0)).draws_applied());
        assert!(!Input::new(&t, &u, None, h, Some(30.0)).draws_applied());
        for v in &mut ua[50..] {
            *v = 0.0;
        }
        let p = Input::new(&t, &u, Some(&ua), h, Some(30.0));
        assert!(p.draws_applied());
        assert_eq!((p.differing, p.compared), (50, 99));
        assert!(p.caption().contains("50 of 99 rows"), "{}", p.caption());
    }
}
