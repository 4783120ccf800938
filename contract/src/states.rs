//! A process's role and life-cycle state as types. On the wire
//! ([`ProcessStatus`](crate::messages::ProcessStatus), [`RoleHealth`](crate::health::RoleHealth))
//! they stay `u32` fields (the messages are `#[repr(C)]`, fixed size); code converts at
//! that boundary with [`Role::from_wire`] / [`ProcessState::from_wire`], which refuse a
//! value that is not one of these ([`UnknownWire`]), and writes with `wire()`.
//!
//! The wire values are the constants of [`role`](crate::messages::role) and
//! [`process_state`](crate::messages::process_state) (docs/plant-contract.md).

use crate::messages::{process_state, role};
use std::fmt;

/// A wire value that names no role or state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownWire {
    /// `"role"` or `"process state"`.
    pub what: &'static str,
    pub value: u32,
}

impl fmt::Display for UnknownWire {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown {} {}", self.what, self.value)
    }
}

impl std::error::Error for UnknownWire {}

/// A process's role ([`ProcessStatus::role`](crate::messages::ProcessStatus::role) on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    Plant,
    Controller,
    Identifier,
    Launcher,
    /// `smiarc zenoh-bridge` on the stack's host, in place of a local identifier.
    Bridge,
}

impl Role {
    /// Every role, in wire order.
    pub const ALL: [Role; 5] = [Role::Plant, Role::Controller, Role::Identifier, Role::Launcher, Role::Bridge];

    /// The role's wire value ([`role`](crate::messages::role)).
    pub fn wire(self) -> u32 {
        match self {
            Role::Plant => role::PLANT,
            Role::Controller => role::CONTROLLER,
            Role::Identifier => role::IDENTIFIER,
            Role::Launcher => role::LAUNCHER,
            Role::Bridge => role::BRIDGE,
        }
    }

    /// The role a wire value names.
    pub fn from_wire(v: u32) -> Result<Role, UnknownWire> {
        Role::ALL.into_iter().find(|r| r.wire() == v).ok_or(UnknownWire { what: "role", value: v })
    }

    /// The role's name: its report is `<name>.json`, its log `<name>.log`.
    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
            Role::Identifier => "identifier",
            Role::Launcher => "launcher",
            Role::Bridge => "bridge",
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl TryFrom<u32> for Role {
    type Error = UnknownWire;
    fn try_from(v: u32) -> Result<Role, UnknownWire> {
        Role::from_wire(v)
    }
}

/// A process's life-cycle state ([`ProcessStatus::state`](crate::messages::ProcessStatus::state)
/// on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ProcessState {
    /// Ports created, waiting for START.
    Ready,
    Running,
    /// Finished its run normally (its report is written).
    Finished,
    /// Gave up (detail says why; see the process log).
    Failed,
    /// Plant only: safe-stopped, waiting for a re-arm.
    SafeStopped,
}

impl ProcessState {
    /// Every state, in wire order.
    pub const ALL: [ProcessState; 5] = [
        ProcessState::Ready,
        ProcessState::Running,
        ProcessState::Finished,
        ProcessState::Failed,
        ProcessState::SafeStopped,
    ];

    /// The state's wire value ([`process_state`](crate::messages::process_state)).
    pub fn wire(self) -> u32 {
        match self {
            ProcessState::Ready => process_state::READY,
            ProcessState::Running => process_state::RUNNING,
            ProcessState::Finished => process_state::FINISHED,
            ProcessState::Failed => process_state::FAILED,
            ProcessState::SafeStopped => process_state::SAFE_STOPPED,
        }
    }

    /// The state a wire value names.
    pub fn from_wire(v: u32) -> Result<ProcessState, UnknownWire> {
        ProcessState::ALL.into_iter().find(|s| s.wire() == v).ok_or(UnknownWire { what: "process state", value: v })
    }

    /// The state's name as `smiarc top` shows it.
    pub fn name(self) -> &'static str {
        match self {
            ProcessState::Ready => "ready",
            ProcessState::Running => "running",
            ProcessState::Finished => "finished",
            ProcessState::Failed => "failed",
            ProcessState::SafeStopped => "safe-stopped",
        }
    }
}

impl fmt::Display for ProcessState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl TryFrom<u32> for ProcessState {
    type Error = UnknownWire;
    fn try_from(v: u32) -> Result<ProcessState, UnknownWire> {
        ProcessState::from_wire(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_round_trip_through_their_wire_values() {
        for r in Role::ALL {
            assert_eq!(Role::from_wire(r.wire()), Ok(r));
        }
        assert_eq!(Role::Plant.wire(), 1);
        assert_eq!(Role::Launcher.wire(), 4);
        assert_eq!(Role::from_wire(0), Err(UnknownWire { what: "role", value: 0 }));
        assert_eq!(Role::Bridge.wire(), 5);
        assert_eq!(Role::try_from(6).unwrap_err().to_string(), "unknown role 6");
        assert_eq!(Role::Identifier.to_string(), "identifier");
    }

    #[test]
    fn states_round_trip_through_their_wire_values() {
        for s in ProcessState::ALL {
            assert_eq!(ProcessState::from_wire(s.wire()), Ok(s));
        }
        assert_eq!(ProcessState::Ready.wire(), 1);
        assert_eq!(ProcessState::SafeStopped.wire(), 5);
        assert!(ProcessState::from_wire(0).is_err());
        assert_eq!(ProcessState::from_wire(99).unwrap_err().to_string(), "unknown process state 99");
        assert_eq!(ProcessState::Failed.name(), "failed");
    }
}
