//! The CiA 402 drive state machine (IEC 61800-7-201), as far as cyclic synchronous torque
//! mode needs it.
//!
//! Statusword 0x6041 (bits 0–3, 5, 6 give the state; mask 0x006F):
//!
//! | state | pattern | value |
//! |---|---|---|
//! | not ready to switch on | xxxx xxxx x0xx 0000 | 0x0000 |
//! | switch on disabled | x1xx 0000 | 0x0040 |
//! | ready to switch on | x01x 0001 | 0x0021 |
//! | switched on | x01x 0011 | 0x0023 |
//! | operation enabled | x01x 0111 | 0x0027 |
//! | quick stop active | x00x 0111 | 0x0007 |
//! | fault reaction active | x0xx 1111 | 0x000F |
//! | fault | x0xx 1000 | 0x0008 |
//!
//! Further bits: 4 voltage enabled, 7 warning, 9 remote, 10 target reached.
//!
//! Controlword 0x6040 commands (bits 0 switch on, 1 enable voltage, 2 quick stop (active
//! low), 3 enable operation, 7 fault reset on its rising edge):
//!
//! | command | bits 7, 3–0 | value |
//! |---|---|---|
//! | shutdown | 0 x110 | 0x0006 |
//! | switch on | 0 0111 | 0x0007 |
//! | disable voltage | 0 xx0x | 0x0000 |
//! | quick stop | 0 x01x | 0x0002 |
//! | disable operation | 0 0111 | 0x0007 |
//! | enable operation | 0 1111 | 0x000F |
//! | fault reset | 0 → 1 | 0x0080 |

/// Object indices of the cyclic image (for documentation and logs).
pub mod object {
    pub const CONTROLWORD: u16 = 0x6040;
    pub const STATUSWORD: u16 = 0x6041;
    pub const MODE_OF_OPERATION: u16 = 0x6060;
    pub const MODE_DISPLAY: u16 = 0x6061;
    pub const ERROR_CODE: u16 = 0x603F;
    pub const POSITION_ACTUAL: u16 = 0x6064;
    pub const VELOCITY_ACTUAL: u16 = 0x606C;
    pub const TARGET_TORQUE: u16 = 0x6071;
    pub const TORQUE_ACTUAL: u16 = 0x6077;
}

/// Mode of operation 0x6060: cyclic synchronous torque.
pub const MODE_CST: i8 = 10;

/// Controlword values.
pub mod cw {
    pub const SHUTDOWN: u16 = 0x0006;
    pub const SWITCH_ON: u16 = 0x0007;
    pub const DISABLE_VOLTAGE: u16 = 0x0000;
    pub const QUICK_STOP: u16 = 0x0002;
    pub const DISABLE_OPERATION: u16 = 0x0007;
    pub const ENABLE_OPERATION: u16 = 0x000F;
    pub const FAULT_RESET: u16 = 0x0080;
}

/// Statusword bits beyond the state pattern.
pub mod sw {
    pub const VOLTAGE_ENABLED: u16 = 1 << 4;
    pub const WARNING: u16 = 1 << 7;
    pub const REMOTE: u16 = 1 << 9;
    pub const TARGET_REACHED: u16 = 1 << 10;
    pub const STATE_MASK: u16 = 0x006F;
}

/// Error codes 0x603F the emulator uses (CiA 402 / EN 50325-4 classes).
pub mod error_code {
    pub const NONE: u16 = 0x0000;
    /// Continuous over-current.
    pub const OVER_CURRENT: u16 = 0x2310;
    /// Life guard / heartbeat error: no cycle within the watchdog time.
    pub const WATCHDOG: u16 = 0x8130;
    /// Position sensor fault.
    pub const ENCODER: u16 = 0x7305;
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    NotReadyToSwitchOn,
    SwitchOnDisabled,
    ReadyToSwitchOn,
    SwitchedOn,
    OperationEnabled,
    QuickStopActive,
    FaultReactionActive,
    Fault,
}

impl State {
    /// The state's statusword pattern (bits 0–3, 5, 6).
    pub fn pattern(self) -> u16 {
        match self {
            State::NotReadyToSwitchOn => 0x0000,
            State::SwitchOnDisabled => 0x0040,
            State::ReadyToSwitchOn => 0x0021,
            State::SwitchedOn => 0x0023,
            State::OperationEnabled => 0x0027,
            State::QuickStopActive => 0x0007,
            State::FaultReactionActive => 0x000F,
            State::Fault => 0x0008,
        }
    }

    /// Decodes a statusword (as a master does).
    pub fn from_statusword(s: u16) -> State {
        match s & sw::STATE_MASK {
            x if x & 0x004F == 0x0000 => State::NotReadyToSwitchOn,
            x if x & 0x004F == 0x0040 => State::SwitchOnDisabled,
            0x0021 => State::ReadyToSwitchOn,
            0x0023 => State::SwitchedOn,
            0x0027 => State::OperationEnabled,
            0x0007 => State::QuickStopActive,
            x if x & 0x004F == 0x000F => State::FaultReactionActive,
            x if x & 0x004F == 0x0008 => State::Fault,
            // patterns the standard does not define: treat as not operational
            _ => State::NotReadyToSwitchOn,
        }
    }

