//! Discrete set-membership identification (SMI) of the paper, Section III.
//!
//! * [`filters`]: the filter bank of eq. (4) and the bound filter δ_f, run on *samples*.
//! * [`normalise`]: eq. (6).
//! * [`obe`]: the minimal-volume optimal bounding ellipsoid recursion (8)–(17), with
//!   divergence detection.
//! * [`ellipsoid_bounds`]: the coordinate bounds β = θc ± √diag(P) (docs/paper-notes.md item 6), and the
//!   paper's recursion (18)–(23), kept as a cross-check.
//! * [`smi`]: the identifier as a whole: filters on every sample, an OBE update every T.
//!
//! Pure: no clocks, threads, files or IPC. Nothing allocates after construction.

// Numerical kernels index several arrays in step; index loops read like the equations.
#![allow(clippy::needless_range_loop)]

pub mod ellipsoid_bounds;
pub mod filters;
pub mod normalise;
pub mod obe;
pub mod smi;

pub use filters::FilterBank;
pub use obe::{DivergenceReason, Obe, ObeOutcome};
pub use smi::{SmiCore, SmiStatus, SmiStep};

#[cfg(feature = "process")]
pub mod lockstep_nap;
#[cfg(feature = "process")]
pub mod process;
