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
//! The pace is read from the samples' own publication stamps, one period at a time. It
//! leaves out the period after each SMI instant (that one is the wait for β, this
//! identifier's own lateness in it) and periods over [`STALL_FACTOR`] times the pace (the
//! plant preempted), unless [`STALLED_DRAINS`] drains in a row had nothing else; it moves
//! half way towards a faster drain and a twentieth of the way towards a slower one.
//! (An earlier version timed its own wake-ups: a late
//! wake-up then lengthened the pace, the pace the next nap, and the nap the next wait,
//! and the run settled at about one wait of ~0.5–1.7 ms per SMI instant.)
//!
//! Timing only: which samples it takes and what it publishes are the same (lock-step
//! stays bit-identical to `simulate`).

use smiarc_contract::scenario::is_smi_instant;

/// The shortest nap, ns.
pub const MIN_NS: u64 = 20_000;
/// The longest nap, ns (a lock-step run that stalls is polled at least this often).
pub const MAX_NS: u64 = 2_000_000;
/// The share of the expected wait that one nap takes.
pub const SHARE: f64 = 0.7;
/// A period longer than this many times the pace is a stall of the plant (preempted by
/// the host or by a process sharing its core), not its pace, and is left out.
const STALL_FACTOR: f64 = 4.0;
/// Drains in a row made only of "stalls" after which they are the pace.
const STALLED_DRAINS: u32 = 3;
/// The weight of a drain's pace in the smoothed pace when it is faster than that pace ...
const FASTER_WEIGHT: f64 = 0.5;
/// ... and when it is slower. The plant runs faster while this identifier naps than
/// while it wakes it, and a preemption of the plant makes one drain's pace far slower:
/// a pace that follows the fast drains and only drifts towards the slow ones keeps the
/// naps from overshooting the instant.
const SLOWER_WEIGHT: f64 = 0.05;

/// Periods between consecutive samples: their sum and how many.
#[derive(Debug, Clone, Copy, Default)]
struct Periods {
    ns: u64,
    n: u64,
}

impl Periods {
    fn add(&mut self, dt: u64) {
        self.ns += dt;
        self.n += 1;
    }

    /// The mean period, ns (`None` without one).
    fn mean(&self) -> Option<f64> {
        (self.n > 0).then(|| self.ns as f64 / self.n as f64)
    }
}

/// The pace of the samples, and the nap it gives.
#[derive(Debug, Clone)]
pub struct LockstepNap {
    /// Samples per SMI step (T/h).
    ratio: u64,
    /// The last sample taken: k and its publication stamp (CLOCK_MONOTONIC ns); `None`
    /// before the first.
    last: Option<(u64, u64)>,
    /// The current drain's periods that count towards the pace.
    paced: Periods,
    /// The current drain's periods left out as stalls.
    stalled: Periods,
    /// Drains in a row whose every period was left out as a stall.
    stalled_drains: u32,
    /// Smoothed wall time per sample, ns (0 = not known yet).
    per_sample_ns: f64,
}

impl LockstepNap {
    pub fn new(ratio: u64) -> Self {
        LockstepNap {
            ratio: ratio.max(1),
            last: None,
            paced: Periods::default(),
            stalled: Periods::default(),
            stalled_drains: 0,
            per_sample_ns: 0.0,
        }
    }

    /// Sample `k`, published at `stamp_ns`, was taken.
    pub fn sample(&mut self, k: u64, stamp_ns: u64) {
        if let Some((k0, s0)) = self.last {
            let after_an_instant = is_smi_instant(k0, self.ratio);
            let dt = stamp_ns.saturating_sub(s0);
            if k == k0 + 1 && dt > 0 && !after_an_instant {
                if self.per_sample_ns > 0.0 && dt as f64 > STALL_FACTOR * self.per_sample_ns {
                    self.stalled.add(dt);
                } else {
                    self.paced.add(dt);
                }
            }
        }
        self.last = Some((k, stamp_ns));
    }

