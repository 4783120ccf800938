//! The minimal-volume optimal bounding ellipsoid (OBE) recursion, eqs. (8)–(17).
//!
//! The ellipsoid is Θ = {θ : (θ − θc)ᵀ P⁻¹ (θ − θc) ≤ 1} (7). One update with a normalised
//! datum (φ', y'), |y' − φ'ᵀθ| ≤ 1:
//!
//! * ε = y' − φ'ᵀθc (12), G = φ'ᵀPφ' (13);
//! * ω from (14)–(17) with **m = p − 1** (docs/paper-notes.md item 5: θ ∈ ℝ^{m+1}); the first branch
//!   of (17) is ω = 0 (no update);
//! * z = 1 + ω − ω ε²/(1 + ωG) (8), Z = P − ω Pφ'φ'ᵀP/(1 + ωG) (9),
//!   θc ← θc + ω Zφ' ε (10) (Zφ' = Pφ'/(1 + ωG)), P ← z Z (11).
//!
//! P(0) = p0·I is a ball of radius √p0 around θc(0) (docs/paper-notes.md item 7).
//!
//! **Divergence** (outliers, round-off): a datum whose slab misses the ellipsoid
//! (|ε| > 1 + √G), a non-positive or non-finite z, a non-finite θc or P, or a P that is no
//! longer positive definite (a non-positive diagonal at every update; a full Cholesky test
//! every `pd_check_every` updates) is *detected before it is applied*; the update is not
//! committed and the caller's [`DivergencePolicy`] decides: `Freeze` keeps the last good
//! ellipsoid, `Reset` restarts from P(0), θc(0). Nothing non-finite is ever stored.
//!
//! No allocation per update: all work vectors are owned.

use nalgebra::{DMatrix, DVector};
pub use smiarc_contract::scenario::DivergencePolicy;

/// Why an update was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DivergenceReason {
    /// The datum or the regressor is not finite.
    NonFiniteInput,
    /// |ε| > 1 + √G: the data slab does not meet the ellipsoid (inconsistent data).
    Inconsistent,
    /// z ≤ 0 or not finite.
    NonPositiveZ,
    /// θc or P would become non-finite.
    NonFiniteState,
    /// P would no longer be positive definite.
    NotPositiveDefinite,
}

/// What one update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObeOutcome {
    /// The ellipsoid was updated with weight ω > 0.
    Updated { omega: f64 },
    /// ω = 0 (the datum does not shrink the ellipsoid) or G carries no information.
    Skipped,
    /// Refused; the policy was applied.
    Diverged(DivergenceReason),
}

/// The minimal-volume weight ω of (14)–(17) for p parameters. `g` = G, `eps2` = ε².
#[inline]
pub fn optimal_weight(p: usize, g: f64, eps2: f64) -> f64 {
    let m = (p as f64) - 1.0;
    let a1 = m * g * g; // (14)
    let a2 = g * (2.0 * m + 1.0 - g + eps2); // (15)
    let a3 = (m + 1.0) * (1.0 - eps2) - g; // (16)
    if a1 == 0.0 {
        // p = 1: the quadratic degenerates to a2 ω + a3 = 0.
        if a2 > 0.0 && a3 < 0.0 {
            return -a3 / a2;
        }
        return 0.0;
    }
    let disc = a2 * a2 - 4.0 * a1 * a3;
    if disc < 0.0 {
        return 0.0;
    }
    let root = disc.sqrt();
    // (17): ω = (−α₂ + √disc)/(2α₁). For α₂ > 0 the numerator cancels (ω ≈ 0 comes out as
    // ±1e-15); the equal form −2α₃/(α₂ + √disc) does not, and is > 0 exactly when α₃ < 0.
    let omega = if a2 > 0.0 { -2.0 * a3 / (a2 + root) } else { (-a2 + root) / (2.0 * a1) };
    if omega > 0.0 {
        omega
    } else {
        0.0
    }
}

/// The OBE state and its work space.
#[derive(Debug, Clone)]
pub struct Obe {
    theta_c: DVector<f64>,
    p: DMatrix<f64>,
    theta_c0: DVector<f64>,
    p0: f64,
    policy: DivergencePolicy,
    min_gain: f64,
    pd_check_every: u32,
    since_pd_check: u32,
    // work space
    p_phi: DVector<f64>,
    chol: DMatrix<f64>,
    // last step, for cross-checks and telemetry
    last_z: f64,
    last_omega: f64,
    last_g: f64,
    last_eps: f64,
}

