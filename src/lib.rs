#![recursion_limit = "256"]
//! smiarc: the driver crate. It composes the pure libraries (identifier, controller,
//! plant-sim) into runs, and owns what every run writes:
//!
//! * [`simulate`]: plant, controller and identifier in one deterministic loop;
//! * [`record`]: what a run records, off the loop's thread: `run.mcap` (by default), the
//!   trace hash, and [`trace`]: the trace CSV (opt-in, one row per control period);
//! * [`metrics`]: the run's summary figures, accumulated step by step;
//! * [`summary`]: `summary.json` and the short human table;
//! * [`run_dir`]: the run folder `runs/<id>/` (and what `--out` may write into);
//!   [`space`]: the disk space a trace needs;
//! * [`identify`]: the identifier run offline on a recorded trace;
//! * [`conformance`]: the plant-contract conformance suite for any plant-side process;
//!   [`plant_cmd`]: the program of a plant-side command line;
//! * [`figures`]: the run's PNG figures (crate `smiarc-plots`); [`compare`]: the four
//!   controllers side by side; [`catalog`]: the embedded scenarios; [`progress`]: the
//!   progress bar and the logs;
//! * [`doctor`]: `smiarc doctor`, how fit this machine is for real-time work;
//! * [`error`]: [`Error`], what a command failed on (typed, one variant per kind).

pub mod catalog;
pub mod cleanup;
pub mod compare;
pub mod conformance;
pub mod doctor;
pub mod error;
pub mod feasibility_check;
pub mod figures;
pub mod identify;
pub mod inject;
pub mod live;
pub mod metrics;
pub mod monitor;
pub mod plant_cmd;
pub mod progress;
pub mod record;
pub mod run_dir;
pub mod simulate;
pub mod space;
pub mod stack_run;
pub mod stack_summary;
pub mod summary;
pub mod top;
pub mod trace;
pub mod verdict;

pub use error::Error;
