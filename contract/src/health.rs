//! The stack's health, as the launcher sees it: one [`StackHealth`] about every 100 ms on
//! `<prefix>/launcher/health` (history 1, so a monitor that attaches gets the latest at
//! once).
//!
//! The launcher computes it from what it receives anyway (telemetry, bounds, process
//! status), so a monitor (`smiarc top`, a remote watcher) reads the stack without adding a
//! subscriber to any service of the control loop: attaching one changes nothing in the
//! loop's timing.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

use crate::messages::{Header, MAX_PARAMS};
use crate::states::{ProcessState, Role, UnknownWire};

/// The processes a health message describes: plant, controller, identifier.
pub const HEALTH_ROLES: usize = 3;
/// Bytes of a parameter name (UTF-8, zero-padded).
pub const NAME_BYTES: usize = 16;

/// One process, from its last [`ProcessStatus`](crate::messages::ProcessStatus).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("smiarc::RoleHealth")]
pub struct RoleHealth {
    /// [`role`](crate::messages::role).
    pub role: u32,
    /// [`process_state`](crate::messages::process_state) (0: never heard of).
    pub state: u32,
    pub pid: u64,
    /// Since the launcher last heard of it, ns (u64::MAX: never): its status messages, and
    /// the plant's samples and the controller's commands (as the telemetry stamps them),
    /// the identifier's bounds (on arrival).
    pub silent_ns: u64,
}

impl RoleHealth {
    /// The process's role; an error for a value that names none.
    pub fn role(&self) -> Result<Role, UnknownWire> {
        Role::from_wire(self.role)
    }

    /// The process's last state: `None` if it was never heard of (0), an error for a
    /// value that names no state.
    pub fn state(&self) -> Result<Option<ProcessState>, UnknownWire> {
        match self.state {
            0 => Ok(None),
            v => ProcessState::from_wire(v).map(Some),
        }
    }
}

/// Latency percentiles over the last window, ns.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("smiarc::LatencyWindow")]
pub struct LatencyWindow {
    pub p50: u64,
    pub p90: u64,
    pub p99: u64,
    pub max: u64,
    /// Samples in the window.
    pub count: u64,
}

/// launcher → monitors: the stack now.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("smiarc::StackHealth")]
pub struct StackHealth {
    pub header: Header,
    /// Simulated (plant) time of the last telemetry, s.
    pub t: f64,
    pub duration_s: f64,
    pub control_period_s: f64,
    /// Telemetry rate over the last window, Hz.
    pub rate_hz: f64,
    pub sample_k: u64,
    pub steps: u64,
    /// 0 realtime, 1 lockstep.
    pub mode: u32,
    pub p: u32,
    pub roles: [RoleHealth; HEALTH_ROLES],
    /// Periods whose command missed its deadline (the plant's DEADLINE_MISSED bit).
    pub late_periods: u64,
    /// Periods bridged by the command horizon (ON_HORIZON).
    pub periods_on_horizon: u64,
    /// Entries into the safe stop, and periods spent in it.
    pub safe_stops: u64,
    pub periods_in_safe_stop: u64,
    /// Samples the controller or the identifier never received, so far (the run summary's
    /// `samples_lost`: superseded samples are not lost).
    pub samples_lost: u64,
    pub bounds_received: u64,
    pub obe_updates: u64,
    pub obe_divergences: u64,
    /// Sample published → command published, over the last window.
    pub round_trip: LatencyWindow,
    /// Sample received → command published (the controller's step).
    pub compute: LatencyWindow,
    /// max |e| and the last u over the last window.
    pub e_abs_max: f64,
    pub u_last: f64,
    pub u_max: f64,
    pub theta_hat: [f64; MAX_PARAMS],
    pub rho_l: [f64; MAX_PARAMS],
    pub rho_u: [f64; MAX_PARAMS],
    pub beta_l: [f64; MAX_PARAMS],
    pub beta_u: [f64; MAX_PARAMS],
    /// The scenario's ρ̂(0), for the scale of the bars.
    pub rho_l0: [f64; MAX_PARAMS],
    pub rho_u0: [f64; MAX_PARAMS],
    /// The true θ where known (a simulated plant), NaN otherwise.
    pub theta_true: [f64; MAX_PARAMS],
    pub names: [[u8; NAME_BYTES]; MAX_PARAMS],
    /// Their units (`model.parameter_units`, or derived), as the names are held.
    pub units: [[u8; NAME_BYTES]; MAX_PARAMS],
}

impl Default for StackHealth {
    fn default() -> Self {
        // SAFETY: every field is an integer, a float or an array/struct of them: all-zero
        // bytes are a valid value.
        unsafe { core::mem::zeroed() }
    }
}

/// A parameter name as the message holds it (cut at [`NAME_BYTES`] on a char boundary).
pub fn name_bytes(name: &str) -> [u8; NAME_BYTES] {
    let mut out = [0u8; NAME_BYTES];
    let mut end = name.len().min(NAME_BYTES);
    while !name.is_char_boundary(end) {
        end -= 1;
    }
    out[..end].copy_from_slice(&name.as_bytes()[..end]);
    out
}

/// The name back from its bytes.
pub fn name_of(bytes: &[u8; NAME_BYTES]) -> String {
    let end = bytes.iter().position(|b| *b == 0).unwrap_or(NAME_BYTES);
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_are_cut_on_a_char_boundary() {
        assert_eq!(name_of(&name_bytes("d_bar")), "d_bar");
        let long = "θθθθθθθθθθ"; // 20 bytes
        let cut = name_of(&name_bytes(long));
        assert_eq!(cut, "θθθθθθθθ");
    }

    #[test]
    fn the_layout_is_fixed() {
        assert_eq!(core::mem::size_of::<RoleHealth>(), 24);
        assert_eq!(core::mem::size_of::<LatencyWindow>(), 40);
        assert_eq!(core::mem::size_of::<StackHealth>() % 8, 0);
    }
}
