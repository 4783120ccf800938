//! The plant side's command line and report: what every plant-side process (plant-sim,
//! drive-bridge, the conformance suite's broken plant) takes and leaves in `plant.json`
//! (docs/plant-contract.md, "Shutdown").

use super::{SafeStopCounters, SupervisionRule};
use crate::latency::Percentiles;
use crate::shell::ShellError;
use crate::{rt, Mode, StackArgs};
use clap::Args;
use serde::{Deserialize, Serialize};

/// Options of every plant-side process.
#[derive(Debug, Clone, Args)]
pub struct PlantSideArgs {
    #[command(flatten)]
    pub stack: StackArgs,
    /// Realtime: the command for sample k must arrive within this fraction of the period.
    #[arg(long, default_value_t = 0.9)]
    pub deadline_fraction: f64,
    /// Realtime: the supervision's time budget, ms (default: the scenario's
    /// `supervision.budget_s`): the longest stretch without a fresh command before the
    /// safe stop (u = 0).
    #[arg(long)]
    pub budget_ms: Option<f64>,
    /// Realtime: the leaky miss counter's limit (default: the scenario's
    /// `supervision.miss_limit`).
    #[arg(long)]
    pub miss_limit: Option<u64>,
    /// Cores the plant may run on (default: all but the last, which is the controller's).
    #[arg(long, value_delimiter = ',')]
    pub cores: Vec<usize>,
    /// Notify `<prefix>/plant/sample-ready` after each sample (for a controller with --wait event).
    #[arg(long)]
    pub notify_samples: bool,
    /// Spin this long (µs) before each sample instant and while a command is due (waking a
    /// halted virtual CPU from a timer costs tens of µs; the spin absorbs it).
    /// Default: 60 % of the period, at most 60 µs.
    #[arg(long)]
    pub spin_us: Option<u64>,
    /// SCHED_FIFO priority of the plant (it sleeps between samples, so it only preempts
    /// the identifier and launcher on its core when a sample is due); 0 = default scheduler.
    /// Where not permitted it warns once and goes on.
    #[arg(long, default_value_t = 60)]
    pub rt_priority: i32,
}

impl PlantSideArgs {
    /// The supervision rule: the scenario's, with the command line's overrides.
    pub fn supervision(&self, sc: &smiarc_contract::Scenario) -> Result<SupervisionRule, ShellError> {
        let mut rule = SupervisionRule::from_scenario(sc);
        if let Some(ms) = self.budget_ms {
            if !(ms.is_finite() && ms > 0.0) {
                return Err(ShellError::Config(format!("--budget-ms must be a finite number > 0 (got {ms})")));
            }
            rule.budget_periods = ((ms * 1e-3 / sc.rates.control_period_s).round() as u64).max(1);
        }
        if let Some(l) = self.miss_limit {
            rule.limit = l;
        }
        Ok(rule)
    }

    /// The plant's scheduling: its cores, a 1 ns timer slack, SCHED_FIFO in real time.
    pub fn schedule(&self) {
        rt::restrict_to_shared_cores(&self.cores);
        rt::set_timer_slack_ns(1);
        if self.rt_priority > 0 && self.stack.mode == Mode::Realtime {
            rt::realtime(self.rt_priority);
        }
    }
}

/// What a plant-side process reports at the end (`plant.json`; a drive bridge adds its
/// drive's fields).
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct PlantReport {
    pub role: String,
    pub mode: String,
    pub rate_hz: f64,
    pub steps_planned: u64,
    pub samples_published: u64,
    pub publish_failures: u64,
    pub commands_received: u64,
    pub commands_late: u64,
    /// Deadline misses, safe stops, re-arms (the rule of `smiarc_ipc::plant_side`).
    #[serde(flatten)]
    pub safe_stop: SafeStopCounters,
    pub invalid_messages: u64,
    pub invalid_by_reason: std::collections::BTreeMap<String, u64>,
    pub overruns: u64,
    pub round_trip: Percentiles,
    pub wake_late: Percentiles,
    pub completed: bool,
    pub stopped_early: bool,
    pub failure: Option<String>,
    pub final_state: Vec<f64>,
    /// Periods the plant ran (their input applied), whether or not their sample reached the
    /// controller in time: the run's `steps`.
    #[serde(default)]
    pub periods_run: u64,
    /// The faults it saw, in order (each safe-stopped it at once).
    #[serde(default)]
    pub faults: Vec<super::PlantFault>,
}
