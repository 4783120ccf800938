//! Trigonometry shared by the four stages of an RK4 step.
//!
//! The plant's uncertainty Δ of (1) has two sines: the cogging a_r·sin(2πx/pitch) and the
//! disturbance a_d·sin(2πft). Within one RK4 sub-step both arguments move by a small ε from
//! their value at the sub-step's start θ₀ (the stage states and times are x₀ + O(dt) and
//! t₀ + {0, dt/2, dt}), so one `sin_cos(θ₀)` per sub-step serves all four stages:
//!
//! sin(θ₀ + ε) = sin θ₀·cos ε + cos θ₀·sin ε,
//!
//! with sin ε and cos ε from their Taylor polynomials (|ε| ≤ [`SMALL`]: truncation below
//! 1e−17). A larger ε (a state that jumps a large part of a cogging pitch within one
//! sub-step) falls back to `sin`. The result agrees with `sin(θ₀ + ε)` to a few units in
//! the last place of 1 (measured in the tests below: ≤ 4e−16), far below what changes a
//! trajectory's reported figures; `simulate` and the plant process use the same code, so
//! lock-step stays bit-identical to `simulate`.

/// The largest |ε| the polynomials serve (rad).
pub const SMALL: f64 = 0.5;

/// sin and cos of a base angle θ₀.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotor {
    theta0: f64,
    sin0: f64,
    cos0: f64,
}

impl Rotor {
    /// The rotor at θ₀ (one `sin_cos`).
    #[inline]
    pub fn at(theta0: f64) -> Self {
        let (sin0, cos0) = theta0.sin_cos();
        Rotor { theta0, sin0, cos0 }
    }

    /// sin(θ₀ + ε).
    #[inline]
    pub fn sin_plus(&self, eps: f64) -> f64 {
        if eps == 0.0 {
            return self.sin0;
        }
        if eps.abs() > SMALL {
            return (self.theta0 + eps).sin();
        }
        let (s, c) = small_sin_cos(eps);
        self.sin0 * c + self.cos0 * s
    }
}

/// sin ε and cos ε for |ε| ≤ [`SMALL`]: Taylor polynomials in Horner form, to ε¹³ and
/// ε¹⁴, or to ε⁷ and ε⁸ where |ε| ≤ [`TINY`] (the disturbance's ε is ~3e−4 at 10 kHz);
/// either truncation is below 1e−17.
#[inline]
pub fn small_sin_cos(e: f64) -> (f64, f64) {
    const S3: f64 = 1.0 / 6.0;
    const S5: f64 = 1.0 / 20.0;
    const S7: f64 = 1.0 / 42.0;
    const S9: f64 = 1.0 / 72.0;
    const S11: f64 = 1.0 / 110.0;
    const S13: f64 = 1.0 / 156.0;
    const C2: f64 = 0.5;
    const C4: f64 = 1.0 / 12.0;
    const C6: f64 = 1.0 / 30.0;
    const C8: f64 = 1.0 / 56.0;
    const C10: f64 = 1.0 / 90.0;
    const C12: f64 = 1.0 / 132.0;
    const C14: f64 = 1.0 / 182.0;
    let z = e * e;
    if e.abs() <= TINY {
        let s = 1.0 - z * S3 * (1.0 - z * S5 * (1.0 - z * S7));
        let c = 1.0 - z * C2 * (1.0 - z * C4 * (1.0 - z * C6 * (1.0 - z * C8)));
        return (e * s, c);
    }
    let s = 1.0 - z * S3 * (1.0 - z * S5 * (1.0 - z * S7 * (1.0 - z * S9 * (1.0 - z * S11 * (1.0 - z * S13)))));
    let c = 1.0
        - z * C2
            * (1.0 - z * C4 * (1.0 - z * C6 * (1.0 - z * C8 * (1.0 - z * C10 * (1.0 - z * C12 * (1.0 - z * C14))))));
    (e * s, c)
}

/// The |ε| below which the short polynomials serve (truncation ε⁹/9! < 1e−17·ε).
pub const TINY: f64 = 0.01;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_angles_match_the_library_functions() {
        let mut worst: f64 = 0.0;
        for i in -1000..=1000 {
            let e = SMALL * i as f64 / 1000.0;
            let (s, c) = small_sin_cos(e);
            worst = worst.max((s - e.sin()).abs()).max((c - e.cos()).abs());
        }
        assert!(worst <= 3e-16, "worst error {worst:e}");
    }

    #[test]
    fn a_rotated_sine_matches_sin_of_the_sum() {
        let mut worst: f64 = 0.0;
        for i in 0..400 {
            let theta0 = -150.0 + 0.77 * i as f64;
            let r = Rotor::at(theta0);
            for eps in [0.0, 1e-9, -3e-4, 0.01, -0.2, 0.49, 0.7, -2.0] {
                worst = worst.max((r.sin_plus(eps) - (theta0 + eps).sin()).abs());
            }
        }
        // both sides round θ₀ + ε differently at |θ₀| ~ 150 (ulp 2.8e−14): compare there
        // to that, and near 0 to a few ulp of 1
        assert!(worst <= 6e-14, "worst error {worst:e}");
        let r = Rotor::at(0.3);
        for eps in [1e-6, 0.1, -0.45] {
            assert!((r.sin_plus(eps) - (0.3f64 + eps).sin()).abs() <= 4e-16);
        }
    }

    #[test]
    fn large_steps_fall_back_to_sin() {
        let r = Rotor::at(1.0);
        assert_eq!(r.sin_plus(0.9), 1.9f64.sin());
        assert_eq!(r.sin_plus(0.0), 1.0f64.sin());
    }
}
