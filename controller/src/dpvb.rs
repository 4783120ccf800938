//! Discontinuous projection with varying boundaries (DPVB), eqs. (24)–(25), discretised.
//!
//! Continuous law: θ̂̇ = Proj(Γτ) with, per element,
//! Proj(•_i) = ρ̂̇_iu if θ̂_i = ρ̂_iu and •_i > ρ̂̇_iu; ρ̂̇_il if θ̂_i = ρ̂_il and •_i < ρ̂̇_il;
//! •_i otherwise (25).
//!
//! Discrete version (docs/paper-notes.md): one explicit step over the control period h with the
//! projected rate, then a clamp into [ρ̂_l(t + h), ρ̂_u(t + h)]. The clamp keeps P1 (26),
//! ρ̂_l ≤ θ̂ ≤ ρ̂_u, exactly at every sample. Γ = 0 gives DRC (no adaptation).

/// The projection (25) of one rate `v` = (Γτ)_i.
#[inline]
pub fn project(theta: f64, v: f64, lower: f64, upper: f64, dlower: f64, dupper: f64) -> f64 {
    if theta >= upper && v > dupper {
        dupper
    } else if theta <= lower && v < dlower {
        dlower
    } else {
        v
    }
}

/// One DPVB step of all parameters: θ̂ ← clamp(θ̂ + h·Proj(Γτ), ρ̂_l(t+h), ρ̂_u(t+h)).
/// `bounds_now` = (ρ̂_l, ρ̂_u, ρ̂̇_l, ρ̂̇_u) at t; `bounds_next` = (ρ̂_l, ρ̂_u) at t + h.
#[inline]
pub fn dpvb_step(
    theta_hat: &mut [f64],
    gamma: &[f64],
    tau: &[f64],
    h: f64,
    bounds_now: (&[f64], &[f64], &[f64], &[f64]),
    bounds_next: (&[f64], &[f64]),
) {
    let (lo, up, dlo, dup) = bounds_now;
    let (lo1, up1) = bounds_next;
    for i in 0..theta_hat.len() {
        let v = project(theta_hat[i], gamma[i] * tau[i], lo[i], up[i], dlo[i], dup[i]);
        let next = theta_hat[i] + h * v;
        // clamp without f64::clamp's panic on lo1 > up1 (cannot happen: shrink freezes first)
        theta_hat[i] = next.max(lo1[i]).min(up1[i]);
    }
}

/// P2 (27): θ̃ᵀ[Γ⁻¹Proj(Γτ) − τ] ≤ 0 for θ inside the bounds (Γ_i > 0 entries only).
pub fn p2_value(
    theta_hat: &[f64],
    theta: &[f64],
    gamma: &[f64],
    tau: &[f64],
    bounds_now: (&[f64], &[f64], &[f64], &[f64]),
) -> f64 {
    let (lo, up, dlo, dup) = bounds_now;
    let mut acc = 0.0;
    for i in 0..theta_hat.len() {
        if gamma[i] <= 0.0 {
            continue;
        }
        let v = project(theta_hat[i], gamma[i] * tau[i], lo[i], up[i], dlo[i], dup[i]);
        acc += (theta_hat[i] - theta[i]) * (v / gamma[i] - tau[i]);
    }
    acc
}
