//! The messages between the processes: `#[repr(C)]`, fixed size, [`ZeroCopySend`], each
//! with a [`Header`] (sequence number, CLOCK_MONOTONIC timestamp, run id). Units are SI
//! (m, m/s, N, s) unless a field says otherwise. Arrays are sized for [`MAX_ORDER`] states
//! and [`MAX_PARAMS`] parameters; `order` / `p` say how many entries are meaningful, the
//! rest are 0.
//!
//! This file is the single source of truth for the layouts; docs/plant-contract.md
//! describes them for people who write a drive bridge.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

pub use crate::scenario::{MAX_ORDER, MAX_PARAMS};

/// Common to every message.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("smiarc::Header")]
pub struct Header {
    /// Per publisher, strictly increasing from 1.
    pub seq: u64,
    /// CLOCK_MONOTONIC at publication, ns.
    pub stamp_ns: u64,
    /// The run this message belongs to (given to every process by the launcher).
    pub run_id: u64,
}

/// Status bits of a [`PlantSample`].
pub mod sample_status {
    /// The plant is applying the safe command u = 0 (after too many missed deadlines, or
    /// before the controller armed it).
    pub const SAFE_STOP: u32 = 1 << 0;
    /// The command for the previous sample missed its deadline (the last one was held).
    pub const DEADLINE_MISSED: u32 = 1 << 1;
    /// The plant is armed: it applies the controller's commands.
    pub const ARMED: u32 = 1 << 2;
    /// A drive behind a bridge reports a fault.
    pub const DRIVE_FAULT: u32 = 1 << 3;
    /// A drive behind a bridge is in "operation enabled".
    pub const DRIVE_ENABLED: u32 = 1 << 4;
    /// This is the last sample of the run.
    pub const FINAL: u32 = 1 << 5;
    /// The measurement of this sample carries an injected outlier (simulation only).
    pub const OUTLIER_INJECTED: u32 = 1 << 6;
    /// `u_applied` (over [t_{k−1}, t_k]) was an entry of the controller's [`Horizon`]
    /// (the command for k − 1 missed its deadline).
    ///
    /// [`Horizon`]: super::Horizon
    pub const ON_HORIZON: u32 = 1 << 7;
}

/// plant → controller, identifier: one state sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("smiarc::PlantSample")]
pub struct PlantSample {
    pub header: Header,
    /// Sample index k (t = k·h); consecutive samples have consecutive k.
    pub k: u64,
    /// Plant time t_k = k·h, s.
    pub t: f64,
    /// Measured x̄ = [x (m), ẋ (m/s), …] at t_k; `order` entries.
    pub xbar: [f64; MAX_ORDER],
    /// The input (N) that was applied, held, over [t_{k−1}, t_k] (after saturation and
    /// any safe-stop rule): what the identifier must filter.
    pub u_applied: f64,
    /// n.
    pub order: u32,
    /// [`sample_status`] bits.
    pub status: u32,
}

/// Status bits of a [`Command`].
pub mod command_status {
    pub const SATURATED: u32 = 1 << 0;
    /// No SMI bounds for longer than the bounds deadline: ρ̂ held.
    pub const BOUNDS_STALE: u32 = 1 << 1;
    /// Asks an unarmed (safe-stopped) plant to arm: the controller has fresh state.
    pub const ARM_REQUEST: u32 = 1 << 2;
    /// Asks a drive bridge to reset a drive fault (CiA 402 fault reset); the plant stays
    /// safe-stopped until re-armed.
    pub const FAULT_RESET: u32 = 1 << 3;
}

/// controller → plant: the input for one sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("smiarc::Command")]
pub struct Command {
    pub header: Header,
    /// The sample index k this command answers; it is to be applied over [t_k, t_{k+1}].
    pub sample_k: u64,
    /// Input force, N (already saturated at ±u_max).
    pub u: f64,
    /// [`command_status`] bits.
    pub status: u32,
    pub _reserved: u32,
}

