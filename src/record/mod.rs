//! What a run records, off the loop's thread: `run.mcap` (on by default), the full-rate
//! `trace.csv` (opt-in, `--csv`) and the trace hash `trace_sha256`.
//!
//! The loop (the `simulate` loop, or the launcher's receive loop of `smiarc run`) only
//! copies each recorded period into a batch: a row of floats in the trace's column order
//! and a few integers ([`StepMeta`]). Full batches go over a bounded channel to the
//! recorder thread, which hashes, encodes, compresses and writes; emptied batches come back,
//! so the loop allocates nothing once the first few batches exist. In `smiarc run` the
//! recorder thread belongs to the launcher, which keeps off the controller's core: the
//! real-time loop never runs recording code.
//!
//! `trace_sha256` is the SHA-256 of the recorded rows' values, each row the trace's columns
//! (`t, x̄…, x_d, e, u, θ̂…, ρ̂_l…, ρ̂_u…, β_l…, β_u…, u_applied`, see [`crate::trace`]) as
//! IEEE-754 f64, little-endian, one row after another. It does not depend on which files are
//! written (mcap, CSV or neither), only on the values, so two runs with equal trajectories
//! (a lock-step stack and `simulate`) have equal hashes.

pub mod encode;
pub mod error;
pub mod mcap;
pub mod read;
pub mod schema;
pub mod sim;
pub mod stack;
mod thread;

pub use encode::Encoding;
pub use error::{DecodeError, RecordError};
pub use schema::Event;
pub use thread::{Period, Recorder as Pipe};

/// What a run writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Recording {
    /// Record every N-th control period (1 = all, 0 = none: only bounds, status, events).
    pub every: u64,
    /// Write `run.mcap`.
    pub mcap: bool,
    /// Write the full-rate `trace.csv`.
    pub csv: bool,
    pub encoding: Encoding,
}

impl Recording {
    /// The default of the command line: `run.mcap`, every period, no CSV.
    pub fn every(every: u64) -> Self {
        Recording { every, mcap: true, csv: false, encoding: Encoding::default() }
    }

    /// The same with `trace.csv` too.
    pub fn with_csv(self) -> Self {
        Recording { csv: true, ..self }
    }

    /// The same without `run.mcap`.
    pub fn without_mcap(self) -> Self {
        Recording { mcap: false, ..self }
    }
}

impl Default for Recording {
    fn default() -> Self {
        Recording::every(1)
    }
}

/// The integers of a recorded period that are no trace column: the telemetry's header and
/// flags, from which the sample and command messages are rebuilt.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepMeta {
    pub seq: u64,
    /// CLOCK_MONOTONIC ns of the telemetry (stack), or plant time in ns (`simulate`).
    pub stamp_ns: u64,
    pub run_id: u64,
    pub k: u64,
    pub compute_ns: u64,
    /// The sample's publication stamp (stack), 0 in `simulate`.
    pub sample_stamp_ns: u64,
    /// `telemetry_flags`.
    pub flags: u32,
    /// `sample_status` bits of sample k.
    pub plant_status: u32,
    /// `command_status` bits of the command.
    pub command_status: u32,
}

/// Nanoseconds of a time in seconds (≥ 0), as MCAP log times.
pub fn ns(t: f64) -> u64 {
    if t > 0.0 {
        (t * 1e9).round() as u64
    } else {
        0
    }
}
