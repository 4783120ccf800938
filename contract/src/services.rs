//! Service names, all derived from one prefix so several stacks run side by side.
//!
//! | service | pattern | payload | publishers → subscribers |
//! |---|---|---|---|
//! | `<prefix>/plant/sample` | pub/sub | [`PlantSample`] | plant → controller, identifier |
//! | `<prefix>/plant/sample-ready` | event | — | plant → controller (`--wait event`) |
//! | `<prefix>/controller/command` | pub/sub | [`Command`] | controller → plant |
//! | `<prefix>/controller/horizon` | pub/sub | [`Horizon`] | controller → plant |
//! | `<prefix>/controller/telemetry` | pub/sub | [`Telemetry`] | controller → launcher |
//! | `<prefix>/identifier/bounds` | pub/sub | [`Bounds`] | identifier → controller, launcher |
//! | `<prefix>/status` | pub/sub | [`ProcessStatus`] | every process → launcher |
//! | `<prefix>/control` | pub/sub | [`RunControl`] | launcher → every process |
//! | `<prefix>/launcher/health` | pub/sub, history 1 | [`StackHealth`] | launcher → monitors (`smiarc top`), ~10 Hz |
//!
//! [`PlantSample`]: crate::messages::PlantSample
//! [`Command`]: crate::messages::Command
//! [`Horizon`]: crate::messages::Horizon
//! [`Telemetry`]: crate::messages::Telemetry
//! [`Bounds`]: crate::messages::Bounds
//! [`ProcessStatus`]: crate::messages::ProcessStatus
//! [`RunControl`]: crate::messages::RunControl
//! [`StackHealth`]: crate::health::StackHealth

/// The service names of one stack.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    pub prefix: String,
    pub sample: String,
    pub sample_ready: String,
    pub command: String,
    pub horizon: String,
    pub telemetry: String,
    pub bounds: String,
    pub status: String,
    pub control: String,
    pub health: String,
}

/// Why a stack prefix is refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PrefixError {
    /// Empty or longer than 48 characters.
    Length { prefix: String },
    /// A character other than `[A-Za-z0-9_-]`.
    Character { prefix: String, found: char },
}

impl std::fmt::Display for PrefixError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PrefixError::Length { prefix } => write!(f, "prefix `{prefix}` must have 1 to 48 characters"),
            PrefixError::Character { prefix, found } => {
                write!(f, "prefix `{prefix}` may only hold letters, digits, `_` and `-` (found `{found}`)")
            }
        }
    }
}

impl std::error::Error for PrefixError {}

/// Checks a prefix: 1–48 characters of `[A-Za-z0-9_-]` (it also names files in /dev/shm).
pub fn check_prefix(prefix: &str) -> Result<(), PrefixError> {
    if prefix.is_empty() || prefix.len() > 48 {
        return Err(PrefixError::Length { prefix: prefix.into() });
    }
    if let Some(found) = prefix.chars().find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-')) {
        return Err(PrefixError::Character { prefix: prefix.into(), found });
    }
    Ok(())
}

impl ServiceNames {
    pub fn new(prefix: &str) -> Self {
        let s = |name: &str| format!("{prefix}/{name}");
        ServiceNames {
            prefix: prefix.to_string(),
            sample: s("plant/sample"),
            sample_ready: s("plant/sample-ready"),
            command: s("controller/command"),
            horizon: s("controller/horizon"),
            telemetry: s("controller/telemetry"),
            bounds: s("identifier/bounds"),
            status: s("status"),
            control: s("control"),
            health: s("launcher/health"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_derive_from_prefix() {
        let n = ServiceNames::new("t42");
        assert_eq!(n.sample, "t42/plant/sample");
        assert_eq!(n.command, "t42/controller/command");
        assert_ne!(ServiceNames::new("a").bounds, ServiceNames::new("b").bounds);
        assert!(check_prefix("ok_1-x").is_ok());
        assert_eq!(check_prefix("bad/one"), Err(PrefixError::Character { prefix: "bad/one".into(), found: '/' }));
        assert_eq!(check_prefix("").unwrap_err().to_string(), "prefix `` must have 1 to 48 characters");
    }
}
