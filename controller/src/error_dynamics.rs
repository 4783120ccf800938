//! The switching-function-like quantity s and the regressor φ_c, eqs. (30)–(32).
//!
//! s = (d/dt + λ)ⁿ⁻¹ e = λ̄ᵀē (31), λ̄_i = C(n−1, i)·λⁿ⁻¹⁻ⁱ (i = 0 … n−1, λ̄_{n−1} = 1),
//! ē = [e, ė, …, e⁽ⁿ⁻¹⁾], e = x − x_d.
//!
//! Differentiating, θ_xn ṡ = θ_xn(x⁽ⁿ⁾ − x_d⁽ⁿ⁾) + θ_xn Σ_{i<n−1} λ̄_i e⁽ⁱ⁺¹⁾, so with (1)
//!
//! θ_xn ṡ = u + φ_cᵀθ + Δ,  φ_c = [φ_xn, φ(x̄)ᵀ]ᵀ,
//! φ_xn = Σ_{i=0}^{n−2} λ̄_i e⁽ⁱ⁺¹⁾ − x_d⁽ⁿ⁾                                   (32)
//!
//! (docs/paper-notes.md item 4: φ_xn uses the *derivative* part of the error). For n = 2:
//! s = ė + λe and φ_c = [λė − ẍ_d, −ẋ, −S_f(ẋ), −1].

use smiarc_contract::ModelStructure;

/// λ̄ of (31) for order n: binomial coefficients times powers of λ.
pub fn lambda_bar(n: usize, lambda: f64, out: &mut [f64]) {
    // C(n−1, i)·λ^{n−1−i}
    for (i, o) in out.iter_mut().enumerate().take(n) {
        let mut c = 1.0;
        for j in 0..i {
            c = c * ((n - 1 - j) as f64) / ((j + 1) as f64);
        }
        *o = c * lambda.powi((n - 1 - i) as i32);
    }
}

/// Computes s (returned) and φ_c (into `phi_c`, p entries) from the state `xbar`
/// (n entries), the desired derivatives `xd` = [x_d … x_d⁽ⁿ⁾] (n + 1 entries) and λ̄.
/// Also writes ē into `e_bar` (n entries).
#[inline]
pub fn s_and_phi_c(
    model: &ModelStructure,
    lambda_bar: &[f64],
    xbar: &[f64],
    xd: &[f64],
    e_bar: &mut [f64],
    phi_c: &mut [f64],
) -> f64 {
    let n = model.order;
    let mut s = 0.0;
    for i in 0..n {
        e_bar[i] = xbar[i] - xd[i];
        s += lambda_bar[i] * e_bar[i];
    }
    let mut phi_xn = -xd[n];
    for i in 0..n.saturating_sub(1) {
        phi_xn += lambda_bar[i] * e_bar[i + 1];
    }
    phi_c[0] = phi_xn;
    model.phi(xbar, &mut phi_c[1..]);
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lambda_bar_is_binomial() {
        let mut lb = [0.0; 4];
        lambda_bar(4, 2.0, &mut lb);
        assert_eq!(lb, [8.0, 12.0, 6.0, 1.0]); // (d/dt + 2)³
        let mut lb2 = [0.0; 2];
        lambda_bar(2, 30.0, &mut lb2);
        assert_eq!(lb2, [30.0, 1.0]);
        let mut lb1 = [0.0; 1];
        lambda_bar(1, 30.0, &mut lb1);
        assert_eq!(lb1, [1.0]);
    }
}
