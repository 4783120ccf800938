//! The application layer state machine (ETG.1000.6 §6.4.1): INIT → PRE-OP → SAFE-OP → OP,
//! requested in AL control (0x0120: state in bits 0–3, error acknowledge bit 4), shown in
//! AL status (0x0130: state, error indicator bit 4) with the reason of a refused or left
//! state in the AL status code (0x0134).

/// AL states (the values of ethercrab's `SubDeviceState`).
pub mod state {
    pub const INIT: u8 = 0x01;
    pub const PRE_OP: u8 = 0x02;
    pub const BOOT: u8 = 0x03;
    pub const SAFE_OP: u8 = 0x04;
    pub const OP: u8 = 0x08;
}

/// AL status codes used (ETG.1000.6 Table 11; ethercrab's `AlStatusCode`).
pub mod code {
    pub const NO_ERROR: u16 = 0x0000;
    pub const INVALID_STATE_CHANGE: u16 = 0x0011;
    pub const UNKNOWN_STATE: u16 = 0x0012;
    pub const BOOTSTRAP_NOT_SUPPORTED: u16 = 0x0013;
    pub const INVALID_MAILBOX_CONFIG: u16 = 0x0016;
    pub const SM_WATCHDOG: u16 = 0x001B;
    pub const INVALID_OUTPUT_CONFIG: u16 = 0x001D;
    pub const INVALID_INPUT_CONFIG: u16 = 0x001E;
    pub const INVALID_SYNC_CYCLE_TIME: u16 = 0x0035;
}

pub const ERROR_ACK: u8 = 0x10;
pub const ERROR_INDICATOR: u8 = 0x10;

pub fn name(s: u8) -> &'static str {
    match s {
        state::INIT => "INIT",
        state::PRE_OP => "PRE-OP",
        state::BOOT => "BOOT",
        state::SAFE_OP => "SAFE-OP",
        state::OP => "OP",
        _ => "unknown",
    }
}

/// The AL state machine.
#[derive(Debug, Clone)]
pub struct Al {
    pub state: u8,
    pub error: bool,
    pub code: u16,
    pub transitions: u64,
    /// Status codes set, in order (the report).
    pub errors: Vec<u16>,
}

impl Default for Al {
    fn default() -> Self {
        Al { state: state::INIT, error: false, code: code::NO_ERROR, transitions: 0, errors: Vec::new() }
    }
}

impl Al {
    /// AL status register value.
    pub fn status(&self) -> u16 {
        self.state as u16 | if self.error { ERROR_INDICATOR as u16 } else { 0 }
    }

    /// The device leaves its state on its own (e.g. the SM watchdog: OP → SAFE-OP + error).
    pub fn fall_back(&mut self, to: u8, c: u16) {
        self.state = self.state.min(to);
        self.set_error(c);
    }

    fn set_error(&mut self, c: u16) {
        self.error = true;
        self.code = c;
        self.errors.push(c);
    }

    /// A write of AL control. `check(from, to)` is the device's own check of an upward
    /// transition (its configuration), `Err(code)` refusing it. Returns the state entered
    /// when it changed.
    pub fn request(&mut self, control: u8, check: impl FnOnce(u8, u8) -> Result<(), u16>) -> Option<u8> {
        let to = control & 0x0F;
        if self.error {
            if control & ERROR_ACK == 0 {
                return None; // an error stays until acknowledged
            }
            self.error = false;
            self.code = code::NO_ERROR;
        }
        if to == self.state {
            return None;
        }
        let up_ok = matches!(
            (self.state, to),
            (state::INIT, state::PRE_OP) | (state::PRE_OP, state::SAFE_OP) | (state::SAFE_OP, state::OP)
        );
        let r = match to {
            state::BOOT => Err(code::BOOTSTRAP_NOT_SUPPORTED),
            state::INIT | state::PRE_OP | state::SAFE_OP | state::OP if to < self.state => Ok(()),
            state::PRE_OP | state::SAFE_OP | state::OP if up_ok => check(self.state, to),
            state::PRE_OP | state::SAFE_OP | state::OP => Err(code::INVALID_STATE_CHANGE),
            _ => Err(code::UNKNOWN_STATE),
        };
        match r {
            Ok(()) => {
                self.state = to;
                self.transitions += 1;
                Some(to)
            }
            Err(c) => {
                self.set_error(c);
                None
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_go_up_one_at_a_time_and_errors_stay_until_acknowledged() {
        let mut al = Al::default();
        assert_eq!(al.request(state::OP, |_, _| Ok(())), None);
        assert_eq!((al.status(), al.code), (0x11, code::INVALID_STATE_CHANGE));
        // not acknowledged: nothing happens
        assert_eq!(al.request(state::PRE_OP, |_, _| Ok(())), None);
        assert_eq!(al.request(state::PRE_OP | ERROR_ACK, |_, _| Ok(())), Some(state::PRE_OP));
        assert_eq!(al.status(), 0x02);
        assert_eq!(al.request(state::SAFE_OP, |_, _| Err(code::INVALID_OUTPUT_CONFIG)), None);
        assert_eq!((al.state, al.error, al.code), (state::PRE_OP, true, code::INVALID_OUTPUT_CONFIG));
        assert_eq!(al.request(state::SAFE_OP | ERROR_ACK, |_, _| Ok(())), Some(state::SAFE_OP));
        assert_eq!(al.request(state::OP, |_, _| Ok(())), Some(state::OP));
        al.fall_back(state::SAFE_OP, code::SM_WATCHDOG);
        assert_eq!(al.status(), 0x14);
        assert_eq!(al.request(state::BOOT | ERROR_ACK, |_, _| Ok(())), None);
        assert_eq!(al.code, code::BOOTSTRAP_NOT_SUPPORTED);
        assert_eq!(al.request(state::INIT | ERROR_ACK, |_, _| Ok(())), Some(state::INIT));
        assert_eq!(al.errors, [0x0011, 0x001D, 0x001B, 0x0013]);
    }
}
