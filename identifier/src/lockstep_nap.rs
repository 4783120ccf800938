//! How long the lock-step identifier naps between polls.
//!
//! In lock-step the controller waits for β only at SMI instants (k = jT/h); between them
//! the identifier has nothing to publish, and every wake-up of it costs the plant, which
//! shares its core, two context switches. So it naps until the next SMI sample is about
//! due, from the samples' pace: a nap is [`SHARE`] of the time the samples still missing
//! before the next SMI instant take, at least [`MIN_NS`] (the fixed nap of real time's
//! `--poll-us` scale) and at most [`MAX_NS`]. Successive naps shrink as the instant nears,
//! so it is there within about one [`MIN_NS`] of its sample.
//!
//! The pace is read from the samples' own publication stamps, one period at a time, and
//! leaves out the period after each SMI instant: that one is the wait for β, this
//! identifier's own lateness in it. (An earlier version timed its own wake-ups: a late
//! wake-up then lengthened the pace, the pace the next nap, and the nap the next wait,
//! and the run settled at about one wait of ~0.5–1.7 ms per SMI instant.)
//!
//! Timing only: which samples it takes and what it publishes are the same (lock-step
//! stays bit-identical to `simulate`).

/// The shortest nap, ns.
pub const MIN_NS: u64 = 20_000;
/// The longest nap, ns (a lock-step run that stalls is polled at least this often).
pub const MAX_NS: u64 = 2_000_000;
/// The share of the expected wait that one nap takes.
pub const SHARE: f64 = 0.7;
/// A period longer than this many times the pace is a stall of the plant (preempted by
/// the host or by a process sharing its core), not its pace, and is left out.
const STALL_FACTOR: f64 = 4.0;
/// The weight of a drain's pace in the smoothed pace when it is faster than that pace ...
const FASTER_WEIGHT: f64 = 0.5;
/// ... and when it is slower. The plant runs faster while this identifier naps than
/// while it wakes it, and a preemption of the plant makes one drain's pace far slower:
/// a pace that follows the fast drains and only drifts towards the slow ones keeps the
/// naps from overshooting the instant.
const SLOWER_WEIGHT: f64 = 0.05;

/// The pace of the samples, and the nap it gives.
#[derive(Debug, Clone)]
pub struct LockstepNap {
    /// Samples per SMI step (T/h).
    ratio: u64,
    /// The last sample taken: (k, its publication stamp, CLOCK_MONOTONIC ns).
    last: Option<(u64, u64)>,
    /// The periods of the current drain that count towards the pace: their sum, ns, and
    /// how many.
    drain_ns: u64,
    drain_periods: u64,
    /// Smoothed wall time per sample, ns (0 = not known yet).
    per_sample_ns: f64,
}

impl LockstepNap {
    pub fn new(ratio: u64) -> Self {
        LockstepNap { ratio: ratio.max(1), last: None, drain_ns: 0, drain_periods: 0, per_sample_ns: 0.0 }
    }

    /// Sample `k`, published at `stamp_ns`, was taken.
    pub fn sample(&mut self, k: u64, stamp_ns: u64) {
        if let Some((k0, s0)) = self.last {
            let after_an_instant = k0 > 0 && k0.is_multiple_of(self.ratio);
            let dt = stamp_ns.saturating_sub(s0);
            let stalled = self.per_sample_ns > 0.0 && dt as f64 > STALL_FACTOR * self.per_sample_ns;
            if k == k0 + 1 && dt > 0 && !after_an_instant && !stalled {
                self.drain_ns += dt;
                self.drain_periods += 1;
            }
        }
        self.last = Some((k, stamp_ns));
    }

    /// The end of a drain: its pace goes into the smoothed pace.
    pub fn drained(&mut self) {
        if self.drain_periods == 0 {
            return;
        }
        let dt = self.drain_ns as f64 / self.drain_periods as f64;
        let w = if dt < self.per_sample_ns { FASTER_WEIGHT } else { SLOWER_WEIGHT };
        self.per_sample_ns = if self.per_sample_ns == 0.0 { dt } else { (1.0 - w) * self.per_sample_ns + w * dt };
        self.drain_ns = 0;
        self.drain_periods = 0;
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

    /// Takes samples `ks` as one drain, published every `pace` ns from `t0` on.
    fn drain(n: &mut LockstepNap, ks: std::ops::RangeInclusive<u64>, t0: u64, pace: u64) {
        let k0 = *ks.start();
        for k in ks {
            n.sample(k, t0 + (k - k0) * pace);
        }
        n.drained();
    }

    #[test]
    fn before_any_pace_the_nap_is_the_shortest() {
        let mut n = LockstepNap::new(200);
        assert_eq!(n.nap_ns(), MIN_NS);
        n.sample(0, 1_000);
        n.drained();
        assert_eq!(n.nap_ns(), MIN_NS);
    }

    #[test]
    fn the_nap_shrinks_as_the_smi_instant_nears() {
        let mut n = LockstepNap::new(200);
        drain(&mut n, 0..=10, 0, 5_000);
        // 190 samples to the instant at k = 200, 5 µs each: 0.7 · 190 · 5 µs
        assert_eq!(n.nap_ns(), 665_000);
        drain(&mut n, 11..=190, 55_000, 5_000);
        assert_eq!(n.nap_ns(), 35_000);
        drain(&mut n, 191..=199, 955_000, 5_000);
        assert_eq!(n.nap_ns(), MIN_NS);
    }

    #[test]
    fn after_the_instant_the_next_one_counts() {
        let mut n = LockstepNap::new(200);
        drain(&mut n, 0..=200, 0, 5_000);
        // 5 µs per sample, 200 to go
        assert_eq!(n.nap_ns(), 700_000);
    }

    #[test]
    fn the_wait_at_an_instant_is_not_the_samples_pace() {
        let mut n = LockstepNap::new(200);
        drain(&mut n, 0..=200, 0, 5_000);
        // a 2 ms wait for β between samples 200 and 201 (this identifier woke late), then
        // 5 µs a sample again: the pace is still 5 µs, so the next nap is not longer
        n.sample(201, 1_000_000 + 2_000_000);
        drain(&mut n, 202..=210, 3_005_000, 5_000);
        assert_eq!(n.nap_ns(), 665_000, "190 samples to go at 5 µs");
        // nor does a late wake-up of its own change the pace: only the stamps count
        drain(&mut n, 211..=399, 3_050_000, 5_000);
        assert_eq!(n.nap_ns(), MIN_NS);
    }

    #[test]
    fn a_gap_in_the_samples_is_not_a_period() {
        let mut n = LockstepNap::new(200);
        drain(&mut n, 0..=10, 0, 5_000);
        n.sample(20, 1_000_000);
        n.drained();
        assert_eq!(n.nap_ns(), (180.0 * 5_000.0 * SHARE) as u64);
    }

    #[test]
    fn a_slow_run_naps_at_most_the_longest() {
        let mut n = LockstepNap::new(200);
        drain(&mut n, 0..=1, 0, 1_000_000_000);
        assert_eq!(n.nap_ns(), MAX_NS);
    }
}
