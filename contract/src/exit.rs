//! The exit codes of the stack's processes (plant side, controller, identifier), as
//! docs/plant-contract.md ("Exit codes") lists them: every process's `run()` returns one,
//! `smiarc conformance` reads the plant's status back through [`ExitCode::from_code`].

/// How a stack process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitCode {
    /// The run ended as planned, or STOP / SIGINT / SIGTERM ended it: report written,
    /// FINISHED announced.
    Ok = 0,
    /// Bad input or set-up: an invalid argument or scenario, ports that cannot be
    /// created. Nothing ran; the error is the last line on stderr.
    Error = 2,
    /// A peer never came: no START within `--peer-timeout`, a lock-step peer silent for
    /// `--peer-timeout`, a drive that cannot be enabled or runs another cycle time.
    /// FAILED announced, report written.
    NoPeer = 3,
    /// A peer went stale during the run (the controller or identifier found no sample for
    /// its stale limit). FAILED announced with `fail_reason::PEER_STALE`, report written.
    PeerStale = 4,
}

impl ExitCode {
    /// The process exit status.
    pub fn code(self) -> i32 {
        self as i32
    }

    /// The exit code of a status, if it is one of these.
    pub fn from_code(code: i32) -> Option<ExitCode> {
        [ExitCode::Ok, ExitCode::Error, ExitCode::NoPeer, ExitCode::PeerStale].into_iter().find(|c| c.code() == code)
    }

    /// Whether the process ended normally (FINISHED, not FAILED).
    pub fn is_ok(self) -> bool {
        self == ExitCode::Ok
    }
}

impl From<ExitCode> for std::process::ExitCode {
    fn from(c: ExitCode) -> std::process::ExitCode {
        std::process::ExitCode::from(c as u8)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip() {
        for c in [ExitCode::Ok, ExitCode::Error, ExitCode::NoPeer, ExitCode::PeerStale] {
            assert_eq!(ExitCode::from_code(c.code()), Some(c));
        }
        assert_eq!(ExitCode::from_code(1), None);
        assert_eq!(ExitCode::PeerStale.code(), 4);
    }
}
