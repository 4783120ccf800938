//! Is the task feasible? The input the desired trajectory needs, for the identified
//! parameters, against u_max.
//!
//! On x̄ = x̄_d, (1) (or (3)) gives the input for perfect tracking, Δ aside:
//! u_d(t; θ) = θ_xn x_d⁽ⁿ⁾(t) − φ(x̄_d(t))ᵀθ_φ = r(t)ᵀθ, r = [x_d⁽ⁿ⁾, −φ(x̄_d)].
//! For a box B = [lo, hi] of parameters that contains θ (the SMI bounds β, under
//! |Δ| ≤ δ), u_d(t; θ) is linear in θ, so its range over B at each t is exact interval
//! arithmetic, and
//!
//! **at_least** = max_t min_{θ∈B} |u_d(t; θ)| ≤ min_{θ∈B} max_t |u_d(t; θ)|:
//!
//! whatever θ in B the plant has, the trajectory needs at least that much input at some
//! time. `at_least` > u_max: the task is infeasible for every θ the bounds allow (a
//! guaranteed statement, up to Δ, which can help or hurt by δ). **at_center** is
//! max_t |u_d(t; θc)| at the box's centre: the figure to quote.
//!
//! The trajectory is sampled over one period (a sine; [`SAMPLES`] points), or over the whole
//! plan of moves ([`MOVE_SAMPLES`] points).

use crate::trajectory::DesiredTrajectory;
use smiarc_contract::scenario::Scenario;

/// Points per trajectory period.
pub const SAMPLES: usize = 2000;

/// Points over a plan of moves (to the end of its last dwell), a chirp or a multisine.
pub const MOVE_SAMPLES: usize = 50_000;

/// The input the task needs for a box of parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputRequirement {
    /// max_t min_{θ∈box} |u_d(t; θ)|, N.
    pub at_least: f64,
    /// max_t |u_d(t; θc)| at the box's centre, N.
    pub at_center: f64,
}

/// r(t) = [x_d⁽ⁿ⁾, −φ(x̄_d)] on one period, precomputed (allocates once).
#[derive(Debug, Clone)]
pub struct Feasibility {
    p: usize,
    r: Vec<f64>,
}

impl Feasibility {
    pub fn from_scenario(sc: &Scenario) -> Self {
        let traj = DesiredTrajectory::from_scenario(sc);
        let n = sc.model.order;
        let p = sc.n_params();
        let span = traj.span();
        let points = match &traj {
            _ if span <= 0.0 => 1,
            DesiredTrajectory::Sine(_) => SAMPLES,
            // moves: their accelerations last a_max/j_max or longer; the whole plan, finely
            _ => MOVE_SAMPLES,
        };
        let mut xd = vec![0.0; n + 1];
        let mut phi = vec![0.0; p - 1];
        let mut r = Vec::with_capacity(points * p);
        for j in 0..points {
            traj.derivatives(span * j as f64 / points as f64, &mut xd);
            sc.model.phi(&xd[..n], &mut phi);
            r.push(xd[n]);
            r.extend(phi.iter().map(|v| -v));
        }
        Feasibility { p, r }
    }

    /// The requirement for the box [`lo`, `hi`] (centre: the midpoint). Allocates nothing.
    pub fn requirement(&self, lo: &[f64], hi: &[f64]) -> InputRequirement {
        let mut at_least = 0.0f64;
        let mut at_center = 0.0f64;
        for r in self.r.chunks_exact(self.p) {
            let (mut min, mut max, mut mid) = (0.0, 0.0, 0.0);
            for i in 0..self.p {
                let (a, b) = (r[i] * lo[i], r[i] * hi[i]);
                min += a.min(b);
                max += a.max(b);
                mid += r[i] * 0.5 * (lo[i] + hi[i]);
            }
            let least = if min > 0.0 {
                min
            } else if max < 0.0 {
                -max
            } else {
                0.0
            };
            at_least = at_least.max(least);
            at_center = at_center.max(mid.abs());
        }
        InputRequirement { at_least, at_center }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_heavy_mass_needs_more_than_u_max() {
        let sc = smiarc_contract::load_scenario("paper", &[]).unwrap();
        let f = Feasibility::from_scenario(&sc);
        // M = 0.3 exactly: 0.3 · 0.5 · (4π)² ≈ 23.7 N of inertia, plus friction
        let req = f.requirement(&[0.3, 0.1, 0.1, 0.0], &[0.3, 0.1, 0.1, 0.0]);
        assert!(req.at_least > 23.7 && req.at_least < 24.5, "{req:?}");
        assert!((req.at_least - req.at_center).abs() < 1e-9, "a point box: both the same");
        // the paper's plant fits
        let req = f.requirement(&[0.1, 0.1, 0.1, 0.0], &[0.1, 0.1, 0.1, 0.0]);
        assert!(req.at_least < 9.0, "{req:?}");
        // a box that allows M = 0 guarantees nothing beyond the friction
        let req = f.requirement(&[0.0, 0.1, 0.1, 0.0], &[0.3, 0.1, 0.1, 0.0]);
        assert!(req.at_least < 1.0 && req.at_center > 11.0, "{req:?}");
    }
}