impl Obe {
    /// θc(0) = `theta_c0`, P(0) = `p0`·I.
    pub fn new(theta_c0: DVector<f64>, p0: f64, policy: DivergencePolicy, min_gain: f64) -> Self {
        let n = theta_c0.len();
        Obe {
            theta_c: theta_c0.clone(),
            p: DMatrix::identity(n, n) * p0,
            theta_c0,
            p0,
            policy,
            min_gain,
            pd_check_every: 16,
            since_pd_check: 0,
            p_phi: DVector::zeros(n),
            chol: DMatrix::zeros(n, n),
            last_z: 1.0,
            last_omega: 0.0,
            last_g: 0.0,
            last_eps: 0.0,
        }
    }

    /// How often (in updates) the full positive-definiteness test runs (≥ 1).
    pub fn with_pd_check_every(mut self, every: u32) -> Self {
        self.pd_check_every = every.max(1);
        self
    }

    pub fn n_params(&self) -> usize {
        self.theta_c.len()
    }
    pub fn center(&self) -> &DVector<f64> {
        &self.theta_c
    }
    pub fn shape(&self) -> &DMatrix<f64> {
        &self.p
    }
    /// z, ω, G and ε of the last committed update.
    pub fn last_step(&self) -> (f64, f64, f64, f64) {
        (self.last_z, self.last_omega, self.last_g, self.last_eps)
    }

    /// Restarts from θc(0), P(0).
    pub fn reset(&mut self) {
        self.theta_c.copy_from(&self.theta_c0);
        self.p.fill(0.0);
        self.p.fill_diagonal(self.p0);
        self.since_pd_check = 0;
    }

    /// Whether θ lies in the ellipsoid (within `tol` on the quadratic form). Allocates; for tests.
    pub fn contains(&self, theta: &DVector<f64>, tol: f64) -> bool {
        let d = theta - &self.theta_c;
        match self.p.clone().cholesky() {
            Some(ch) => d.dot(&ch.solve(&d)) <= 1.0 + tol,
            None => false,
        }
    }

    /// One update (8)–(17) with a normalised datum: y' = φ'ᵀθ − Δ', |Δ'| ≤ 1.
    pub fn update(&mut self, phi: &DVector<f64>, y: f64) -> ObeOutcome {
        if !y.is_finite() || phi.iter().any(|v| !v.is_finite()) {
            return self.diverged(DivergenceReason::NonFiniteInput);
        }
        let n = self.theta_c.len();
        // P φ'
        self.p_phi.gemv(1.0, &self.p, phi, 0.0);
        let g = phi.dot(&self.p_phi); // (13)
        let eps = y - phi.dot(&self.theta_c); // (12)
        if !g.is_finite() || !eps.is_finite() {
            return self.diverged(DivergenceReason::NonFiniteState);
        }
        if g <= self.min_gain {
            return ObeOutcome::Skipped;
        }
        if eps.abs() > 1.0 + g.sqrt() {
            return self.diverged(DivergenceReason::Inconsistent);
        }
        let eps2 = eps * eps;
        let omega = optimal_weight(n, g, eps2);
        if omega <= 0.0 || !omega.is_finite() {
            return ObeOutcome::Skipped;
        }
        let q = 1.0 + omega * g;
        let z = 1.0 + omega - omega * eps2 / q; // (8)
        if !(z.is_finite() && z > 0.0) {
            return self.diverged(DivergenceReason::NonPositiveZ);
        }
        // Candidate diagonal first (cheap), so nothing is written unless it is sound.
        let c = omega / q;
        for i in 0..n {
            let d = z * (self.p[(i, i)] - c * self.p_phi[i] * self.p_phi[i]);
            if !d.is_finite() {
                return self.diverged(DivergenceReason::NonFiniteState);
            }
            if d <= 0.0 {
                return self.diverged(DivergenceReason::NotPositiveDefinite);
            }
        }
        let gain = omega * eps / q; // θc += ω Z φ' ε = ω ε Pφ'/(1 + ωG)   (10)
        for i in 0..n {
            if !(self.theta_c[i] + gain * self.p_phi[i]).is_finite() {
                return self.diverged(DivergenceReason::NonFiniteState);
            }
        }
        self.since_pd_check += 1;
        let full_check = self.since_pd_check >= self.pd_check_every;
        if full_check {
            self.since_pd_check = 0;
            // candidate P into the work matrix, then an in-place Cholesky test
            for j in 0..n {
                for i in 0..n {
                    self.chol[(i, j)] = z * (self.p[(i, j)] - c * self.p_phi[i] * self.p_phi[j]);
                }
            }
            if !cholesky_in_place(&mut self.chol) {
                return self.diverged(DivergenceReason::NotPositiveDefinite);
            }
        }
        // commit (9)–(11), keeping P exactly symmetric
        for i in 0..n {
            self.theta_c[i] += gain * self.p_phi[i];
        }
        for j in 0..n {
            for i in j..n {
                let v = z * (self.p[(i, j)] - c * self.p_phi[i] * self.p_phi[j]);
                self.p[(i, j)] = v;
                self.p[(j, i)] = v;
            }
        }
        self.last_z = z;
        self.last_omega = omega;
        self.last_g = g;
        self.last_eps = eps;
        ObeOutcome::Updated { omega }
    }