/// Largest number of predicted inputs a [`Horizon`] holds (25.6 ms at 10 kHz, 256 ms at
/// 1 kHz). The scenario's `controller.horizon_s` sets how many are used.
pub const MAX_HORIZON: usize = 256;

/// controller → plant: the controller's predicted inputs for the periods after a command,
/// published on `<prefix>/controller/horizon` right after the [`Command`] answering
/// `base_k` (never on the critical path between sample and command).
///
/// Entry `u[j]` (j < `len`) is the input predicted for period `base_k + 1 + j`, i.e. over
/// [t_{base_k+1+j}, t_{base_k+2+j}]. A plant that misses the command for sample m applies
/// `u[m − base_k − 1]` of its newest horizon with `base_k < m`, if that index is `< len`,
/// and never anything beyond it (docs/plant-contract.md, "Command horizon"). Every entry
/// is saturated at ±u_max. `len` = 0: no horizon (the plant holds the last command).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("smiarc::Horizon")]
pub struct Horizon {
    pub header: Header,
    /// The sample whose command this horizon follows (predicted from x̄(t_{base_k})).
    pub base_k: u64,
    /// Entries used (≤ [`MAX_HORIZON`]).
    pub len: u32,
    /// [`horizon_predictor`] that produced the entries.
    pub predictor: u32,
    /// Inputs, N, for periods base_k + 1 … base_k + len.
    pub u: [f64; MAX_HORIZON],
}

/// Predictors named in [`Horizon::predictor`].
pub mod horizon_predictor {
    /// The ARC law on the desired trajectory, the last robust feedback held.
    pub const DESIRED: u32 = 1;
    /// The ARC law on states predicted by the nominal model with θ̂.
    pub const MODEL: u32 = 2;
}

/// Identifier status carried by [`Bounds`].
pub mod bounds_status {
    pub const UPDATED: u32 = 0;
    pub const SKIPPED: u32 = 1;
    pub const DIVERGED: u32 = 2;
    pub const RESET: u32 = 3;
    pub const NO_DATA: u32 = 4;
    /// Sent once at start: β of the initial ellipsoid (no data yet).
    pub const INITIAL: u32 = 5;
}

/// Evidence bits carried by [`Bounds::evidence`].
pub mod bounds_evidence {
    /// This β comes from a consistent SMI step: the update was committed or skipped (status
    /// [`UPDATED`](super::bounds_status::UPDATED) or [`SKIPPED`](super::bounds_status::SKIPPED)),
    /// and no divergence, reset, missing datum or measurement outlier happened within the
    /// scenario's `identifier.evidence_holdoff_s` before it. The `follow_smi` bounds rule
    /// acts only on such β (docs/unknown-bounds.md).
    pub const CONSISTENT: u32 = 1 << 0;
    /// All bits defined so far.
    pub const ALL: u32 = CONSISTENT;
}

/// identifier → controller: the SMI bound matrix β at SMI step k.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("smiarc::Bounds")]
pub struct Bounds {
    pub header: Header,
    /// SMI step k (time kT).
    pub smi_k: u64,
    /// The sample index at which it was computed (k·T/h).
    pub sample_k: u64,
    /// p.
    pub p: u32,
    /// [`bounds_status`].
    pub status: u32,
    /// [`bounds_evidence`] bits.
    pub evidence: u32,
    pub _reserved: u32,
    pub beta_l: [f64; MAX_PARAMS],
    pub beta_u: [f64; MAX_PARAMS],
    /// OBE centre θc and diag P.
    pub theta_c: [f64; MAX_PARAMS],
    pub diag_p: [f64; MAX_PARAMS],
    /// Counters since start.
    pub updates: u64,
    pub skipped: u64,
    pub divergences: u64,
    pub resets: u64,
    /// Sequence gaps seen on the sample stream (samples lost to the identifier).
    pub samples_lost: u64,
    /// |u'_f − φ'_fᵀθ| of this step's datum for the scenario's true θ (simulation
    /// diagnostics; NaN where the truth is unknown, e.g. behind a real drive).
    pub residual_true: f64,
}