    /// The end of a drain: its pace goes into the smoothed pace. A plant that really slowed
    /// down (every period of [`STALLED_DRAINS`] drains in a row a "stall") is taken at its
    /// word, so the pace cannot stay stuck below the plant's.
    pub fn drained(&mut self) {
        let (paced, stalled) = (std::mem::take(&mut self.paced), std::mem::take(&mut self.stalled));
        let dt = if let Some(dt) = paced.mean() {
            self.stalled_drains = 0;
            dt
        } else if let Some(dt) = stalled.mean() {
            self.stalled_drains += 1;
            if self.stalled_drains < STALLED_DRAINS {
                return;
            }
            self.stalled_drains = 0;
            dt
        } else {
            return;
        };
        let w = if dt < self.per_sample_ns { FASTER_WEIGHT } else { SLOWER_WEIGHT };
        self.per_sample_ns = if self.per_sample_ns == 0.0 { dt } else { (1.0 - w) * self.per_sample_ns + w * dt };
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
        // a 15 µs wait for β between samples 200 and 201 (under the stall limit of 4×
        // the pace), then 5 µs a sample again: the pace is still 5 µs
        n.sample(201, 1_000_000 + 15_000);
        drain(&mut n, 202..=210, 1_020_000, 5_000);
        assert_eq!(n.nap_ns(), 665_000, "190 samples to go at 5 µs");
    }

    #[test]
    fn a_gap_in_the_samples_is_not_a_period() {
        let mut n = LockstepNap::new(200);
        drain(&mut n, 0..=10, 0, 5_000);
        // samples 11 to 19 never came: the 15 µs to sample 20 are not one period
        n.sample(20, 50_000 + 15_000);
        n.drained();
        assert_eq!(n.nap_ns(), (180.0 * 5_000.0 * SHARE) as u64);
    }

    #[test]
    fn a_stall_of_the_plant_is_left_out() {
        let mut n = LockstepNap::new(200);
        drain(&mut n, 0..=10, 0, 5_000);
        // one period of 1 ms (the plant preempted) among 5 µs ones
        n.sample(11, 50_000 + 1_000_000);
        drain(&mut n, 12..=20, 1_055_000, 5_000);
        assert_eq!(n.nap_ns(), (180.0 * 5_000.0 * SHARE) as u64);
    }

    #[test]
    fn the_pace_follows_a_faster_drain_half_way_and_a_slower_one_a_little() {
        let mut n = LockstepNap::new(200);
        drain(&mut n, 0..=10, 0, 4_000);
        drain(&mut n, 11..=20, 42_000, 2_000); // 0.5 · 4 + 0.5 · 2 µs = 3 µs
        assert_eq!(n.nap_ns(), 378_000, "180 samples to go at 3 µs");
        drain(&mut n, 21..=30, 71_000, 11_000); // 0.95 · 3 + 0.05 · 11 µs = 3.4 µs
        assert_eq!(n.nap_ns(), 404_600, "170 samples to go at 3.4 µs");
    }

    #[test]
    fn a_plant_that_really_slowed_down_is_taken_at_its_word() {
        let mut n = LockstepNap::new(2_000);
        drain(&mut n, 0..=10, 0, 1_000);
        // from here on 10 µs a sample: every period is over 4× the pace
        let mut t = 20_000;
        for d in 0..2 {
            drain(&mut n, 11 + 10 * d..=20 + 10 * d, t, 10_000);
            t += 100_000;
            let to_go = 2_000 - (20 + 10 * d);
            assert_eq!(n.nap_ns(), (to_go as f64 * 1_000.0 * SHARE) as u64, "still 1 µs after drain {d}");
        }
        drain(&mut n, 31..=40, t, 10_000);
        // the third: 0.95 · 1 + 0.05 · 10 µs = 1.45 µs, 1 960 samples to go
        let pace = (1.0 - 0.05) * 1_000.0 + 0.05 * 10_000.0;
        assert_eq!(n.nap_ns(), (1_960.0 * pace * SHARE) as u64, "about 1.99 ms");
    }

    #[test]
    fn a_slow_run_naps_at_most_the_longest() {
        let mut n = LockstepNap::new(200);
        drain(&mut n, 0..=1, 0, 1_000_000_000);
        assert_eq!(n.nap_ns(), MAX_NS);
    }
}
