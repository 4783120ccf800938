//! The process shell shared by plant-sim, controller, identifier and the launcher:
//! everything that touches the OS or iceoryx2, kept out of the algorithm crates.
//!
//! * [`domain`]: an isolated iceoryx2 domain per prefix, nodes, dead-node cleanup;
//! * [`error`]: [`IpcError`], what could not be opened or claimed (it names it);
//! * [`ports`]: the stack's services, sized for its rates, opened with retries;
//! * [`clock`]: CLOCK_MONOTONIC and absolute-deadline sleeping;
//! * [`rt`]: core pinning, SCHED_FIFO, mlockall (warn once when not permitted);
//! * [`latency`]: hdrhistogram recording and percentile reports;
//! * [`args`]: the command-line options every process takes;
//! * [`report`]: the JSON report each process leaves in the run folder;
//! * [`lifecycle`]: READY / START / STOP on the status and control services;
//! * [`launch`]: starting the stack's processes (contract arguments, PDEATHSIG, READY, START/STOP, reaping);
//! * [`shell`]: the role runtime: start-up, READY/START, the loop around a role's step,
//!   the report and the exit code (each process implements only its step);
//! * [`plant_side`]: the plant side's arguments, report, supervision and its part of the
//!   runtime (shared by every plant-side process).

pub mod args;
pub mod clock;
pub mod domain;
pub mod error;
pub mod latency;
pub mod launch;
pub mod lifecycle;
pub mod plant_side;
pub mod ports;
pub mod prefix_lock;
pub mod report;
pub mod rt;
pub mod shell;
pub mod signals;

pub use args::{Mode, StackArgs, WaitMode};
pub use domain::Domain;
pub use error::{IpcError, PortKind};
pub use ports::StackPorts;
