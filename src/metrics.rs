//! The run's figures, accumulated one control period at a time (the same code for
//! `simulate` and for the three-process stack, so both report alike).
//!
//! The "last 2 s" window is the last 2 s of the data actually recorded (so an interrupted
//! run reports its own last 2 s, not an empty window at the planned end): the errors of
//! the trailing 2 s are kept in a ring allocated once at the start. A figure with no data
//! is `None` (null in summary.json), never 0.

/// Accumulates tracking, input and bound statistics over a run.
#[derive(Debug, Clone)]
pub struct RunMetrics {
    period: f64,
    theta_true: Vec<f64>,
    steps: u64,
    saturated: u64,
    max_abs_u: f64,
    /// (t, e) of the trailing window, oldest at `head`.
    window: Vec<(f64, f64)>,
    head: usize,
    last_t: Option<f64>,
    max_abs_e: f64,
    theta_inside_always: bool,
    first_outside_t: Option<f64>,
    last_outside_t: Option<f64>,
    max_residual_true: f64,
    residual_samples: u64,
}

/// The length of the trailing window, s.
pub const WINDOW_S: f64 = 2.0;

/// The start of the "last 2 s" window for data that ends at `end` s.
pub fn last2_start(end: f64) -> f64 {
    (end - WINDOW_S).max(0.0)
}

impl RunMetrics {
    /// Metrics of a run with control period `period` s.
    pub fn new(period: f64, theta_true: &[f64]) -> Self {
        let cap = (WINDOW_S / period).ceil() as usize + 2;
        RunMetrics {
            period,
            theta_true: theta_true.to_vec(),
            steps: 0,
            saturated: 0,
            max_abs_u: 0.0,
            window: Vec::with_capacity(cap),
            head: 0,
            last_t: None,
            max_abs_e: 0.0,
            theta_inside_always: true,
            first_outside_t: None,
            last_outside_t: None,
            max_residual_true: 0.0,
            residual_samples: 0,
        }
    }

    /// One control period: time, error, applied input, saturation flag, ρ̂ at that time.
    #[inline]
    pub fn control_step(&mut self, t: f64, e: f64, u: f64, saturated: bool, rho_l: &[f64], rho_u: &[f64]) {
        self.steps += 1;
        if saturated {
            self.saturated += 1;
        }
        self.max_abs_u = self.max_abs_u.max(u.abs());
        self.max_abs_e = self.max_abs_e.max(e.abs());
        if self.window.len() < self.window.capacity() {
            self.window.push((t, e));
        } else {
            self.window[self.head] = (t, e);
            self.head = (self.head + 1) % self.window.len();
        }
        self.last_t = Some(t);
        let inside = self.theta_true.iter().zip(rho_l.iter().zip(rho_u)).all(|(th, (l, u))| *l <= *th && *th <= *u);
        if !inside {
            if self.theta_inside_always {
                self.theta_inside_always = false;
                self.first_outside_t = Some(t);
            }
            self.last_outside_t = Some(t);
        }
    }

    /// One SMI sample: the normalised residual of the true θ, |u'_f − φ'_fᵀθ_true|
    /// (`SmiCore::residual`).
    pub fn smi_residual(&mut self, r: f64) {
        if r.is_finite() {
            self.max_residual_true = self.max_residual_true.max(r);
        }
        self.residual_samples += 1;
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The end of the recorded data, s (the last step's t plus one period; 0 without data).
    pub fn recorded_duration(&self) -> f64 {
        self.last_t.map(|t| t + self.period).unwrap_or(0.0)
    }
    /// The errors of the last 2 s of recorded data, oldest first.
    fn last2(&self) -> impl Iterator<Item = f64> + '_ {
        // half a period of slack: t = k·h carries rounding
        let from = last2_start(self.recorded_duration()) - 1e-9;
        let (newer, older) = self.window.split_at(self.head);
        older.iter().chain(newer).filter(move |(t, _)| *t >= from).map(|(_, e)| *e)
    }
    pub fn max_abs_error_last2s(&self) -> Option<f64> {
        self.last_t?;
        Some(self.last2().fold(0.0, |m: f64, e| m.max(e.abs())))
    }
    pub fn rms_error_last2s(&self) -> Option<f64> {
        let (n, sum) = self.last2().fold((0u64, 0.0), |(n, s), e| (n + 1, s + e * e));
        (n > 0).then(|| (sum / n as f64).sqrt())
    }
    pub fn max_abs_error(&self) -> Option<f64> {
        self.last_t.map(|_| self.max_abs_e)
    }
    pub fn max_abs_u(&self) -> Option<f64> {
        self.last_t.map(|_| self.max_abs_u)
    }
    pub fn saturated_fraction(&self) -> Option<f64> {
        (self.steps > 0).then(|| self.saturated as f64 / self.steps as f64)
    }
    pub fn theta_inside_bounds_always(&self) -> bool {
        self.theta_inside_always
    }
    pub fn first_time_outside(&self) -> Option<f64> {
        self.first_outside_t
    }
    /// The last control period at which θ was outside ρ̂.
    pub fn last_time_outside(&self) -> Option<f64> {
        self.last_outside_t
    }
    pub fn max_normalized_residual_true_theta(&self) -> f64 {
        self.max_residual_true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_is_the_last_two_seconds_of_the_data() {
        let mut m = RunMetrics::new(0.01, &[0.1]);
        assert_eq!(m.max_abs_error_last2s(), None, "no data: null, never 0");
        assert_eq!(m.rms_error_last2s(), None);
        // 3 s recorded of a run that might have been planned longer: e = 1 before 1 s, 0.5 after
        for k in 0..300 {
            let t = k as f64 * 0.01;
            m.control_step(t, if t < 1.0 { 1.0 } else { 0.5 }, 0.0, false, &[0.0], &[1.0]);
        }
        assert!((m.recorded_duration() - 3.0).abs() < 1e-12);
        assert_eq!(m.max_abs_error_last2s(), Some(0.5));
        assert_eq!(m.rms_error_last2s(), Some(0.5));
        assert_eq!(m.max_abs_error(), Some(1.0));
    }

    #[test]
    fn a_run_shorter_than_the_window_uses_all_of_it() {
        let mut m = RunMetrics::new(0.1, &[0.1]);
        for k in 0..5 {
            m.control_step(k as f64 * 0.1, k as f64, 0.0, false, &[0.0], &[1.0]);
        }
        assert_eq!(m.max_abs_error_last2s(), Some(4.0));
        assert!((m.rms_error_last2s().unwrap() - (30.0f64 / 5.0).sqrt()).abs() < 1e-12);
    }
}
