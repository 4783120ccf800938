//! Excitation signals for identification: `multisine` and `chirp` (docs/trajectories.md has
//! the persistent-excitation argument). Plain data (no heap), derivatives in closed form.

use std::f64::consts::{PI, TAU};

/// At most this many sines in a multisine.
pub const MAX_COMPONENTS: usize = 32;

/// x_d = offset + Σ Aᵢ·sin(2π fᵢ t + φᵢ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Multisine {
    offset: f64,
    n: usize,
    amplitude: [f64; MAX_COMPONENTS],
    omega: [f64; MAX_COMPONENTS],
    phase: [f64; MAX_COMPONENTS],
}

impl Multisine {
    /// The components (extra entries beyond [`MAX_COMPONENTS`] are dropped: validation
    /// refuses them); a missing phase is 0.
    pub fn new(offset: f64, frequencies_hz: &[f64], amplitudes: &[f64], phases: &[f64]) -> Self {
        let mut m = Multisine {
            offset,
            n: 0,
            amplitude: [0.0; MAX_COMPONENTS],
            omega: [0.0; MAX_COMPONENTS],
            phase: [0.0; MAX_COMPONENTS],
        };
        for (i, (f, a)) in frequencies_hz.iter().zip(amplitudes).take(MAX_COMPONENTS).enumerate() {
            m.amplitude[i] = *a;
            m.omega[i] = TAU * f;
            m.phase[i] = phases.get(i).copied().unwrap_or(0.0);
            m.n = i + 1;
        }
        m
    }

    /// Writes [x_d, ẋ_d, …] into `out`: each sine's i-th derivative is A·ωⁱ·sin(arg + iπ/2).
    pub fn derivatives(&self, t: f64, out: &mut [f64]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        for c in 0..self.n {
            let (s, co) = (self.omega[c] * t + self.phase[c]).sin_cos();
            let mut scale = self.amplitude[c];
            for (i, o) in out.iter_mut().enumerate() {
                *o += scale * [s, co, -s, -co][i % 4];
                scale *= self.omega[c];
            }
        }
        if let Some(x) = out.first_mut() {
            *x += self.offset;
        }
    }

    /// x_d(t).
    pub fn position(&self, t: f64) -> f64 {
        let mut x = [0.0];
        self.derivatives(t, &mut x);
        x[0]
    }

    /// The period of its slowest component, s (0 without one).
    pub fn slowest_period(&self) -> f64 {
        let w = self.omega[..self.n].iter().copied().fold(f64::INFINITY, f64::min);
        if w.is_finite() && w > 0.0 {
            TAU / w
        } else {
            0.0
        }
    }
}

/// x_d = offset + A·sin φ(t), whose frequency sweeps f0 → f1 over `sweep_s` and back over
/// the next `sweep_s`, and so on: f(t) = f0 + (f1 − f0)(1 − cos(π t/T))/2. The sweep's
/// rate is 0 at both ends, so φ and all its derivatives are continuous (a linear sweep's
/// restart would step ẍ_d).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chirp {
    pub amplitude: f64,
    pub offset: f64,
    pub f0_hz: f64,
    pub f1_hz: f64,
    pub sweep_s: f64,
}

impl Chirp {
    /// [φ, φ', φ'', φ'''] at t.
    fn phase(&self, t: f64) -> [f64; 4] {
        let (d, c) = (self.f1_hz - self.f0_hz, PI / self.sweep_s);
        let (s, co) = (c * t).sin_cos();
        [
            TAU * (self.f0_hz * t + 0.5 * d * (t - s / c)),
            TAU * (self.f0_hz + 0.5 * d * (1.0 - co)),
            PI * d * c * s,
            PI * d * c * c * co,
        ]
    }

    /// The instantaneous frequency at t, Hz.
    pub fn frequency_hz(&self, t: f64) -> f64 {
        self.phase(t)[1] / TAU
    }

    /// Writes [x_d, ẋ_d, ẍ_d, x⃛_d, 0, …] into `out` (validation keeps n ≤ 3).
    pub fn derivatives(&self, t: f64, out: &mut [f64]) {
        let [p, p1, p2, p3] = self.phase(t);
        let (s, c) = p.sin_cos();
        let a = self.amplitude;
        let x = [
            self.offset + a * s,
            a * p1 * c,
            a * (p2 * c - p1 * p1 * s),
            a * (p3 * c - 3.0 * p1 * p2 * s - p1 * p1 * p1 * c),
        ];
        for (i, o) in out.iter_mut().enumerate() {
            *o = x.get(i).copied().unwrap_or(0.0);
        }
    }

    /// x_d(t).
    pub fn position(&self, t: f64) -> f64 {
        self.offset + self.amplitude * self.phase(t)[0].sin()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each derivative is the central difference of the one before it.
    fn check_derivatives(f: impl Fn(f64, &mut [f64]), scale: f64) {
        let h = 1e-6;
        for t in [0.0, 0.37, 1.9, 4.2, 9.99] {
            let (mut a, mut b, mut m) = ([0.0; 4], [0.0; 4], [0.0; 4]);
            f(t - h, &mut a);
            f(t + h, &mut b);
            f(t, &mut m);
            for i in 0..3 {
                let fd = (b[i] - a[i]) / (2.0 * h);
                let tol = 1e-5 * scale.powi(i as i32 + 1);
                assert!((fd - m[i + 1]).abs() < tol, "derivative {} at t = {t}: {} vs {fd}", i + 1, m[i + 1]);
            }
        }
    }

    #[test]
    fn the_multisine_derivatives_are_the_derivatives() {
        let m = Multisine::new(0.05, &[0.5, 1.3, 2.9], &[0.1, 0.05, 0.02], &[0.0, 1.0]);
        check_derivatives(|t, o| m.derivatives(t, o), TAU * 2.9);
        assert_eq!(m.position(0.0), 0.05 + 0.05 * 1f64.sin());
        assert!((m.slowest_period() - 2.0).abs() < 1e-12);
    }

    #[test]
    fn the_chirp_sweeps_f0_to_f1_and_back_with_its_derivatives_continuous() {
        let c = Chirp { amplitude: 0.05, offset: 0.0, f0_hz: 0.2, f1_hz: 3.0, sweep_s: 8.0 };
        check_derivatives(|t, o| c.derivatives(t, o), TAU * 3.0);
        assert!((c.frequency_hz(0.0) - 0.2).abs() < 1e-12);
        assert!((c.frequency_hz(8.0) - 3.0).abs() < 1e-12);
        assert!((c.frequency_hz(16.0) - 0.2).abs() < 1e-12, "and back");
        assert!((c.frequency_hz(4.0) - 1.6).abs() < 1e-12);
    }
}
