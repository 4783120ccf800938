//! What the smiarc processes share.
//!
//! * [`scenario`]: the scenario format (TOML), its overrides (`--set a.b=v`) and its
//!   validation, with errors that name the field and the rule.
//! * [`trajectory`], [`moves`], [`signals`]: the desired trajectory's kinds, the
//!   jerk-limited moves' profile (ruckig, planned once, sampled without allocating), the
//!   excitation signals (multisine, chirp);
//! * [`model`]: the known structure of the paper's system class (1): order n, basis
//!   functions φ(x̄, t), the bound δ of the lumped uncertainty (2).
//! * [`messages`], [`services`], [`validate`]: the messages between the processes, their
//!   service names (all from one prefix) and their validation on receipt;
//! * [`states`]: a process's role and life-cycle state, typed (`u32` on the wire);
//! * [`exit`]: the processes' exit codes;
//! * [`text`]: numbers as messages print them (seconds without float noise).
//!
//! Nothing here knows about clocks, threads or IPC; it is plain data and pure functions
//! (the messages only derive iceoryx2's `ZeroCopySend` marker trait).

pub mod exit;
pub mod health;
pub mod messages;
pub mod model;
pub mod moves;
pub mod scenario;
pub mod services;
pub mod signals;
mod signals_check;
pub mod states;
pub mod text;
pub mod trajectory;
pub mod validate;

pub use exit::ExitCode;
pub use model::{Basis, ModelStructure};
pub use scenario::{load_scenario, ConfigError, Scenario};
pub use states::{ProcessState, Role, UnknownWire};
