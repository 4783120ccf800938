//! Validation of the `multisine` and `chirp` fields (errors name the field).

use crate::scenario::{non_negative, positive, ConfigError};
use crate::signals::MAX_COMPONENTS;
use crate::trajectory::{required, Trajectory};

pub(crate) fn multisine(t: &Trajectory) -> Result<(), ConfigError> {
    let n = t.frequencies_hz.len();
    if n == 0 || n > MAX_COMPONENTS {
        return Err(ConfigError::new(
            "trajectory.frequencies_hz",
            format!("must list 1..={MAX_COMPONENTS} frequencies, Hz (got {n})"),
        ));
    }
    for (i, f) in t.frequencies_hz.iter().enumerate() {
        positive(&format!("trajectory.frequencies_hz[{i}]"), *f)?;
    }
    if t.amplitudes.len() != n {
        return Err(ConfigError::new(
            "trajectory.amplitudes",
            format!("must have one amplitude per frequency ({n}), m (got {})", t.amplitudes.len()),
        ));
    }
    for (i, a) in t.amplitudes.iter().enumerate() {
        non_negative(&format!("trajectory.amplitudes[{i}]"), *a)?;
    }
    if !t.phases.is_empty() && t.phases.len() != n {
        return Err(ConfigError::new(
            "trajectory.phases",
            format!("must have one phase per frequency ({n}), rad, or be left out (all 0; got {})", t.phases.len()),
        ));
    }
    if let Some(i) = t.phases.iter().position(|p| !p.is_finite()) {
        return Err(ConfigError::new(format!("trajectory.phases[{i}]"), "must be finite, rad"));
    }
    Ok(())
}

pub(crate) fn chirp(t: &Trajectory, order: usize) -> Result<(), ConfigError> {
    if order > 3 {
        return Err(ConfigError::new(
            "trajectory.kind",
            format!("\"chirp\" gives x_d up to x⃛_d: model.order must be at most 3 (got {order})"),
        ));
    }
    non_negative("trajectory.amplitude", required("trajectory.amplitude", t.amplitude, "chirp")?)?;
    non_negative("trajectory.f0_hz", required("trajectory.f0_hz", t.f0_hz, "chirp")?)?;
    non_negative("trajectory.f1_hz", required("trajectory.f1_hz", t.f1_hz, "chirp")?)?;
    positive("trajectory.sweep_s", required("trajectory.sweep_s", t.sweep_s, "chirp")?)
}
