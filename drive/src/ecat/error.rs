//! Why the EtherCAT master could not bring the drive up or down (ethercrab's own error
//! kept as the source where it gave one).

use crate::cycle_time::CycleTime;
use ethercrab::error::Error as EthercrabError;

/// AL status code 0x0035, invalid sync cycle time: the drive does not run at this period.
pub const AL_INVALID_SYNC_CYCLE_TIME: u16 = 0x0035;

/// What to do about a refusal with AL status `code`, after the stack's `cycle` was set.
fn hint(code: u16, cycle: CycleTime) -> String {
    if code != AL_INVALID_SYNC_CYCLE_TIME {
        return String::new();
    }
    format!(
        ": the drive does not run at the stack's period {cycle} (written to its 0x60C2, interpolation time period) \
         and does not say which cycle time it accepts (see its manual); run the stack at the drive's cycle time \
         (e.g. --scenario paper-1khz for 1 ms, or --set rates.control_period_s=…) or set the drive to {cycle}"
    )
}

/// What the EtherCAT set-up or stop failed on; `what` names the step
/// (e.g. "start-up (INIT → PRE-OP)", "OP → INIT").
#[derive(Debug, thiserror::Error)]
pub enum EcatError {
    /// ethercrab refused a step.
    #[error("EtherCAT {what}: {source}")]
    Step { what: &'static str, source: EthercrabError },
    /// A step got no answer before the set-up's deadline.
    #[error("EtherCAT {what}: no answer in time")]
    Timeout { what: &'static str },
    #[error("EtherCAT: PDU storage already in use")]
    Storage,
    #[error("EtherCAT: {0} devices on the segment, the bridge drives exactly one")]
    DeviceCount(usize),
    #[error("EtherCAT: the drive is gone")]
    Gone,
    /// The drive's process image does not fit the bridge's PDO mapping (bytes).
    #[error("EtherCAT: the drive maps {outputs} output and {inputs} input bytes, the bridge's PDO mapping {want_outputs} and {want_inputs}")]
    Mapping { outputs: usize, inputs: usize, want_outputs: usize, want_inputs: usize },
    /// PRE-OP → OP refused; the drive's AL status code and its text, where it could be
    /// read, and the cycle time the master set (0x60C2), for the hint of a refused one.
    #[error("EtherCAT PRE-OP → OP refused by the drive: AL status code 0x{code:04X} ({text}) ({source}){}", hint(*code, *cycle))]
    RefusedWithCode { code: u16, text: String, source: EthercrabError, cycle: CycleTime },
    #[error("EtherCAT PRE-OP → OP refused ({0})")]
    Refused(EthercrabError),
    /// The ordered stop timed out with the drive in this AL status.
    #[error("EtherCAT OP → INIT: the drive stays in AL status 0x{0:04X}")]
    StaysIn(u16),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_step() {
        assert_eq!(EcatError::Timeout { what: "OP → INIT" }.to_string(), "EtherCAT OP → INIT: no answer in time");
        assert_eq!(EcatError::StaysIn(0x18).to_string(), "EtherCAT OP → INIT: the drive stays in AL status 0x0018");
        let refused = |code| EcatError::RefusedWithCode {
            code,
            text: "Invalid sync cycle time".into(),
            source: EthercrabError::SendFrame,
            cycle: CycleTime { value: 1, index: -4 },
        };
        let m = refused(0x0035).to_string();
        assert!(
            m.starts_with("EtherCAT PRE-OP → OP refused by the drive: AL status code 0x0035 (Invalid sync cycle time)")
        );
        assert!(m.contains("does not run at the stack's period 0.1 ms") && m.contains("--scenario paper-1khz"), "{m}");
        assert!(!refused(0x001D).to_string().contains("paper-1khz"));
        assert_eq!(
            EcatError::DeviceCount(2).to_string(),
            "EtherCAT: 2 devices on the segment, the bridge drives exactly one"
        );
    }
}
