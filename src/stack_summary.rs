//! The stack's part of `summary.json` (`smiarc run`): what the launcher saw, and the
//! children's reports (`plant.json`, `controller.json`, `identifier.json`) merged. One
//! typed struct: the launcher writes it, the summary's text, plots, bench and tests read it,
//! and a renamed field is a compile error, not a silent 0. docs/run-folder.md lists the
//! fields; a test checks that list against a real run.

use serde::{Deserialize, Serialize};
use smiarc_ipc::latency::Percentiles;
use std::collections::BTreeMap;

/// Rejected messages by reason, per process.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct InvalidByProcess {
    pub plant: BTreeMap<String, u64>,
    pub controller: BTreeMap<String, u64>,
    pub identifier: BTreeMap<String, u64>,
}

/// The stack's latencies, ns.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct StackLatency {
    /// The controller's step (sample received → command computed).
    pub controller_compute: Percentiles,
    /// Sample published → command published (the controller's view).
    pub sample_to_command: Percentiles,
    /// Sample published → command received (the plant's view).
    pub round_trip: Percentiles,
    /// How late the plant woke for its periods.
    pub plant_wake_late: Percentiles,
    /// How late the paced controller woke before each sample (`--wait paced`).
    pub controller_wake_late: Percentiles,
    /// The horizon's prediction, after the command (off the critical path).
    pub controller_predict: Percentiles,
    /// β's latency: the SMI instant (its last sample published) → β received by the
    /// controller, on the controller host's clock (over Zenoh with `--remote`).
    #[serde(default)]
    pub bounds: Percentiles,
}

/// The stack's fields of `summary.json` (flattened into it beside the run's results).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct StackSummary {
    pub mode: String,
    pub prefix: String,
    pub run_id: u64,
    pub rate_hz: f64,
    pub wait: String,
    pub samples_published: u64,
    pub commands_received: u64,
    /// Lost in transport: gaps in k seen by the identifier (which needs every sample) or by
    /// the controller.
    pub samples_lost: u64,
    pub samples_lost_identifier: u64,
    pub samples_lost_controller: u64,
    /// Samples the controller received too late to answer (each is also a deadline miss at
    /// the plant).
    pub samples_superseded: u64,
    /// Telemetry the launcher did not receive (gaps in k), or rejected.
    pub telemetry_lost: u64,
    pub telemetry_rejected: u64,
    pub deadline_misses: u64,
    pub max_consecutive_misses: u64,
    pub safe_stops: u64,
    /// Per safe stop: missed periods until u = 0 was applied.
    pub periods_to_safe_stop: Vec<u64>,
    pub rearms: u64,
    pub commands_late: u64,
    pub overruns: u64,
    pub invalid_messages: u64,
    pub invalid_by_process: InvalidByProcess,
    pub identifier_lost_events: u64,
    /// The controller's plant outages (silences beyond its `--stale-ms`, ridden out) and
    /// the longest silence; `plant_stale`: silent for `--dead-s`, the run ended.
    pub plant_outages: u64,
    pub longest_plant_silence_ms: f64,
    pub plant_stale: bool,
    pub inconsistent_with_initial_bounds_steps: u64,
    pub center_outside_initial_bounds: Vec<bool>,
    pub outliers_rejected: u64,
    pub filter_restarts: u64,
    pub latency_ns: StackLatency,
    pub controller_core: Option<usize>,
    pub controller_pinned: bool,
    pub interrupted: bool,
    /// A controller lost during the run was heard from again (a restarted one rejoined).
    pub controller_rejoined: bool,
    pub beta_entries_looser: u64,
    /// Why the launcher ended the run before its planned end, if it did (the run's cause
    /// is the summary's `verdict`).
    pub failure: Option<String>,
    pub children_killed: Vec<String>,
    pub exit_codes: BTreeMap<String, Option<i32>>,
    pub dead_nodes_cleaned_at_start: u32,
    pub dead_nodes_cleaned_at_end: u32,
    pub iceoryx2_leftovers_removed: bool,
    /// β the controller could not time (their SMI instant no longer in its ring).
    #[serde(default)]
    pub bounds_untimed: u64,
    /// β the controller never got: gaps in the sequence numbers of those it accepted
    /// (lost on the way, or overwritten by newer ones in its buffer: counted, never
    /// silent).
    #[serde(default)]
    pub bounds_seq_gaps: u64,
    /// `--remote`: the stack-side Zenoh bridge's report (`bridge.json`; its counters, link
    /// events, and the identifier side's last heartbeat as `far`). docs/distributed.md.
    #[serde(default)]
    pub remote: Option<smiarc_remote::report::BridgeReport>,
    /// The command horizon and the supervision (docs/faults.md).
    #[serde(flatten)]
    pub supervision: Supervision,
}

/// The command horizon's and the supervision's part of the stack summary.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Supervision {
    /// Periods whose command was not there in time (= the plant's deadline misses).
    pub late_periods: u64,
    pub periods_on_horizon: u64,
    pub periods_held: u64,
    pub longest_open_loop: u64,
    pub horizon_exhaustions: u64,
    pub budget_exhaustions: u64,
    pub counter_trips: u64,
    pub miss_counter_max: u64,
    pub horizons_published: u64,
    pub horizons_received: u64,
    pub horizon_periods: u64,
    pub supervision_budget_periods: u64,
    pub supervision_miss_limit: u64,
    /// Periods the plant spent safe-stopped (u = 0), whatever stopped it.
    pub periods_in_safe_stop: u64,
    /// Safe stops forced by a plant-side fault (the rest are the supervision's).
    pub fault_stops: u64,
}
