//! How long the lock-step identifier naps between polls.
//!
//! In lock-step the controller waits for β only at SMI instants (k = jT/h); between them
//! the identifier has nothing to publish, and every wake-up of it costs the plant, which
//! shares its core, two context switches. So it naps until the next SMI sample is about
//! due, from the samples' observed pace: a nap is [`SHARE`] of the time the samples still
//! missing before the next SMI instant take, at least [`MIN_NS`] (the fixed nap of real
//! time's `--poll-us` scale) and at most [`MAX_NS`]. Successive naps shrink as the instant
//! nears, so it is there within about one [`MIN_NS`] of its sample. Timing only: which
//! samples it takes and what it publishes are the same (lock-step stays bit-identical to
//! `simulate`).

/// The shortest nap, ns.
pub const MIN_NS: u64 = 20_000;
/// The longest nap, ns (a lock-step run that stalls is polled at least this often).
pub const MAX_NS: u64 = 2_000_000;
/// The share of the expected wait that one nap takes.
pub const SHARE: f64 = 0.7;

/// The pace of the samples, and the nap it gives.
#[derive(Debug, Clone)]
pub struct LockstepNap {
    /// Samples per SMI step (T/h).
    ratio: u64,
    /// The last sample taken and when (CLOCK_MONOTONIC ns); `None` before the first.
    last: Option<(u64, u64)>,
    /// Smoothed wall time per sample, ns (0 = not known yet).
    per_sample_ns: f64,
}

impl LockstepNap {
    pub fn new(ratio: u64) -> Self {
        LockstepNap { ratio: ratio.max(1), last: None, per_sample_ns: 0.0 }
    }

    /// Sample `k` was the last one taken at `now`.
    pub fn taken(&mut self, k: u64, now: u64) {
        if let Some((k0, t0)) = self.last {
            if k > k0 && now > t0 {
                let dt = (now - t0) as f64 / (k - k0) as f64;
                self.per_sample_ns = if self.per_sample_ns == 0.0 { dt } else { 0.8 * self.per_sample_ns + 0.2 * dt };
            }
        }
        self.last = Some((k, now));
    }

    /// The nap after a poll that found nothing, ns.
    pub fn nap_ns(&self) -> u64 {
        let Some((k, _)) = self.last else { return MIN_NS };
        let next_smi = (k / self.ratio + 1) * self.ratio;
        let wait = (next_smi - k) as f64 * self.per_sample_ns * SHARE;
        (wait as u64).clamp(MIN_NS, MAX_NS)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn before_any_pace_the_nap_is_the_shortest() {
        let mut n = LockstepNap::new(200);
        assert_eq!(n.nap_ns(), MIN_NS);
        n.taken(0, 1_000);
        assert_eq!(n.nap_ns(), MIN_NS);
    }

    #[test]
    fn the_nap_shrinks_as_the_smi_instant_nears() {
        let mut n = LockstepNap::new(200);
        // 5 µs per sample
        n.taken(0, 0);
        n.taken(10, 50_000);
        // 190 samples to the instant at k = 200: 0.7 · 190 · 5 µs
        assert_eq!(n.nap_ns(), 665_000);
        n.taken(190, 950_000);
        assert_eq!(n.nap_ns(), 35_000);
        n.taken(199, 995_000);
        assert_eq!(n.nap_ns(), MIN_NS);
    }

    #[test]
    fn after_the_instant_the_next_one_counts() {
        let mut n = LockstepNap::new(200);
        n.taken(0, 0);
        n.taken(200, 1_000_000);
        // 5 µs per sample, 200 to go
        assert_eq!(n.nap_ns(), 700_000);
    }

    #[test]
    fn a_slow_run_naps_at_most_the_longest() {
        let mut n = LockstepNap::new(200);
        n.taken(0, 0);
        n.taken(1, 1_000_000_000);
        assert_eq!(n.nap_ns(), MAX_NS);
    }
}
