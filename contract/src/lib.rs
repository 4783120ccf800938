//! What the smiarc processes share.
//!
//! * [`scenario`]: the scenario format (TOML), its overrides (`--set a.b=v`) and its
//!   validation, with errors that name the field and the rule.
//! * [`model`]: the known structure of the paper's system class (1): order n, basis
//!   functions φ(x̄, t), the bound δ of the lumped uncertainty (2).
//!
//! Nothing here knows about clocks, threads or IPC; it is plain data and pure functions.

pub mod model;
pub mod scenario;

pub use model::{Basis, ModelStructure};
pub use scenario::{load_scenario, ConfigError, Scenario};
