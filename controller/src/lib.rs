//! The continuous-time ARC loop of the paper, Section IV, as pure functions and structs.
//!
//! * [`trajectory`]: the desired trajectory x_d and its derivatives.
//! * [`error_dynamics`]: s (30)–(31) and φ_c (32) for any order n.
//! * [`bound_shrink`]: ρ̂(t) from the SMI bounds β (28)–(29).
//! * [`bound_relocate`]: the `follow_smi` rule: ρ̂(0) relocated when the evidence refutes it.
//! * [`feasibility`]: the input the desired trajectory needs for a box of parameters.
//! * [`dpvb`]: discontinuous projection with varying boundaries (24)–(25), discretised.
//! * [`arc_law`]: the ARC law (33)–(35) with τ of (41) and input saturation.
//! * [`pid`]: the PID baseline.
//! * [`core`]: one control step of each variant (smi-arc, fixed-arc, drc, pid).
//! * [`horizon`]: the command horizon, the inputs predicted for the periods after a command.
//!
//! Nothing here knows about clocks, threads or IPC. Nothing allocates after construction.

// Numerical kernels index several arrays in step; index loops read like the equations.
#![allow(clippy::needless_range_loop)]

pub mod arc_law;
pub mod bound_relocate;
pub mod bound_shrink;
pub mod bounds_latency;
pub mod core;
pub mod dpvb;
pub mod error_dynamics;
pub mod feasibility;
pub mod horizon;
pub mod pid;
pub mod trajectory;

pub use crate::core::{ControlOutput, ControllerCore, ControllerKind, UnknownController};
pub use bound_shrink::BoundShrink;
pub use horizon::HorizonPlanner;

#[cfg(feature = "process")]
pub mod process;
#[cfg(feature = "process")]
pub mod shell;
