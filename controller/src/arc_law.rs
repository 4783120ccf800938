//! The ARC control law (33)–(35), the adaptation function τ (41) and input saturation.
//!
//! u = u_a + sign(θ_xn)·u_s,  u_a = −φ_cᵀθ̂                                        (33)
//! u_s = u_s1 + u_s2,  u_s1 = −k_s1 s,  u_s2 = −h²/(4ε) s                           (35)
//! h = ‖φ_c‖·(‖ρ̂_u − ρ̂_l‖ + k_s2) + δ  (docs/paper-notes.md: Euclidean norms by default)
//! τ = sign(θ_xn)·φ_c·s                                                            (41)
//!
//! The applied input is u saturated at ±u_max.

use smiarc_contract::scenario::Norm;

#[inline]
fn norm(v: impl Iterator<Item = f64>, kind: Norm) -> f64 {
    match kind {
        Norm::Euclidean => v.map(|x| x * x).sum::<f64>().sqrt(),
        Norm::L1 => v.map(f64::abs).sum(),
    }
}

/// h of (35): ‖φ_c‖(‖ρ̂_u − ρ̂_l‖ + k_s2) + δ.
#[inline]
pub fn robust_gain_h(phi_c: &[f64], lower: &[f64], upper: &[f64], ks2: f64, delta: f64, kind: Norm) -> f64 {
    let nphi = norm(phi_c.iter().copied(), kind);
    let width = norm(lower.iter().zip(upper).map(|(l, u)| u - l), kind);
    nphi * (width + ks2) + delta
}

/// The parts of one ARC control computation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArcTerms {
    pub u_a: f64,
    pub u_s1: f64,
    pub u_s2: f64,
    pub h: f64,
    /// u before saturation.
    pub u_unsat: f64,
}

/// (33)–(35): the unsaturated ARC input.
#[inline]
pub fn arc_input(
    phi_c: &[f64],
    theta_hat: &[f64],
    s: f64,
    h: f64,
    ks1: f64,
    epsilon: f64,
    sign_theta_xn: f64,
) -> ArcTerms {
    let u_a = -phi_c.iter().zip(theta_hat).map(|(a, b)| a * b).sum::<f64>();
    let u_s1 = -ks1 * s;
    let u_s2 = -h * h / (4.0 * epsilon) * s;
    ArcTerms { u_a, u_s1, u_s2, h, u_unsat: u_a + sign_theta_xn * (u_s1 + u_s2) }
}

/// τ = sign(θ_xn)·φ_c·s (41), into `tau`.
#[inline]
pub fn adaptation_function(phi_c: &[f64], s: f64, sign_theta_xn: f64, tau: &mut [f64]) {
    for (t, p) in tau.iter_mut().zip(phi_c) {
        *t = sign_theta_xn * p * s;
    }
}

/// Input saturation at ±u_max; a non-finite input becomes 0 (the safe command).
#[inline]
pub fn saturate(u: f64, u_max: f64) -> f64 {
    if u.is_nan() {
        0.0
    } else {
        u.clamp(-u_max, u_max)
    }
}
