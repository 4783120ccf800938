//! The process shell shared by plant-sim, controller, identifier and the launcher:
//! everything that touches the OS or iceoryx2, kept out of the algorithm crates.
//!
//! * [`domain`]: an isolated iceoryx2 domain per prefix, nodes, dead-node cleanup;
//! * [`ports`]: the stack's services, sized for its rates, opened with retries;
//! * [`clock`]: CLOCK_MONOTONIC and absolute-deadline sleeping;
//! * [`rt`]: core pinning, SCHED_FIFO, mlockall (warn once when not permitted);
//! * [`latency`]: hdrhistogram recording and percentile reports;
//! * [`args`]: the command-line options every process takes;
//! * [`report`]: the JSON report each process leaves in the run folder.

pub mod args;
pub mod clock;
pub mod domain;
pub mod latency;
pub mod lifecycle;
pub mod plant_side;
pub mod ports;
pub mod prefix_lock;
pub mod report;
pub mod rt;
pub mod signals;

pub use args::{Mode, StackArgs, WaitMode};
pub use domain::Domain;
pub use ports::StackPorts;
