//! Coordinate ("H∞") bounds of the OBE ellipsoid, Section III-B.
//!
//! The extreme values of θ_i over {(θ − θc)ᵀP⁻¹(θ − θc) ≤ 1} are θc_i ± √P_ii
//! (docs/paper-notes.md item 6: with (22) read as a_i3 = a_i1·θc_i² − 1, a_i1 = 1/P_ii and (23) gives
//! exactly this). That is O(p), needs no inverse and no recursion: it is what the
//! identifier uses. [`PaperRecursion`] implements the paper's (18)–(23) literally, as a
//! cross-check for tests (it loses accuracy at the first step, where G is huge).

use nalgebra::{DMatrix, DVector};

/// β_l = θc − √diag(P), β_u = θc + √diag(P). Writes into the given vectors; allocates nothing.
/// A non-positive or non-finite diagonal gives non-finite bounds (NaN), which the bound
/// shrinking rule ignores.
#[inline]
pub fn coordinate_bounds(theta_c: &DVector<f64>, p: &DMatrix<f64>, lower: &mut [f64], upper: &mut [f64]) {
    for i in 0..theta_c.len() {
        let pii = p[(i, i)];
        let r = if pii >= 0.0 { pii.sqrt() } else { f64::NAN };
        lower[i] = theta_c[i] - r;
        upper[i] = theta_c[i] + r;
    }
}

/// The paper's recursion (18)–(23) for the coordinate bounds, kept as a cross-check.
#[derive(Debug, Clone)]
pub struct PaperRecursion {
    /// Q = P⁻¹ (18).
    q: DMatrix<f64>,
    /// P_{*i} = (Q with row and column i erased)⁻¹, one per coordinate (19).
    p_star: Vec<DMatrix<f64>>,
}

impl PaperRecursion {
    /// Starts from P(0) = p0·I.
    pub fn new(p: usize, p0: f64) -> Self {
        PaperRecursion {
            q: DMatrix::identity(p, p) / p0,
            p_star: (0..p).map(|_| DMatrix::identity(p - 1, p - 1) * p0).collect(),
        }
    }

    /// Applies one committed OBE update (ω, z) with the normalised regressor φ'.
    pub fn update(&mut self, phi: &DVector<f64>, omega: f64, z: f64) {
        // (18)
        self.q = (&self.q + phi * phi.transpose() * omega) / z;
        // (19)
        for (i, ps) in self.p_star.iter_mut().enumerate() {
            let phi_s = phi.clone().remove_row(i);
            let pp = &*ps * &phi_s;
            let denom = 1.0 + omega * phi_s.dot(&pp);
            *ps = (&*ps - &pp * pp.transpose() * (omega / denom)) * z;
        }
    }

    /// (20)–(23): the bounds for centre θc.
    pub fn bounds(&self, theta_c: &DVector<f64>) -> (Vec<f64>, Vec<f64>) {
        let p = theta_c.len();
        let mut lo = vec![0.0; p];
        let mut hi = vec![0.0; p];
        for i in 0..p {
            let q_minus = self.q.column(i).clone_owned().remove_row(i);
            let qi = self.q[(i, i)];
            let a1 = qi - q_minus.dot(&(&self.p_star[i] * &q_minus));
            let a2 = -2.0 * theta_c[i] * a1;
            let a3 = a1 * theta_c[i] * theta_c[i] - 1.0; // (22) as docs/paper-notes.md item 6 reads it
            let disc = (a2 * a2 - 4.0 * a1 * a3).max(0.0).sqrt();
            lo[i] = (-a2 - disc) / (2.0 * a1);
            hi[i] = (-a2 + disc) / (2.0 * a1);
        }
        (lo, hi)
    }
}
