//! The desired trajectory x_d(t), bounded with bounded derivatives up to order n: a sine,
//! or jerk-limited moves (smiarc_contract::moves: planned once, sampled without allocating).

use smiarc_contract::moves::MovesProfile;
use smiarc_contract::scenario::{Scenario, Trajectory, TrajectoryKind};
use smiarc_contract::signals::{Chirp, Multisine};
use std::f64::consts::TAU;

/// x_d = offset + A·sin(2π f t + phase).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sine {
    amplitude: f64,
    omega: f64,
    phase: f64,
    offset: f64,
}

/// The desired trajectory of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub enum DesiredTrajectory {
    Sine(Sine),
    Moves(MovesProfile),
    /// Boxed: its fixed arrays are large beside the other variants.
    Multisine(Box<Multisine>),
    Chirp(Chirp),
}

impl DesiredTrajectory {
    /// The scenario's trajectory; moves start from rest at plant.x0[0].
    pub fn from_scenario(sc: &Scenario) -> Self {
        Self::from_config(&sc.trajectory, sc.plant.x0.first().copied().unwrap_or(0.0))
    }

    /// `t`, with moves from rest at `start`. A validated scenario always plans; a plan that
    /// fails (an unvalidated one) holds `start`.
    pub fn from_config(t: &Trajectory, start: f64) -> Self {
        match t.kind {
            TrajectoryKind::Sine => DesiredTrajectory::Sine(Sine {
                amplitude: t.amplitude(),
                omega: TAU * t.frequency_hz(),
                phase: t.phase,
                offset: t.offset,
            }),
            TrajectoryKind::Moves => {
                DesiredTrajectory::Moves(t.plan_moves(start).unwrap_or_else(|_| MovesProfile::hold(start)))
            }
            TrajectoryKind::Multisine => DesiredTrajectory::Multisine(Box::new(t.multisine())),
            TrajectoryKind::Chirp => DesiredTrajectory::Chirp(t.chirp()),
        }
    }

    /// Writes [x_d, ẋ_d, …, x_d⁽ᵏ⁾] into `out` (k = out.len() − 1).
    #[inline]
    pub fn derivatives(&self, t: f64, out: &mut [f64]) {
        match self {
            DesiredTrajectory::Sine(s) => s.derivatives(t, out),
            DesiredTrajectory::Moves(m) => m.sample(t, out),
            DesiredTrajectory::Multisine(m) => m.derivatives(t, out),
            DesiredTrajectory::Chirp(c) => c.derivatives(t, out),
        }
    }

    /// x_d(t).
    pub fn position(&self, t: f64) -> f64 {
        match self {
            DesiredTrajectory::Sine(s) => s.position(t),
            DesiredTrajectory::Moves(m) => m.position(t),
            DesiredTrajectory::Multisine(m) => m.position(t),
            DesiredTrajectory::Chirp(c) => c.position(t),
        }
    }

    /// The span worth sampling for a bound over the whole run: one period of a sine (0 for
    /// a constant), the moves up to their last dwell's end, a chirp's sweep there and back,
    /// a multisine's slowest period (its components' peaks need not align within it: a
    /// bound from it is a lower bound).
    pub fn span(&self) -> f64 {
        match self {
            DesiredTrajectory::Sine(s) if s.omega > 0.0 => TAU / s.omega,
            DesiredTrajectory::Sine(_) => 0.0,
            DesiredTrajectory::Moves(m) => m.end(),
            DesiredTrajectory::Multisine(m) => m.slowest_period(),
            DesiredTrajectory::Chirp(c) => 2.0 * c.sweep_s,
        }
    }
}

impl Sine {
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
        let cfg = Trajectory::sine(0.5, 2.0, 0.3, 0.1);
        let DesiredTrajectory::Sine(d) = DesiredTrajectory::from_config(&cfg, 0.0) else { panic!("a sine") };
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
