//! Normalisation (6): divide the filtered regression by δ_f so that |Δ'_f| ≤ 1.

use nalgebra::DVector;

/// Writes φ'_f = φ_f/δ_f into `phi_n` and returns u'_f = u_f/δ_f, or `None` when δ_f is not
/// a positive finite number (e.g. δ_f = 0 at the first sample: no update is possible).
#[inline]
pub fn normalise(phi_f: &DVector<f64>, u_f: f64, delta_f: f64, phi_n: &mut DVector<f64>) -> Option<f64> {
    if !(delta_f.is_finite() && delta_f > 0.0) {
        return None;
    }
    let inv = 1.0 / delta_f;
    for (o, v) in phi_n.iter_mut().zip(phi_f.iter()) {
        *o = v * inv;
    }
    Some(u_f * inv)
}
