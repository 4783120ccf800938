//! The desired trajectory x_d(t), bounded with bounded derivatives up to order n.

use smiarc_contract::scenario::{Trajectory, TrajectoryKind};
use std::f64::consts::{FRAC_PI_2, TAU};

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

    /// Writes [x_d, ẋ_d, …, x_d⁽ᵏ⁾] into `out` (k = out.len() − 1).
    #[inline]
    pub fn derivatives(&self, t: f64, out: &mut [f64]) {
        let arg = self.omega * t + self.phase;
        let mut scale = self.amplitude;
        for (i, o) in out.iter_mut().enumerate() {
            *o = scale * (arg + i as f64 * FRAC_PI_2).sin();
            scale *= self.omega;
        }
        out[0] += self.offset;
    }

    /// x_d(t).
    pub fn position(&self, t: f64) -> f64 {
        self.offset + self.amplitude * (self.omega * t + self.phase).sin()
    }
}
