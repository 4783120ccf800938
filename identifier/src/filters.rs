//! The filter bank of eq. (4), run on sampled data.
//!
//! With H_f(s) = w/(s + w) the regression (3), u = φᵀθ − Δ with φ = [x⁽ⁿ⁾, −φᵀ(x̄)]ᵀ,
//! becomes u_f = φ_fᵀθ − Δ_f (4), where
//!
//! * u_f = H_f ∗ u: u is *held* (piecewise constant, after saturation) over each sample
//!   interval, so its filter is discretised exactly (zero-order hold):
//!   y⁺ = a·y + (1 − a)·u, a = e^{−w h}.
//! * x_f⁽ⁿ⁾ = sH_f ∗ x⁽ⁿ⁻¹⁾ = w·(x⁽ⁿ⁻¹⁾ − v) with v̇ = w(x⁽ⁿ⁻¹⁾ − v), **v(0) = x⁽ⁿ⁻¹⁾(0)**
//!   (docs/paper-notes.md, traps: this makes it exactly H_f ∗ x⁽ⁿ⁾ with zero initial state).
//! * H_f ∗ (−φ_j) and δ_f = H_f ∗ δ: continuous signals, discretised with a first-order
//!   hold (linear between samples), exact for piecewise-linear inputs:
//!   y⁺ = a·y + (1 − a)·x + (1 − (1 − a)/(w h))·(x⁺ − x).
//!
//! All states but v start at 0. δ_f therefore starts at 0 and normalisation (6) is only
//! possible from the first interval on.

use nalgebra::DVector;

/// Coefficients of the exact ZOH / FOH discretisation of w/(s + w) over one period h.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderDiscretisation {
    /// a = e^{−w h}.
    pub a: f64,
    /// 1 − a: ZOH input gain.
    pub b_zoh: f64,
    /// 1 − (1 − a)/(w h): FOH gain of the input increment.
    pub b_ramp: f64,
}

impl FirstOrderDiscretisation {
    pub fn new(w: f64, h: f64) -> Self {
        let a = (-w * h).exp();
        // 1 − a and 1 − (1−a)/(wh) lose digits for small wh; use expm1 and a series there.
        let b_zoh = -(-w * h).exp_m1();
        let wh = w * h;
        let b_ramp = if wh < 1e-4 {
            // 1 − (1 − e^{−x})/x = x/2 − x²/6 + x³/24 − …
            wh / 2.0 - wh * wh / 6.0 + wh * wh * wh / 24.0
        } else {
            1.0 - b_zoh / wh
        };
        FirstOrderDiscretisation { a, b_zoh, b_ramp }
    }

    /// One step with a held input.
    #[inline]
    pub fn zoh(&self, y: f64, u: f64) -> f64 {
        self.a * y + self.b_zoh * u
    }

    /// One step with a linearly interpolated input from `x0` to `x1`.
    #[inline]
    pub fn foh(&self, y: f64, x0: f64, x1: f64) -> f64 {
        self.a * y + self.b_zoh * x0 + self.b_ramp * (x1 - x0)
    }
}

/// The filtered regression at one sample: u_f = φ_fᵀθ − Δ_f with |Δ_f| ≤ δ_f.
#[derive(Debug, Clone, PartialEq)]
pub struct FilteredRegression {
    /// φ_f = [x_f⁽ⁿ⁾, H_f ∗ (−φ)…] (p entries).
    pub phi_f: DVector<f64>,
    pub u_f: f64,
    pub delta_f: f64,
}

/// The filter bank of eq. (4) for a model of order n with m basis functions.
#[derive(Debug, Clone)]
pub struct FilterBank {
    disc: FirstOrderDiscretisation,
    w: f64,
    order: usize,
    /// v: state of the derivative filter on x⁽ⁿ⁻¹⁾.
    v: f64,
    /// Last x⁽ⁿ⁻¹⁾ (FOH).
    last_top: f64,
    /// Filtered −φ_j (m entries), and their last inputs (FOH).
    neg_phi_f: DVector<f64>,
    last_neg_phi: DVector<f64>,
    /// Filtered u (ZOH).
    u_f: f64,
    /// δ_f and its last input (FOH).
    delta_f: f64,
    last_delta: f64,
    started: bool,
    out: FilteredRegression,
}

impl FilterBank {
    /// `w`: filter bandwidth (rad/s); `h`: sample period (s); `order`: n; `m`: basis count.
    pub fn new(w: f64, h: f64, order: usize, m: usize) -> Self {
        FilterBank {
            disc: FirstOrderDiscretisation::new(w, h),
            w,
            order,
            v: 0.0,
            last_top: 0.0,
            neg_phi_f: DVector::zeros(m),
            last_neg_phi: DVector::zeros(m),
            u_f: 0.0,
            delta_f: 0.0,
            last_delta: 0.0,
            started: false,
            out: FilteredRegression { phi_f: DVector::zeros(m + 1), u_f: 0.0, delta_f: 0.0 },
        }
    }

