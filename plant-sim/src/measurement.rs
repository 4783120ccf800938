//! What a sensor reports: the true state plus, in fault scenarios, injected outliers.
//!
//! Every `every`-th sample (k = every, 2·every, …) the measured x̄[`index`] is offset by
//! `magnitude` (a spike beyond any noise model, to exercise the identifier's divergence
//! handling). `every = 0` disables it.

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outliers {
    pub every: u64,
    pub index: usize,
    pub magnitude: f64,
}

impl Outliers {
    pub const NONE: Outliers = Outliers { every: 0, index: 0, magnitude: 0.0 };

    /// Writes the measurement of sample `k` of the true state `x` into `out`.
    #[inline]
    pub fn measure(&self, k: u64, x: &[f64], out: &mut [f64]) {
        out[..x.len()].copy_from_slice(x);
        if self.every > 0 && k > 0 && k.is_multiple_of(self.every) {
            out[self.index] += self.magnitude;
        }
    }

    /// Whether sample `k` carries an outlier.
    pub fn is_outlier(&self, k: u64) -> bool {
        self.every > 0 && k > 0 && k.is_multiple_of(self.every)
    }
}
