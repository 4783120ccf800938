//! The desired trajectory x_d(t), bounded with bounded derivatives up to order n.

use smiarc_contract::scenario::{Trajectory, TrajectoryKind};
use std::f64::consts::TAU;

/// x_d = offset + A·sin(2π f t + phase).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesiredTrajectory {
    amplitude: f64,
    omega: f64,
    phase: f64,
    offset: f64,
}

impl DesiredTrajectory {
    pub fn from_config(t: &Trajectory) -> Self {
        match t.kind {
            TrajectoryKind::Sine => DesiredTrajectory {
                amplitude: t.amplitude,
                omega: TAU * t.frequency_hz,
                phase: t.phase,
                offset: t.offset,
            },
        }
    }

    /// Writes [x_d, ẋ_d, …, x_d⁽ᵏ⁾] into `out` (k = out.len() − 1): the i-th derivative is
    /// A·ωⁱ·sin(arg + iπ/2), i.e. the cycle sin, cos, −sin, −cos of one `sin_cos(arg)`.
    #[inline]
    pub fn derivatives(&self, t: f64, out: &mut [f64]) {
        let arg = self.omega * t + self.phase;
        let (s, c) = arg.sin_cos();
        let mut scale = self.amplitude;
        for (i, o) in out.iter_mut().enumerate() {
            let v = match i % 4 {
                0 => s,
                1 => c,
                2 => -s,
                _ => -c,
            };
            *o = scale * v;
            scale *= self.omega;
        }
        out[0] += self.offset;
    }

    /// x_d(t).
    pub fn position(&self, t: f64) -> f64 {
        self.offset + self.amplitude * (self.omega * t + self.phase).sin()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn the_derivatives_are_the_shifted_sines() {
        let cfg = Trajectory { kind: TrajectoryKind::Sine, amplitude: 0.5, frequency_hz: 2.0, phase: 0.3, offset: 0.1 };
        let d = DesiredTrajectory::from_config(&cfg);
        let mut out = [0.0; 5];
        for t in [0.0, 0.123, 7.77, 19.9999] {
            d.derivatives(t, &mut out);
            let arg = d.omega * t + d.phase;
            for (i, v) in out.iter().enumerate() {
                let want = d.amplitude * d.omega.powi(i as i32) * (arg + i as f64 * FRAC_PI_2).sin()
                    + if i == 0 { d.offset } else { 0.0 };
                // the reference rounds arg + iπ/2 (arg up to 251 rad here: ulp 2.8e−14)
                let tol = 2e-13 * d.amplitude * d.omega.powi(i as i32) + 1e-15;
                assert!((v - want).abs() <= tol, "derivative {i} at t = {t}: {v} vs {want}");
            }
            assert_eq!(out[0], d.position(t));
        }
    }
}
