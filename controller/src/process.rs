//! The `controller` process: a thin shell around [`ControllerCore`], pinned to its own core.
//!
//! Per sample k from `<prefix>/plant/sample` (validated: run id, seq, finite, magnitude,
//! order): compute u_k, publish the command (answering k) on `<prefix>/controller/command`,
//! then, off the critical path, the command horizon (the inputs predicted for the next
//! `controller.horizon_s`) on `<prefix>/controller/horizon`, any SMI bounds that arrived,
//! and the telemetry of the step on `<prefix>/controller/telemetry`. The loop and its
//! phases are in [`crate::shell`]. The hot loop allocates nothing, takes no lock and logs
//! nothing; latencies go into pre-allocated hdrhistograms:
//!
//! * `controller_compute`: sample received → command published;
//! * `sample_to_command`: sample timestamp (plant, CLOCK_MONOTONIC) → command published;
//! * `controller_predict`: the horizon's prediction and publication (after the command);
//! * `controller_wake_late`: `--wait paced`, how late each sleep before a sample ended.
//!
//! **lockstep**: at every SMI instant (k = jT/h, j ≥ 1) the controller waits (bounded) for
//! the identifier's β of that instant before computing u_k, as `simulate` does; no horizon.
//! **realtime**: β is applied from the sample after it arrived; if none comes for
//! `--bounds-stale-s`, ρ̂ is held (the shrink rule never widens) and this is reported.
//! A plant that stops publishing for `--stale-ms` is a **plant outage**: counted
//! (`plant_outages`, the longest in `longest_plant_silence_ms`), and the controller waits on
//! (it has nothing to answer; the plant side safe-stops on its own budget, and once samples
//! come back the re-arm handshake resumes control). A host that stalls the plant for a
//! fraction of a second degrades the run, it does not end it. Silent for `--dead-s`, the
//! plant is taken for dead: the controller reports it stale and exits non-zero (4).

use crate::shell::{ControlLoop, LoopEnd};
use crate::{ControllerCore, ControllerKind};
use clap::Parser;
use serde::{Deserialize, Serialize};
use smiarc_contract::{ExitCode, Role};
use smiarc_ipc::latency::{Latency, Percentiles};
use smiarc_ipc::lifecycle::Lifecycle;
use smiarc_ipc::shell::{self, by_reason, Context, Failure, Flow, Outcome, RoleStep, ShellError};
use smiarc_ipc::{rt, StackArgs, WaitMode};

#[derive(Debug, Parser)]
#[command(name = "controller", about = "SMI-ARC controller process of the smiarc stack")]
pub struct ControllerArgs {
    #[command(flatten)]
    pub stack: StackArgs,
    /// smi-arc, fixed-arc, drc or pid.
    #[arg(long, default_value = "smi-arc")]
    pub controller: String,
    /// Core to pin to, one of this machine's online cores 0..=N-1 (default: the last core).
    #[arg(long, value_parser = smiarc_ipc::rt::parse_core)]
    pub core: Option<usize>,
    /// SCHED_FIFO priority (in the range sched_get_priority_min/max give, 1..=99 on Linux)
    /// and mlockall (warns once and goes on where not permitted); none or 0: the default
    /// scheduler at `--nice`. Any other value is refused. `smiarc run` passes its `--rt-priority` (default
    /// 70) in real time only, never in lock-step; `StackOptions::new` (the library's
    /// launcher, src/stack_run/) passes none unless its `rt_priority` is set.
    /// With `--wait spin` a SCHED_FIFO thread meets the kernel's RT throttling (950 ms of
    /// every second by default); `--wait paced` sleeps every period and never does.
    #[arg(long, value_parser = smiarc_ipc::rt::parse_rt_priority, allow_negative_numbers = true)]
    pub rt_priority: Option<i32>,
    /// paced (sleep after each command until shortly before the next sample, then
    /// busy-poll), spin (busy-poll all the time) or event (block on the plant's
    /// sample-ready event). Standalone default: spin. `smiarc run` always passes its own
    /// `--wait` (default paced); `StackOptions::new` defaults to spin. Lock-step ignores
    /// paced (it never sleeps between samples).
    #[arg(long, value_enum, default_value_t = WaitMode::Spin)]
    pub wait: WaitMode,
    /// A silence of the plant longer than this (ms) is a plant outage: counted and
    /// reported, the controller waits on. The default leaves room for the multi-millisecond
    /// stalls of virtual machines; the plant side has its own, faster safe-stop rule.
    #[arg(long, default_value_t = 100.0)]
    pub stale_ms: f64,
    /// The plant is dead after this long without a sample (s): the run ends (exit 4).
    #[arg(long, default_value_t = 2.0)]
    pub dead_s: f64,
    /// Realtime: the identifier is reported lost after this long without bounds (s).
    #[arg(long, default_value_t = 0.2)]
    pub bounds_stale_s: f64,
    /// `--wait paced`: wake this long before the next sample is due (µs; waking a halted
    /// virtual CPU takes tens of µs: 19 µs late at p50, 65–100 µs at p99 on the project's
    /// machine). 80 gave the lowest round-trip p99 there (issue 11, docs/performance.md:
    /// 60 → 54.5 µs, 70 → 44.5, 80 → 35.5); 90 leaves less than the few µs the work after
    /// the command takes, so the controller never sleeps and SCHED_FIFO meets the kernel's
    /// RT throttling (50 ms stalls, measured).
    #[arg(long, default_value_t = 80)]
    pub pace_margin_us: u64,
    /// Nice value under the default scheduler (ignored with --rt-priority).
    #[arg(long, default_value_t = -20, allow_hyphen_values = true)]
    pub nice: i32,
    /// Lockstep: do not wait for the identifier at SMI instants (no identifier running).
    #[arg(long)]
    pub no_identifier: bool,
    /// Fresh samples answered before asking a safe-stopped plant to re-arm.
    #[arg(long, default_value_t = 3)]
    pub rearm_after: u64,
}