/// Status bits of a [`Telemetry`].
pub mod telemetry_flags {
    pub const SATURATED: u32 = 1 << 0;
    pub const BOUNDS_APPLIED: u32 = 1 << 1;
    pub const BOUNDS_STALE: u32 = 1 << 2;
    /// The last β handed to the controller came from a consistent SMI step
    /// ([`super::bounds_evidence::CONSISTENT`]).
    pub const BOUNDS_CONSISTENT: u32 = 1 << 3;
}

/// controller → launcher (recorder): what one control step did.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("smiarc::Telemetry")]
pub struct Telemetry {
    pub header: Header,
    pub sample_k: u64,
    pub t: f64,
    pub xbar: [f64; MAX_ORDER],
    pub x_d: f64,
    pub e: f64,
    pub s: f64,
    pub u: f64,
    pub u_unsat: f64,
    /// h of (35).
    pub h: f64,
    /// The input the plant applied over [t_{k−1}, t_k], as sample k reports it (differs
    /// from the previous command during safe stops and on horizon entries).
    pub u_applied: f64,
    /// Time from sample receipt to command published, ns.
    pub compute_ns: u64,
    /// The sample's publication stamp (its header's), CLOCK_MONOTONIC ns: with this
    /// message's own stamp (the command's publication) a monitor has the loop's round trip
    /// (sample published → command published) without touching the loop's services.
    pub sample_stamp_ns: u64,
    pub order: u32,
    pub p: u32,
    /// [`telemetry_flags`].
    pub flags: u32,
    /// The [`sample_status`] bits of sample k.
    pub plant_status: u32,
    pub theta_hat: [f64; MAX_PARAMS],
    pub rho_l: [f64; MAX_PARAMS],
    pub rho_u: [f64; MAX_PARAMS],
    pub beta_l: [f64; MAX_PARAMS],
    pub beta_u: [f64; MAX_PARAMS],
    /// Samples the controller never received since the start (gaps in k that no newer
    /// sample superseded: its report's `samples_lost`), for monitors during the run.
    pub samples_lost: u64,
}

/// Roles of the processes: the wire values of [`ProcessStatus::role`]. Code takes and
/// returns a [`Role`]; these are its wire values.
pub mod role {
    pub const PLANT: u32 = 1;
    pub const CONTROLLER: u32 = 2;
    pub const IDENTIFIER: u32 = 3;
    pub const LAUNCHER: u32 = 4;
    /// `smiarc zenoh-bridge` on the stack's host (in place of a local identifier).
    pub const BRIDGE: u32 = 5;
    /// The name of a wire value (`"unknown"` for one that names no role).
    pub fn name(r: u32) -> &'static str {
        super::Role::from_wire(r).map_or("unknown", super::Role::name)
    }
}

/// Process states reported in [`ProcessStatus`]: the wire values of
/// [`ProcessStatus::state`]. Code takes and returns a [`ProcessState`].
pub mod process_state {
    /// Ports created, waiting for Start.
    pub const READY: u32 = 1;
    pub const RUNNING: u32 = 2;
    /// Finished its run normally (its report is written).
    pub const FINISHED: u32 = 3;
    /// Gave up (detail says why; see the process log).
    pub const FAILED: u32 = 4;
    /// Plant only: safe-stopped, waiting for a re-arm.
    pub const SAFE_STOPPED: u32 = 5;
}

pub use crate::states::{ProcessState, Role, UnknownWire};

/// Reasons in [`ProcessStatus::detail`] when FAILED.
pub mod fail_reason {
    pub const PEER_STALE: u64 = 1;
    pub const PEER_TIMEOUT: u64 = 2;
    pub const IO: u64 = 3;
}

/// any process → launcher: life-cycle.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("smiarc::ProcessStatus")]
pub struct ProcessStatus {
    pub header: Header,
    /// [`role`].
    pub role: u32,
    /// [`process_state`].
    pub state: u32,
    pub detail: u64,
    /// OS process id.
    pub pid: u64,
}