    pub fn is_fault(self) -> bool {
        matches!(self, State::Fault | State::FaultReactionActive)
    }

    /// Whether the power stage applies torque.
    pub fn torque_enabled(self) -> bool {
        self == State::OperationEnabled
    }

    pub fn name(self) -> &'static str {
        match self {
            State::NotReadyToSwitchOn => "not ready to switch on",
            State::SwitchOnDisabled => "switch on disabled",
            State::ReadyToSwitchOn => "ready to switch on",
            State::SwitchedOn => "switched on",
            State::OperationEnabled => "operation enabled",
            State::QuickStopActive => "quick stop active",
            State::FaultReactionActive => "fault reaction active",
            State::Fault => "fault",
        }
    }
}

/// The drive's side: state, transitions on controlwords, faults.
#[derive(Debug, Clone)]
pub struct DriveStateMachine {
    state: State,
    last_cw: u16,
    error: u16,
}

impl Default for DriveStateMachine {
    fn default() -> Self {
        Self::new()
    }
}

impl DriveStateMachine {
    /// After power-on and self-test (transition 0 → 1): switch on disabled.
    pub fn new() -> Self {
        DriveStateMachine { state: State::SwitchOnDisabled, last_cw: 0, error: error_code::NONE }
    }

    pub fn state(&self) -> State {
        self.state
    }

    pub fn error_code(&self) -> u16 {
        self.error
    }

    pub fn statusword(&self) -> u16 {
        let mut s = self.state.pattern() | sw::REMOTE;
        if matches!(self.state, State::SwitchedOn | State::OperationEnabled | State::QuickStopActive) {
            s |= sw::VOLTAGE_ENABLED;
        }
        s
    }

    /// A fault (transition 13 → fault reaction active; the reaction here is immediate,
    /// so the next [`DriveStateMachine::apply`] completes transition 14 to fault).
    pub fn fault(&mut self, code: u16) {
        if !self.state.is_fault() {
            self.state = State::FaultReactionActive;
            self.error = code;
        }
    }

    /// Applies one cycle's controlword (the transitions of the standard's diagram).
    pub fn apply(&mut self, cw_: u16) -> State {
        let rising_reset = cw_ & cw::FAULT_RESET != 0 && self.last_cw & cw::FAULT_RESET == 0;
        self.last_cw = cw_;
        let enable_voltage = cw_ & 0x0002 != 0;
        let quick_stop_off = cw_ & 0x0004 != 0; // active low
        let switch_on = cw_ & 0x0001 != 0;
        let enable_op = cw_ & 0x0008 != 0;
        let shutdown = enable_voltage && quick_stop_off && !switch_on;
        let switch_on_cmd = enable_voltage && quick_stop_off && switch_on;
        let quick_stop = enable_voltage && !quick_stop_off;
        use State::*;
        self.state = match self.state {
            NotReadyToSwitchOn => SwitchOnDisabled,
            FaultReactionActive => Fault, // 14
            Fault => {
                if rising_reset {
                    self.error = error_code::NONE;
                    SwitchOnDisabled // 15
                } else {
                    Fault
                }
            }
            SwitchOnDisabled => {
                if shutdown {
                    ReadyToSwitchOn // 2
                } else {
                    SwitchOnDisabled
                }
            }
            ReadyToSwitchOn => {
                if !enable_voltage || quick_stop {
                    SwitchOnDisabled // 7
                } else if switch_on_cmd {
                    SwitchedOn // 3
                } else {
                    ReadyToSwitchOn
                }
            }
            SwitchedOn => {
                if !enable_voltage || quick_stop {
                    SwitchOnDisabled // 10
                } else if shutdown {
                    ReadyToSwitchOn // 6
                } else if switch_on_cmd && enable_op {
                    OperationEnabled // 4
                } else {
                    SwitchedOn
                }
            }
            OperationEnabled => {
                if !enable_voltage {
                    SwitchOnDisabled // 9
                } else if quick_stop {
                    QuickStopActive // 11
                } else if shutdown {
                    ReadyToSwitchOn // 8
                } else if switch_on_cmd && !enable_op {
                    SwitchedOn // 5
                } else {
                    OperationEnabled
                }
            }
            // quick stop option code 2: stop (torque 0 at once here), then switch on
            // disabled (transition 12)
            QuickStopActive => {
                if !enable_voltage {
                    SwitchOnDisabled
                } else if switch_on_cmd && enable_op && quick_stop_off {
                    OperationEnabled // 16
                } else {
                    SwitchOnDisabled // 12
                }
            }
        };
        self.state
    }
}

/// What the master wants of the drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// Operation enabled (torque applied).
    Enabled,
    /// Switched on, power stage off (the controlled disable of a safe stop: one
    /// transition away from operation enabled).
    Disabled,
    /// Fault reset, then [`Target::Enabled`].
    ResetAndEnable,
}