/// What the controller reports at the end (`controller.json`).
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct ControllerReport {
    pub role: String,
    pub controller: String,
    pub mode: String,
    pub wait: String,
    pub core: Option<usize>,
    pub pinned: bool,
    pub realtime_priority: bool,
    pub samples_received: u64,
    /// Samples received but not answered: a newer one was already waiting (the controller
    /// was late; the plant counts the deadline miss).
    pub samples_superseded: u64,
    /// Samples never received (gaps in k): lost in transport.
    pub samples_lost: u64,
    pub commands_published: u64,
    /// The last period this controller served (answered with a command): its sample index
    /// and plant time, s (none: it answered no sample). Its end, as the trace shows it.
    #[serde(default)]
    pub last_period_k: Option<u64>,
    #[serde(default)]
    pub last_period_s: Option<f64>,
    /// Command horizons published (one after each command in real time).
    pub horizons_published: u64,
    pub publish_failures: u64,
    pub bounds_applied: u64,
    /// β never received: gaps in the sequence numbers of the β accepted (lost on the way,
    /// or overwritten in the subscriber's buffer by newer ones while this controller was
    /// held up: only the newest β matters, and each is counted).
    #[serde(default)]
    pub bounds_seq_gaps: u64,
    pub identifier_lost_events: u64,
    /// Silences of the plant longer than `--stale-ms` that it came back from (or ended in).
    #[serde(default)]
    pub plant_outages: u64,
    #[serde(default)]
    pub longest_plant_silence_ms: f64,
    /// Silent for `--dead-s`: the run ended.
    pub plant_stale: bool,
    pub invalid_messages: u64,
    pub invalid_by_reason: std::collections::BTreeMap<String, u64>,
    pub beta_entries_ignored: u64,
    pub beta_entries_looser: u64,
    pub bounds_frozen: u64,
    /// `follow_smi` (docs/unknown-bounds.md): consistent β's, relocations of ρ̂, when, and
    /// consistent β entries that contradicted the evidence.
    pub consistent_beta: u64,
    pub relocations: u64,
    pub first_relocation_s: Option<f64>,
    pub evidence_conflicts: u64,
    pub arm_requests: u64,
    pub compute: Percentiles,
    pub sample_to_command: Percentiles,
    /// Horizon prediction and publication, after the command (off the critical path).
    pub predict: Percentiles,
    /// β's latency: SMI instant (its sample published) → received here, on this host's
    /// clock alone (controller/src/bounds_latency.rs).
    #[serde(default)]
    pub bounds_latency: Percentiles,
    /// β not timed (its SMI instant older than the ring, or never received).
    #[serde(default)]
    pub bounds_untimed: u64,
    /// `--wait paced`: how late the controller woke before each sample (empty otherwise).
    #[serde(default)]
    pub wake_late: Percentiles,
    pub theta_hat_final: Vec<f64>,
    pub rho_lower_final: Vec<f64>,
    pub rho_upper_final: Vec<f64>,
    pub completed: bool,
    pub failure: Option<String>,
}

