//! The cycle time both ends of the link agree on: object 0x60C2, interpolation time period
//! (sub-index 1: value, UNSIGNED8; sub-index 2: index, INTEGER8; period = value · 10^index
//! s). A CiA 402 master writes it in PRE-OP; here the master's image carries it every
//! cycle, the drive's answer carries the drive's own, and the drive refuses to enable a
//! power stage for a master whose period is not its own.

/// 0x60C2 as (value, index): period = value · 10^index s. (0, 0) = not given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CycleTime {
    pub value: u8,
    pub index: i8,
}

impl CycleTime {
    /// The encoding of a period in seconds, or `None` when no value 1..=255 with an index
    /// −9..=0 gives it exactly (to 1 ppm).
    pub fn from_seconds(h: f64) -> Option<CycleTime> {
        if !h.is_finite() || h <= 0.0 {
            return None;
        }
        // the largest index (smallest value) that represents h
        for index in (-9i8..=0).rev() {
            let v = h / 10f64.powi(index as i32);
            let r = v.round();
            if (1.0..=255.0).contains(&r) && (v - r).abs() <= 1e-6 * r {
                return Some(CycleTime { value: r as u8, index });
            }
        }
        None
    }

    /// The period in seconds (0 when not given).
    pub fn seconds(self) -> f64 {
        self.value as f64 * 10f64.powi(self.index as i32)
    }

    /// Whether two encodings give the same period (1 ppm).
    pub fn same_as(self, other: CycleTime) -> bool {
        let (a, b) = (self.seconds(), other.seconds());
        a > 0.0 && (a - b).abs() <= 1e-6 * a.max(b)
    }
}

impl std::fmt::Display for CycleTime {
    /// In ms: `1 ms`, `0.1 ms`, `0.25 ms`; `not given` for (0, 0).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.value == 0 {
            return write!(f, "not given");
        }
        let ms = self.seconds() * 1e3;
        let s = format!("{ms:.6}");
        write!(f, "{} ms", s.trim_end_matches('0').trim_end_matches('.'))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periods_encode_exactly_and_compare_by_value() {
        assert_eq!(CycleTime::from_seconds(1e-3), Some(CycleTime { value: 1, index: -3 }));
        assert_eq!(CycleTime::from_seconds(1e-4), Some(CycleTime { value: 1, index: -4 }));
        assert_eq!(CycleTime::from_seconds(2.5e-4), Some(CycleTime { value: 25, index: -5 }));
        assert_eq!(CycleTime::from_seconds(0.0), None);
        assert_eq!(CycleTime::from_seconds(f64::NAN), None);
        assert!(CycleTime { value: 10, index: -4 }.same_as(CycleTime { value: 1, index: -3 }));
        assert!(!CycleTime { value: 1, index: -4 }.same_as(CycleTime { value: 1, index: -3 }));
        assert!(!CycleTime::default().same_as(CycleTime::default()));
        assert_eq!(CycleTime { value: 1, index: -3 }.to_string(), "1 ms");
        assert_eq!(CycleTime { value: 1, index: -4 }.to_string(), "0.1 ms");
        assert_eq!(CycleTime::default().to_string(), "not given");
    }
}
