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

/// Checks a prefix: 1–48 characters of `[A-Za-z0-9_-]` (it also names files in /dev/shm).
pub fn check_prefix(prefix: &str) -> Result<(), String> {
    if prefix.is_empty() || prefix.len() > 48 {
        return Err(format!("prefix `{prefix}` must have 1 to 48 characters"));
    }
    if let Some(c) = prefix.chars().find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-')) {
        return Err(format!("prefix `{prefix}` may only hold letters, digits, `_` and `-` (found `{c}`)"));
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
        assert!(check_prefix("bad/one").is_err());
        assert!(check_prefix("").is_err());
    }
}
