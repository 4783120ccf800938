//! The known structure of the system class (1):
//!
//! θ_xn x⁽ⁿ⁾ = φ(x̄, t)ᵀ θ_φ + u + Δ(x̄, t),   |Δ| ≤ δ(x̄, t)            (1), (2)
//!
//! x̄ = [x, ẋ, …, x⁽ⁿ⁻¹⁾]. The full parameter vector is θ = [θ_xn, θ_φᵀ]ᵀ (p = m + 1 entries).
//! The basis functions are assembled from [`Basis`] terms; each carries its own sign, so the
//! linear motor (51) reads φ = [−ẋ, −S_f(ẋ), −1] (docs/paper-notes.md item 1).

use serde::{Deserialize, Serialize};

/// One known basis function φ_j(x̄, t) of (1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Basis {
    /// φ_j = −x⁽ⁱ⁾ (index 1: viscous friction −ẋ).
    NegState { index: usize },
    /// φ_j = −S_f(x⁽ⁱ⁾), S_f(v) = (2/π)·arctan(σ v) (docs/paper-notes.md item 3: Coulomb friction).
    NegFriction { index: usize, sigma: f64 },
    /// φ_j = −1 (a constant force, e.g. the nominal d̄ of cogging and disturbance).
    NegConstant,
    /// φ_j = −sin(2π x / pitch) (a cogging-shaped force of known pitch).
    NegSinPosition { pitch: f64 },
}

/// S_f(v) = (2/π)·arctan(σ v): a smooth, bounded (|S_f| < 1) approximation of sgn(v).
#[inline]
pub fn friction_shape(v: f64, sigma: f64) -> f64 {
    std::f64::consts::FRAC_2_PI * (sigma * v).atan()
}

impl Basis {
    /// φ_j(x̄) for the state `xbar` = [x, ẋ, …].
    #[inline]
    pub fn eval(&self, xbar: &[f64]) -> f64 {
        match *self {
            Basis::NegState { index } => -xbar[index],
            Basis::NegFriction { index, sigma } => -friction_shape(xbar[index], sigma),
            Basis::NegConstant => -1.0,
            Basis::NegSinPosition { pitch } => -(std::f64::consts::TAU * xbar[0] / pitch).sin(),
        }
    }

    /// The state index the term reads, if any (for validation against the order n).
    pub fn state_index(&self) -> Option<usize> {
        match *self {
            Basis::NegState { index } | Basis::NegFriction { index, .. } => Some(index),
            Basis::NegConstant | Basis::NegSinPosition { .. } => None,
        }
    }
}

/// Order, basis and uncertainty bound of a model of class (1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelStructure {
    /// n: the order of the highest derivative.
    pub order: usize,
    /// sign(θ_xn), ±1 (known, as the paper assumes).
    pub sign_theta_xn: f64,
    /// δ: the known bound |Δ| ≤ δ (a constant function here).
    pub delta: f64,
    /// φ(x̄, t) as a list of basis terms (m entries).
    pub basis: Vec<Basis>,
    /// Names of θ = [θ_xn, θ_φ…] for reports (p = m + 1 entries).
    pub parameter_names: Vec<String>,
    /// Units of θ for reports, summaries, figures and `top` (p entries, e.g. `["kg",
    /// "N·s/m", "N", "N"]`). Empty: derived from the basis for x in m and u in N
    /// ([`ModelStructure::units`]); set it for any other units.
    #[serde(default)]
    pub parameter_units: Vec<String>,
}

impl ModelStructure {
    /// p = m + 1: the number of unknown parameters.
    pub fn n_params(&self) -> usize {
        self.basis.len() + 1
    }

    /// θ's units: `parameter_units`, or, where it is empty, the units the basis gives for x
    /// in m and u in N: θ_xn multiplies x^(n) (N/(m/sⁿ)), a `neg_state` term x^(i) gives
    /// N/(m/sⁱ), the friction, constant and cogging terms (dimensionless φ) give N.
    pub fn units(&self) -> Vec<String> {
        if !self.parameter_units.is_empty() {
            return self.parameter_units.clone();
        }
        let per_derivative = |i: usize| match i {
            0 => "N/m".to_string(),
            1 => "N·s/m".to_string(),
            2 => "kg".to_string(),
            i => format!("N·s^{i}/m"),
        };
        let mut u = vec![per_derivative(self.order)];
        u.extend(self.basis.iter().map(|b| match *b {
            Basis::NegState { index } => per_derivative(index),
            Basis::NegFriction { .. } | Basis::NegConstant | Basis::NegSinPosition { .. } => "N".to_string(),
        }));
        u
    }

    /// Writes φ(x̄) into `out` (length m). Allocates nothing.
    #[inline]
    pub fn phi(&self, xbar: &[f64], out: &mut [f64]) {
        for (o, b) in out.iter_mut().zip(self.basis.iter()) {
            *o = b.eval(xbar);
        }
    }

    /// δ(x̄, t): the bound of |Δ| (2).
    #[inline]
    pub fn delta_bound(&self, _xbar: &[f64], _t: f64) -> f64 {
        self.delta
    }
}