/// The master's controlword for this cycle, walking the drive from its reported state
/// towards `target`. A fault is only reset for [`Target::ResetAndEnable`]; `prev_cw` is
/// the last controlword sent (the reset needs a rising edge of bit 7).
pub fn next_controlword(state: State, target: Target, prev_cw: u16) -> u16 {
    use State::*;
    match (state, target) {
        (Fault, Target::ResetAndEnable) => {
            if prev_cw & cw::FAULT_RESET != 0 {
                0 // bit 7 low first, the next cycle makes the edge
            } else {
                cw::FAULT_RESET
            }
        }
        (Fault | FaultReactionActive, _) => cw::DISABLE_VOLTAGE,
        (NotReadyToSwitchOn, _) => cw::DISABLE_VOLTAGE,
        (SwitchOnDisabled, _) => cw::SHUTDOWN,
        (ReadyToSwitchOn, _) => cw::SWITCH_ON,
        (SwitchedOn, Target::Disabled) => cw::DISABLE_OPERATION,
        (SwitchedOn, _) => cw::ENABLE_OPERATION,
        (OperationEnabled, Target::Disabled) => cw::DISABLE_OPERATION,
        (OperationEnabled, _) => cw::ENABLE_OPERATION,
        (QuickStopActive, _) => cw::DISABLE_VOLTAGE,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statusword_patterns_decode_to_their_states() {
        for s in [
            State::NotReadyToSwitchOn,
            State::SwitchOnDisabled,
            State::ReadyToSwitchOn,
            State::SwitchedOn,
            State::OperationEnabled,
            State::QuickStopActive,
            State::FaultReactionActive,
            State::Fault,
        ] {
            // with the extra bits set, the state is still recognised
            assert_eq!(State::from_statusword(s.pattern() | sw::REMOTE | sw::VOLTAGE_ENABLED | sw::WARNING), s);
        }
        assert_eq!(State::from_statusword(0x0637), State::OperationEnabled);
        assert_eq!(State::from_statusword(0x0250), State::SwitchOnDisabled);
    }

    #[test]
    fn master_walks_the_drive_to_operation_enabled_in_three_cycles() {
        let mut d = DriveStateMachine::new();
        let mut cw_ = 0;
        let mut seen = vec![d.state()];
        for _ in 0..3 {
            cw_ = next_controlword(State::from_statusword(d.statusword()), Target::Enabled, cw_);
            seen.push(d.apply(cw_));
        }
        assert_eq!(
            seen,
            vec![State::SwitchOnDisabled, State::ReadyToSwitchOn, State::SwitchedOn, State::OperationEnabled]
        );
        assert!(d.state().torque_enabled());
        assert_eq!(d.statusword() & sw::STATE_MASK, 0x0027);
        // controlled disable: one transition to switched on, and back in one
        assert_eq!(d.apply(next_controlword(d.state(), Target::Disabled, cw_)), State::SwitchedOn);
        assert_eq!(
            d.apply(next_controlword(d.state(), Target::Enabled, cw::DISABLE_OPERATION)),
            State::OperationEnabled
        );
        // quick stop, then switch on disabled
        assert_eq!(d.apply(cw::QUICK_STOP), State::QuickStopActive);
        assert_eq!(d.apply(cw::QUICK_STOP), State::SwitchOnDisabled);
    }

    #[test]
    fn a_fault_stays_until_a_reset_edge_and_only_when_asked() {
        let mut d = DriveStateMachine::new();
        for c in [cw::SHUTDOWN, cw::SWITCH_ON, cw::ENABLE_OPERATION] {
            d.apply(c);
        }
        d.fault(error_code::OVER_CURRENT);
        assert_eq!(d.state(), State::FaultReactionActive);
        assert!(!d.state().torque_enabled());
        assert_eq!(d.apply(cw::ENABLE_OPERATION), State::Fault);
        assert_eq!(d.error_code(), error_code::OVER_CURRENT);
        // a master that is not told to reset never sends bit 7
        for _ in 0..5 {
            let c = next_controlword(d.state(), Target::Enabled, 0);
            assert_eq!(c & cw::FAULT_RESET, 0);
            assert_eq!(d.apply(c), State::Fault);
        }
        // bit 7 held high is not an edge
        let mut d2 = d.clone();
        d2.apply(cw::FAULT_RESET);
        assert_eq!(d2.state(), State::SwitchOnDisabled);
        assert_eq!(d2.apply(cw::FAULT_RESET), State::SwitchOnDisabled);
        // reset and enable: edge, then the three transitions
        let mut c = cw::FAULT_RESET; // as if bit 7 had been high the cycle before
        let mut n = 0;
        while d.state() != State::OperationEnabled && n < 10 {
            c = next_controlword(d.state(), Target::ResetAndEnable, c);
            d.apply(c);
            n += 1;
        }
        assert_eq!(d.state(), State::OperationEnabled);
        assert_eq!(n, 5, "low, edge, shutdown, switch on, enable");
        assert_eq!(d.error_code(), error_code::NONE);
    }
}
