//! The sync manager watchdog (ETG.1000.4 §6.3.2): it runs from the last write of the
//! process data outputs (SM2); its time is (the watchdog divider 0x0400 plus 2) × 40 ns
//! times the SM watchdog time (0x0420): 2498 and 1000 at power-on, 100 ms, as real
//! drives have. While the device is in OP and the time runs out, the outputs are no
//! longer valid: the device leaves OP for SAFE-OP with AL status code 0x001B, and the
//! drive application faults (0x8130) if its power stage was on.

/// The watchdog's time from the two registers, ns (0 = disabled).
pub fn time_ns(divider: u16, count: u16) -> u64 {
    (divider as u64 + 2) * 40 * count as u64
}

/// The watchdog's state.
#[derive(Debug, Clone, Default)]
pub struct SmWatchdog {
    last_ns: Option<u64>,
    pub trips: u64,
}

impl SmWatchdog {
    /// Outputs were written (or OP entered): the time starts again.
    pub fn kick(&mut self, now_ns: u64) {
        self.last_ns = Some(now_ns);
    }

    /// Stops it (the device left OP).
    pub fn stop(&mut self) {
        self.last_ns = None;
    }

    /// Whether it runs out at `now_ns` (once: it stops then).
    pub fn expired(&mut self, now_ns: u64, time_ns: u64) -> bool {
        match self.last_ns {
            Some(l) if time_ns > 0 && now_ns.saturating_sub(l) > time_ns => {
                self.last_ns = None;
                self.trips += 1;
                true
            }
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_power_on_watchdog_is_100_ms_and_fires_once() {
        assert_eq!(time_ns(2498, 1000), 100_000_000);
        let mut w = SmWatchdog::default();
        assert!(!w.expired(1_000_000_000, 100_000_000), "not started");
        w.kick(0);
        assert!(!w.expired(100_000_000, 100_000_000));
        assert!(w.expired(100_000_001, 100_000_000));
        assert!(!w.expired(200_000_000, 100_000_000), "once");
        assert_eq!(w.trips, 1);
        w.kick(0);
        assert!(!w.expired(u64::MAX, 0), "time 0 = disabled");
    }
}
