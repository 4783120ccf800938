//! The bounds' latency: from the SMI instant (the publication of the sample at which the
//! identifier computed β, `Bounds::sample_k`) to the controller's receipt of that β. Both
//! times are the controller host's CLOCK_MONOTONIC (the sample's stamp is the plant's, on
//! the same host), so the figure needs no clock synchronisation, also when the identifier
//! runs on another host (docs/distributed.md).
//!
//! The controller notes the stamp of each SMI-instant sample in a fixed ring (no
//! allocation in the loop); a β whose instant has left the ring (older than
//! [`RING`] SMI periods) is not timed, and counted.

/// SMI instants remembered: 20.48 s at the paper's 50 Hz (16 KiB). A β over a slow link
/// (Zenoh to an identifier starved of CPU: CI saw every β of a 10 s run more than 1.28 s
/// late, the ring's span when it held 64) is still timed, so the figure shows the delay
/// instead of leaving it out.
pub const RING: usize = 1024;

/// The stamps of the recent SMI-instant samples.
#[derive(Debug, Clone)]
pub struct SmiInstants {
    ratio: u64,
    ring: [(u64, u64); RING],
    /// β whose instant was no longer (or never) in the ring.
    pub untimed: u64,
}

impl SmiInstants {
    /// `ratio` = T/h, control periods per SMI period.
    pub fn new(ratio: u64) -> Self {
        SmiInstants { ratio: ratio.max(1), ring: [(u64::MAX, 0); RING], untimed: 0 }
    }

    /// Sample `k`, published at `stamp_ns`, arrived (noted if it is an SMI instant).
    #[inline]
    pub fn sample(&mut self, k: u64, stamp_ns: u64) {
        if k.is_multiple_of(self.ratio) {
            self.ring[((k / self.ratio) as usize) % RING] = (k, stamp_ns);
        }
    }

    /// The latency of a β computed at `sample_k`, received at `now_ns`.
    #[inline]
    pub fn age(&mut self, sample_k: u64, now_ns: u64) -> Option<u64> {
        let (k, stamp) = self.ring[((sample_k / self.ratio) as usize) % RING];
        if k == sample_k {
            Some(now_ns.saturating_sub(stamp))
        } else {
            self.untimed += 1;
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bound_is_timed_from_its_smi_instant() {
        let mut s = SmiInstants::new(200);
        for k in 0..1000u64 {
            s.sample(k, 1_000 + k * 100_000);
        }
        // β of sample 800 (stamped 80.001 ms) received at 81.5 ms
        assert_eq!(s.age(800, 81_500_000), Some(81_500_000 - 80_001_000));
        // an instant that never came is not timed, and counted
        assert_eq!(s.age(1200, 90_000_000), None);
        // one pushed out of the ring by newer instants is not timed either
        for k in 1000..(RING as u64 + 10) * 200 {
            s.sample(k, k);
        }
        assert_eq!(s.age(800, 1), None);
        assert_eq!(s.untimed, 2);
    }
}