    /// Forgets everything: the next sample is treated as the first (after a gap).
    pub fn restart(&mut self) {
        self.v = 0.0;
        self.last_top = 0.0;
        self.neg_phi_f.fill(0.0);
        self.last_neg_phi.fill(0.0);
        self.u_f = 0.0;
        self.delta_f = 0.0;
        self.last_delta = 0.0;
        self.started = false;
    }

    /// Whether the first sample has been seen.
    pub fn started(&self) -> bool {
        self.started
    }

    /// Feeds one sample: the state x̄ at this sample, −φ(x̄) (`neg_phi`, m entries), the bound
    /// δ(x̄) and the input `u_held` that was applied (held) over the interval that *ends* at
    /// this sample (ignored for the first sample). Returns the regression at this sample.
    pub fn push(&mut self, xbar: &[f64], neg_phi: &[f64], delta: f64, u_held: f64) -> &FilteredRegression {
        let top = xbar[self.order - 1];
        if !self.started {
            self.started = true;
            self.v = top; // v(0) = x⁽ⁿ⁻¹⁾(0): consistent initial state
            for (l, x) in self.last_neg_phi.iter_mut().zip(neg_phi) {
                *l = *x;
            }
            self.last_delta = delta;
        } else {
            let d = self.disc;
            self.v = d.foh(self.v, self.last_top, top);
            for ((f, last), x) in self.neg_phi_f.iter_mut().zip(self.last_neg_phi.iter_mut()).zip(neg_phi) {
                *f = d.foh(*f, *last, *x);
                *last = *x;
            }
            self.u_f = d.zoh(self.u_f, u_held);
            self.delta_f = d.foh(self.delta_f, self.last_delta, delta);
            self.last_delta = delta;
        }
        self.last_top = top;
        self.out.phi_f[0] = self.w * (top - self.v);
        for j in 0..self.neg_phi_f.len() {
            self.out.phi_f[j + 1] = self.neg_phi_f[j];
        }
        self.out.u_f = self.u_f;
        self.out.delta_f = self.delta_f;
        &self.out
    }

    /// The regression at the last sample.
    pub fn regression(&self) -> &FilteredRegression {
        &self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zoh_is_exact_for_a_held_input() {
        let (w, h) = (50.0, 1e-3);
        let d = FirstOrderDiscretisation::new(w, h);
        let mut y = 0.0;
        for _ in 0..100 {
            y = d.zoh(y, 2.0);
        }
        let exact = 2.0 * (1.0 - (-w * 0.1_f64).exp());
        assert!((y - exact).abs() < 1e-12, "{y} vs {exact}");
    }

    #[test]
    fn foh_is_exact_for_a_ramp() {
        // x(t) = t: y(t) = t − (1 − e^{−wt})/w for zero initial state.
        let (w, h) = (50.0, 1e-3);
        let d = FirstOrderDiscretisation::new(w, h);
        let mut y = 0.0;
        for k in 0..200 {
            y = d.foh(y, k as f64 * h, (k + 1) as f64 * h);
        }
        let t = 200.0 * h;
        let exact = t - (1.0 - (-w * t).exp()) / w;
        assert!((y - exact).abs() < 1e-12, "{y} vs {exact}");
    }

    #[test]
    fn small_wh_coefficients_are_accurate() {
        let d = FirstOrderDiscretisation::new(1.0, 1e-9);
        assert!((d.b_ramp - (0.5e-9 - 1e-18 / 6.0)).abs() < 1e-24);
        assert!((d.b_zoh - (1e-9 - 0.5e-18)).abs() < 1e-24);
    }

    #[test]
    fn derivative_filter_is_consistent_from_the_first_sample() {
        // ẋ = cos t (moving at start): x_f'' must equal H_f ∗ ẍ with zero initial state,
        // i.e. start at 0 and track −w/(s+w)·sin t.
        let (w, h) = (50.0, 1e-4);
        let mut fb = FilterBank::new(w, h, 2, 1);
        let out0 = fb.push(&[0.0, 1.0], &[0.0], 1.0, 0.0).phi_f[0];
        assert_eq!(out0, 0.0);
        let mut y_ref = 0.0; // H_f ∗ (−sin t), integrated finely
        let fine = 100;
        let dt = h / fine as f64;
        let mut last = 0.0;
        for k in 1..=2000 {
            for j in 0..fine {
                let t = (k - 1) as f64 * h + (j as f64 + 0.5) * dt;
                y_ref += dt * w * (-t.sin() - y_ref);
            }
            let t = k as f64 * h;
            last = fb.push(&[t.sin(), t.cos()], &[0.0], 1.0, 0.0).phi_f[0];
        }
        assert!((last - y_ref).abs() < 1e-6, "{last} vs {y_ref}");
    }
}
