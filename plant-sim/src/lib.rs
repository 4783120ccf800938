//! Plant models of the paper's class (1) and their integration.
//!
//! * [`model`]: a plant of class (1) assembled from basis functions and a lumped
//!   uncertainty Δ; the paper's linear motor (51) is one of them ([`model::linear_motor`]).
//! * [`measurement`]: what the sensor reports (with optional injected outliers).
//! * [`rk4`]: classical Runge–Kutta with a held input and a configurable number of
//!   sub-steps per control period.
//! * [`rotor`]: the trigonometry of Δ shared by the stages of an RK4 step.
//!
//! Pure: no clocks, threads, files or IPC.

// Numerical kernels index several arrays in step; index loops read like the equations.
#![allow(clippy::needless_range_loop)]

pub mod measurement;
pub mod model;
pub mod rk4;
pub mod rotor;

pub use measurement::Outliers;
pub use model::{ClassOnePlant, Uncertainty};

#[cfg(feature = "process")]
pub mod process;
