//! What a bridge reports: `bridge.json` (stack side, in the run folder, merged into the
//! run's summary as `stack.remote`) or `bridge-identifier.json` (identifier side).

use crate::link::{Counters, Heartbeat};
use serde::{Deserialize, Serialize};

/// What a run asks of the stack side (`smiarc/<prefix>/run`): the identifier host runs the
/// same scenario under the same run id.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunInfo {
    pub run_id: u64,
    pub stack_prefix: String,
    /// `lockstep` or `realtime`.
    pub mode: String,
    pub peer_timeout: f64,
    /// The resolved scenario, TOML.
    pub scenario_toml: String,
}

/// A bridge's report.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct BridgeReport {
    pub side: String,
    /// The local iceoryx2 prefix.
    pub prefix: String,
    /// The prefix that names the Zenoh keys (the stack's).
    pub key_prefix: String,
    pub run_id: u64,
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    pub counters: Counters,
    /// What happened on the link, in order (times from the run's START as this side saw it).
    pub events: Vec<String>,
    /// The other side's last heartbeat (its counters and events).
    pub far: Option<Heartbeat>,
    /// Whether the other side was ever heard from.
    pub peer_seen: bool,
    /// Stack side: whether the identifier host's `identifier.json` came back.
    pub identifier_report_received: bool,
    pub failure: Option<String>,
}