    fn diverged(&mut self, why: DivergenceReason) -> ObeOutcome {
        if self.policy == DivergencePolicy::Reset {
            self.reset();
        }
        ObeOutcome::Diverged(why)
    }
}

/// In-place Cholesky factorisation of a symmetric matrix (lower triangle); `false` if the
/// matrix is not (numerically) positive definite. Allocates nothing.
pub fn cholesky_in_place(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if !(d.is_finite() && d > 0.0) {
            return false;
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        for i in (j + 1)..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / d;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn omega_zero_when_datum_is_uninformative() {
        // ε = 0 and small G: slab contains the ellipsoid → no update
        assert_eq!(optimal_weight(4, 0.5, 0.0), 0.0);
    }

    #[test]
    fn update_shrinks_and_keeps_truth() {
        let theta = DVector::from_vec(vec![0.3, -0.2]);
        let mut obe = Obe::new(DVector::zeros(2), 4.0, DivergencePolicy::Freeze, 1e-12);
        let phi = DVector::from_vec(vec![3.0, 1.0]);
        let y = phi.dot(&theta) + 0.5;
        let det0 = obe.shape().determinant();
        assert!(matches!(obe.update(&phi, y), ObeOutcome::Updated { .. }));
        assert!(obe.shape().determinant() < det0);
        assert!(obe.contains(&theta, 1e-9));
    }

    #[test]
    fn inconsistent_datum_is_refused_and_frozen() {
        let mut obe = Obe::new(DVector::zeros(2), 1.0, DivergencePolicy::Freeze, 1e-12);
        let phi = DVector::from_vec(vec![1.0, 0.0]);
        let before = obe.clone();
        let out = obe.update(&phi, 100.0);
        assert_eq!(out, ObeOutcome::Diverged(DivergenceReason::Inconsistent));
        assert_eq!(obe.center(), before.center());
        assert_eq!(obe.shape(), before.shape());
    }

    #[test]
    fn non_finite_input_is_refused_and_reset_policy_restarts() {
        let mut obe = Obe::new(DVector::from_vec(vec![1.0, 1.0]), 9.0, DivergencePolicy::Reset, 1e-12);
        let phi = DVector::from_vec(vec![2.0, 1.0]);
        obe.update(&phi, 2.5);
        assert_ne!(obe.shape()[(0, 0)], 9.0);
        let out = obe.update(&DVector::from_vec(vec![f64::NAN, 1.0]), 1.0);
        assert_eq!(out, ObeOutcome::Diverged(DivergenceReason::NonFiniteInput));
        assert_eq!(obe.shape()[(0, 0)], 9.0);
        assert_eq!(obe.center()[0], 1.0);
    }

    #[test]
    fn cholesky_detects_indefinite() {
        let mut a = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert!(!cholesky_in_place(&mut a));
        let mut b = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]);
        assert!(cholesky_in_place(&mut b));
    }
}
