//! SI ↔ drive units at the bridge's edge: force = force constant × current, rated force
//! = force constant × rated current (the "rated torque" of a linear motor, 100 % =
//! 1000 ‰), position = increments / resolution.

/// A drive's unit settings (all configured; the defaults fit the paper's example:
/// u_max = 20 N is 50 % of rated, 1 ‰ = 0.04 N; 0.1 µm encoder increments).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Units {
    /// Force constant K_F, N/A.
    pub force_constant: f64,
    /// Rated current, A (the 1000 ‰ of target torque 0x6071).
    pub rated_current: f64,
    /// Encoder increments per metre.
    pub counts_per_m: f64,
}

impl Default for Units {
    fn default() -> Self {
        Units { force_constant: 10.0, rated_current: 4.0, counts_per_m: 1e7 }
    }
}

impl Units {
    pub fn validate(&self) -> Result<(), crate::error::UnitsError> {
        for (n, v) in [
            ("force constant", self.force_constant),
            ("rated current", self.rated_current),
            ("encoder resolution", self.counts_per_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(crate::error::UnitsError { name: n, value: v });
            }
        }
        Ok(())
    }

    /// Rated force, N.
    pub fn rated_force(&self) -> f64 {
        self.force_constant * self.rated_current
    }

    /// One per-mille step, N.
    pub fn force_resolution(&self) -> f64 {
        self.rated_force() / 1000.0
    }

    /// N → per-mille of rated (rounded, clamped to i16).
    pub fn force_to_permille(&self, f: f64) -> i16 {
        let p = (1000.0 * f / self.rated_force()).round();
        if p.is_nan() {
            0
        } else {
            p.clamp(i16::MIN as f64, i16::MAX as f64) as i16
        }
    }

    /// Per-mille of rated → N.
    pub fn permille_to_force(&self, p: i16) -> f64 {
        p as f64 * self.rated_force() / 1000.0
    }

    /// Current (A) of a per-mille value.
    pub fn permille_to_current(&self, p: i16) -> f64 {
        p as f64 * self.rated_current / 1000.0
    }

    /// m → increments (rounded, wrapping like a 32-bit position counter).
    pub fn m_to_counts(&self, x: f64) -> i32 {
        let c = (x * self.counts_per_m).round();
        if c.is_finite() {
            (c as i64) as i32
        } else {
            0
        }
    }

    pub fn counts_to_m(&self, c: i32) -> f64 {
        c as f64 / self.counts_per_m
    }

    /// m/s → increments/s (rounded, saturating).
    pub fn mps_to_counts(&self, v: f64) -> i32 {
        let c = (v * self.counts_per_m).round();
        if c.is_nan() {
            0
        } else {
            c.clamp(i32::MIN as f64, i32::MAX as f64) as i32
        }
    }

    pub fn counts_to_mps(&self, c: i32) -> f64 {
        c as f64 / self.counts_per_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_per_mille_round_trip_within_half_a_step() {
        let u = Units::default();
        assert_eq!(u.rated_force(), 40.0);
        assert_eq!(u.force_to_permille(20.0), 500);
        assert_eq!(u.force_to_permille(-20.0), -500);
        assert_eq!(u.force_to_permille(0.019), 0);
        assert_eq!(u.force_to_permille(0.021), 1);
        assert_eq!(u.force_to_permille(1e9), i16::MAX);
        assert_eq!(u.force_to_permille(f64::NAN), 0);
        for i in -2000..=2000 {
            let f = i as f64 * 0.01;
            assert!((u.permille_to_force(u.force_to_permille(f)) - f).abs() <= 0.5 * u.force_resolution() + 1e-12);
        }
        assert_eq!(u.permille_to_current(500), 2.0);
    }

    #[test]
    fn encoder_counts_quantise_to_the_resolution() {
        let u = Units { counts_per_m: 1e6, ..Default::default() };
        assert_eq!(u.m_to_counts(0.5), 500_000);
        assert_eq!(u.m_to_counts(-1.2345674e-3), -1235);
        assert!((u.counts_to_m(u.m_to_counts(0.1234567)) - 0.1234567).abs() <= 0.5e-6);
        assert_eq!(u.mps_to_counts(0.25), 250_000);
        assert_eq!(u.counts_to_mps(-3), -3e-6);
        // a 32-bit position counter wraps
        let w = Units { counts_per_m: 1e9, ..Default::default() };
        assert_eq!(w.m_to_counts(3.0), (3_000_000_000i64) as i32);
        assert!(Units { force_constant: 0.0, ..Default::default() }.validate().is_err());
    }
}
