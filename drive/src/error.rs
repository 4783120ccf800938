//! The drive crate's errors: [`DriveError`] for the emulator processes (`drive-emu`,
//! `ecat-emu`), with nested kinds ([`UnitsError`], [`EcatError`](crate::ecat::error::EcatError)).
//! The bridge reports through the role runtime's `ShellError` (its `Role` variant keeps
//! these as they are).

use crate::ecat::error::EcatError;
use smiarc_contract::ConfigError;

/// A drive unit (force constant, rated current, encoder resolution) that is not a
/// finite number > 0.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{name} must be finite and > 0 (got {value})")]
pub struct UnitsError {
    pub name: &'static str,
    pub value: f64,
}

/// Why an emulator could not run.
#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    /// The scenario or an override is invalid (names the field).
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Units(#[from] UnitsError),
    /// The scenario's control period is no CiA 402 cycle time (0x60C2).
    #[error("rates.control_period_s = {0} s is not a drive cycle time (0x60C2: 1..=255 · 10^-9..0 s)")]
    CycleTime(f64),
    /// `--sm-watchdog-ms` out of the ESC watchdog's range.
    #[error("--sm-watchdog-ms {0} is not 0..=6553.5")]
    Watchdog(f64),
    #[error(transparent)]
    Ecat(#[from] EcatError),
    /// A socket, an interface or a file refused (`what` says which).
    #[error("{what}: {source}")]
    Io { what: String, source: std::io::Error },
    /// The counters could not be written as JSON.
    #[error("cannot write the report: {0}")]
    Json(#[from] serde_json::Error),
}

impl DriveError {
    /// An [`DriveError::Io`] maker for `map_err`.
    pub fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> DriveError {
        let what = what.into();
        move |source| DriveError::Io { what, source }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_value() {
        let e = DriveError::from(UnitsError { name: "rated current", value: 0.0 });
        assert_eq!(e.to_string(), "rated current must be finite and > 0 (got 0)");
        assert!(DriveError::CycleTime(0.0003).to_string().starts_with("rates.control_period_s = 0.0003 s"));
    }
}
