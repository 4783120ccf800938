//! The run's figures, accumulated one control period at a time (the same code for
//! `simulate` and for the three-process stack, so both report alike).

/// Accumulates tracking, input and bound statistics over a run.
#[derive(Debug, Clone)]
pub struct RunMetrics {
    duration: f64,
    theta_true: Vec<f64>,
    steps: u64,
    saturated: u64,
    max_abs_u: f64,
    max_abs_e_last2: f64,
    sum_e2_last2: f64,
    n_last2: u64,
    max_abs_e: f64,
    theta_inside_always: bool,
    first_outside_t: Option<f64>,
    max_residual_true: f64,
    residual_samples: u64,
}

/// The start of the "last 2 s" window for a run of `duration` s.
pub fn last2_start(duration: f64) -> f64 {
    (duration - 2.0).max(0.0)
}

impl RunMetrics {
    pub fn new(duration: f64, theta_true: &[f64]) -> Self {
        RunMetrics {
            duration,
            theta_true: theta_true.to_vec(),
            steps: 0,
            saturated: 0,
            max_abs_u: 0.0,
            max_abs_e_last2: 0.0,
            sum_e2_last2: 0.0,
            n_last2: 0,
            max_abs_e: 0.0,
            theta_inside_always: true,
            first_outside_t: None,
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
        // half a period of slack: t = k·h carries rounding
        if t >= last2_start(self.duration) - 1e-9 {
            self.max_abs_e_last2 = self.max_abs_e_last2.max(e.abs());
            self.sum_e2_last2 += e * e;
            self.n_last2 += 1;
        }
        if self.theta_inside_always {
            let inside = self.theta_true.iter().zip(rho_l.iter().zip(rho_u)).all(|(th, (l, u))| *l <= *th && *th <= *u);
            if !inside {
                self.theta_inside_always = false;
                self.first_outside_t = Some(t);
            }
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
    pub fn max_abs_error_last2s(&self) -> f64 {
        self.max_abs_e_last2
    }
    pub fn rms_error_last2s(&self) -> f64 {
        if self.n_last2 == 0 {
            0.0
        } else {
            (self.sum_e2_last2 / self.n_last2 as f64).sqrt()
        }
    }
    pub fn max_abs_error(&self) -> f64 {
        self.max_abs_e
    }
    pub fn max_abs_u(&self) -> f64 {
        self.max_abs_u
    }
    pub fn saturated_fraction(&self) -> f64 {
        if self.steps == 0 {
            0.0
        } else {
            self.saturated as f64 / self.steps as f64
        }
    }
    pub fn theta_inside_bounds_always(&self) -> bool {
        self.theta_inside_always
    }
    pub fn first_time_outside(&self) -> Option<f64> {
        self.first_outside_t
    }
    pub fn max_normalized_residual_true_theta(&self) -> f64 {
        self.max_residual_true
    }
}