impl ProcessStatus {
    /// A status message from typed values.
    pub fn new(header: Header, role: Role, state: ProcessState, detail: u64, pid: u64) -> Self {
        ProcessStatus { header, role: role.wire(), state: state.wire(), detail, pid }
    }

    /// The sender's role; an error for a value that names none.
    pub fn role(&self) -> Result<Role, UnknownWire> {
        Role::from_wire(self.role)
    }

    /// The sender's state; an error for a value that names none.
    pub fn state(&self) -> Result<ProcessState, UnknownWire> {
        ProcessState::from_wire(self.state)
    }
}

/// Commands in [`RunControl`].
pub mod control_command {
    /// Begin the run (plant starts publishing samples at `arg` = CLOCK_MONOTONIC ns, or now if 0).
    pub const START: u32 = 1;
    /// End the run now: finish, write reports, exit.
    pub const STOP: u32 = 2;
}

/// launcher → every process.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("smiarc::RunControl")]
pub struct RunControl {
    pub header: Header,
    /// [`control_command`].
    pub command: u32,
    pub _reserved: u32,
    pub arg: u64,
}

macro_rules! zeroed_default {
    ($($t:ty),*) => {$(
        impl Default for $t {
            fn default() -> Self {
                // SAFETY: every field is an integer, a float or an array of them: all-zero
                // bytes are a valid value.
                unsafe { core::mem::zeroed() }
            }
        }
    )*};
}
zeroed_default!(PlantSample, Command, Horizon, Bounds, Telemetry, ProcessStatus, RunControl);

/// Type names as iceoryx2 records them (must match between binaries).
pub fn type_names() -> [&'static str; 7] {
    // SAFETY: type_name() is only unsafe to *implement*; calling it is harmless.
    unsafe {
        [
            PlantSample::type_name(),
            Command::type_name(),
            Horizon::type_name(),
            Bounds::type_name(),
            Telemetry::type_name(),
            ProcessStatus::type_name(),
            RunControl::type_name(),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_are_fixed() {
        assert_eq!(core::mem::size_of::<Header>(), 24);
        assert_eq!(core::mem::size_of::<PlantSample>(), 24 + 8 + 8 + 8 * MAX_ORDER + 8 + 8);
        assert_eq!(core::mem::size_of::<Command>(), 24 + 8 + 8 + 8);
        assert_eq!(core::mem::size_of::<RunControl>(), 24 + 16);
        assert_eq!(core::mem::size_of::<Horizon>(), 24 + 8 + 8 + 8 * MAX_HORIZON);
        assert_eq!(type_names()[0], "smiarc::PlantSample");
        let d = Bounds::default();
        assert_eq!(d.beta_l, [0.0; MAX_PARAMS]);
    }

    #[test]
    fn status_accessors_convert_and_refuse_unknown_wire_values() {
        let h = Header { seq: 1, stamp_ns: 2, run_id: 3 };
        let mut st = ProcessStatus::new(h, Role::Identifier, ProcessState::SafeStopped, 0, 42);
        assert_eq!((st.role, st.state), (role::IDENTIFIER, process_state::SAFE_STOPPED));
        assert_eq!((st.role(), st.state()), (Ok(Role::Identifier), Ok(ProcessState::SafeStopped)));
        st.role = 9;
        st.state = 0;
        assert_eq!(st.role(), Err(UnknownWire { what: "role", value: 9 }));
        assert_eq!(st.state(), Err(UnknownWire { what: "process state", value: 0 }));
        assert_eq!(role::name(9), "unknown");
        let rh = crate::health::RoleHealth { role: role::PLANT, state: 0, ..Default::default() };
        assert_eq!((rh.role(), rh.state()), (Ok(Role::Plant), Ok(None)));
        let rh = crate::health::RoleHealth { state: 77, ..rh };
        assert!(rh.state().is_err());
    }
}