/// Pins the process and sets its scheduling (where permitted; warns once otherwise).
fn schedule(args: &ControllerArgs, rep: &mut ControllerReport) {
    if let Some(c) = rep.core {
        rep.pinned = rt::pin_to_core(c);
    }
    if let Some(p) = args.rt_priority.filter(|p| *p > 0) {
        rep.realtime_priority = rt::realtime(p);
    } else if args.nice != 0 {
        // Under the default scheduler a busy-polling controller shares its core with any
        // other runnable task; nice −20 gives it ~99 % of the core against a nice-0 task
        // without SCHED_FIFO's throttling (see --rt-priority).
        // SAFETY: setpriority on this process.
        if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, args.nice) } != 0 {
            eprintln!(
                "warning: nice {} not permitted ({}); running at the default priority",
                args.nice,
                std::io::Error::last_os_error()
            );
        }
    }
}

impl RoleStep for ControlLoop {
    type Report = ControllerReport;

    fn started(&mut self, _start_ns: u64) {
        self.started_now();
    }

    fn step(&mut self, life: &mut Lifecycle) -> Flow {
        match self.run_once(life) {
            Ok(()) => Flow::Continue,
            Err(LoopEnd::Done) if self.rep.completed => Flow::Completed,
            Err(LoopEnd::Done) => Flow::Stopped,
            Err(LoopEnd::NoBounds) => Flow::Failed(Failure::no_peer(self.rep.failure.clone().unwrap_or_default())),
            Err(LoopEnd::PlantStale) => Flow::Failed(Failure::stale(self.rep.failure.clone().unwrap_or_default())),
        }
    }

    fn report(&mut self, outcome: &Outcome) -> ControllerReport {
        let untimed = self.bounds_untimed();
        let core = &self.core;
        let rep = &mut self.rep;
        if rep.failure.is_none() {
            rep.failure = outcome.failure.clone();
        }
        rep.invalid_messages = self.rejects.total() + outcome.control_rejected;
        rep.invalid_by_reason = by_reason(&[&self.rejects]);
        rep.compute = self.compute.percentiles();
        rep.sample_to_command = self.s2c.percentiles();
        rep.predict = self.predict.percentiles();
        rep.bounds_latency = self.bounds_latency.percentiles();
        rep.bounds_untimed = untimed;
        rep.wake_late = self.wake_late.percentiles();
        rep.theta_hat_final = core.theta_hat().to_vec();
        let (l, u) = core.rho();
        rep.rho_lower_final = l.to_vec();
        rep.rho_upper_final = u.to_vec();
        let sc = core.shrink_counters();
        rep.beta_entries_ignored = sc.ignored_entries;
        rep.bounds_frozen = sc.frozen;
        rep.beta_entries_looser = sc.looser_entries;
        let rc = core.relocation_counters();
        rep.consistent_beta = rc.consistent_beta;
        rep.relocations = rc.relocations;
        rep.first_relocation_s = rc.first_relocation_t;
        rep.evidence_conflicts = rc.evidence_conflicts;
        rep.clone()
    }

    fn histograms(&self) -> Vec<&Latency> {
        vec![&self.compute, &self.s2c, &self.predict, &self.wake_late, &self.bounds_latency]
    }

    fn log_lines(&self, rep: &ControllerReport) -> Vec<String> {
        let mut lines: Vec<String> = self.histograms().iter().map(|h| h.line()).collect();
        lines.push(format!(
            "{} samples, {} superseded, {} lost, {} commands, {} horizons, {} bounds applied, {} invalid{}",
            rep.samples_received,
            rep.samples_superseded,
            rep.samples_lost,
            rep.commands_published,
            rep.horizons_published,
            rep.bounds_applied,
            rep.invalid_messages,
            rep.failure.as_ref().map(|f| format!("; {f}")).unwrap_or_default()
        ));
        lines
    }
}

/// Runs the controller process; returns its exit code.
pub fn run(args: ControllerArgs) -> ExitCode {
    shell::run("controller", Role::Controller, &args.stack, |ctx| build(&args, ctx))
}

/// The controller's step on the opened ports, pinned and scheduled.
fn build(args: &ControllerArgs, ctx: &Context) -> Result<ControlLoop, ShellError> {
    let kind: ControllerKind = args.controller.parse().map_err(ShellError::role)?;
    let mut rep = ControllerReport {
        role: "controller".into(),
        controller: kind.to_string(),
        mode: ctx.args.mode.as_str().into(),
        wait: format!("{:?}", args.wait).to_lowercase(),
        core: args.core.or_else(rt::last_core),
        ..Default::default()
    };
    schedule(args, &mut rep);
    let core = ControllerCore::from_scenario(&ctx.sc, kind);
    ControlLoop::new(args, ctx, core, rep)
}
