//! `smiarc run`: the three-process stack, started, watched and stopped by one command.
//!
//! 1. The resolved scenario is written to `<run>/scenario.toml`; every child reads it, so
//!    all three see exactly the same parameters. A fresh run id is drawn.
//! 2. iceoryx2 dead-node cleanup runs for the prefix (a restart after a SIGKILL starts
//!    clean), then plant-sim, controller and identifier are started as children of this
//!    process (`smiarc plant-sim …` etc.) through [`smiarc_ipc::launch`], their output in
//!    `<run>/<role>.log`; each gets SIGTERM if the launcher dies (PR_SET_PDEATHSIG).
//! 3. The launcher waits (bounded) until each announces READY, then sends START.
//! 4. While the run goes, it records the controller's telemetry into the trace (the same
//!    format and code as `simulate`) and the identifier's bounds.
//! 5. At the end (the plant's last sample answered), on Ctrl-C or SIGTERM, or when a child
//!    fails, it sends STOP, waits up to 3 s for the children (0.9 s after a signal), kills
//!    what is left, removes the prefix's iceoryx2 leftovers, and merges the children's
//!    reports into `summary.json` ([`crate::stack_summary::StackSummary`]).

mod finish;
mod start;
mod watch;

use crate::simulate::{Recorder, RunEnd};
use crate::summary::Summary;
use smiarc_contract::Scenario;
use smiarc_controller::ControllerKind;
use smiarc_ipc::{Mode, WaitMode};
use start::Stack;
use std::path::{Path, PathBuf};
use watch::Watch;

/// How to run the stack.
#[derive(Debug, Clone)]
pub struct StackOptions {
    pub mode: Mode,
    pub prefix: String,
    pub controller: ControllerKind,
    pub wait: WaitMode,
    pub core: Option<usize>,
    pub rt_priority: Option<i32>,
    /// What the run records (run.mcap, trace.csv, every N-th period).
    pub record: crate::record::Recording,
    /// Seconds to wait for READY, and for a silent peer in lock-step mode.
    pub peer_timeout: f64,
    /// Extra arguments for each child (role → args), e.g. fault-injection options.
    pub plant_args: Vec<String>,
    pub controller_args: Vec<String>,
    pub identifier_args: Vec<String>,
    /// Run without an identifier process (fault tests start their own).
    pub no_identifier: bool,
    /// The executable whose `plant-sim`, `controller`, `identifier` subcommands are the
    /// children (default: this executable).
    pub exe: Option<PathBuf>,
    /// Run id (default: a fresh one).
    pub run_id: Option<u64>,
    /// The plant-side process instead of `<exe> plant-sim`: a command line (words separated
    /// by spaces, no quoting), e.g. `drive-bridge --drive 10.0.0.2:7402`; the contract's
    /// arguments (`--prefix`, `--run-id`, `--scenario`, `--mode`, `--out`, …) and
    /// `plant_args` are appended.
    pub plant_cmd: Option<String>,
    /// A controller that exits early is reported, and the run goes on (the plant
    /// safe-stops; a restarted controller may rejoin). Without it, the run ends.
    pub keep_going: bool,
    /// An identifier that exits early ends the run (the behaviour before the command
    /// horizon). By default the run goes on with ρ̂ held (it only ever shrinks, so holding
    /// it is safe), the loss is in `events`, and a restarted identifier rejoins.
    pub stop_on_identifier_loss: bool,
    /// Serve the streams live to Foxglove on this `HOST:PORT` ([`crate::live`]).
    pub live: Option<String>,
    /// The identifier runs on another host: `smiarc zenoh-bridge --side stack` is started
    /// with these extra arguments (its Zenoh endpoints) in place of a local identifier
    /// (docs/distributed.md).
    pub remote: Option<Vec<String>>,
}

/// A run that did not end as planned: why, and its summary where one was written
/// (partial results: `status`, `error`, the data recorded until then).
#[derive(Debug)]
pub struct RunFailure {
    pub error: crate::Error,
    pub summary: Option<Box<Summary>>,
}

impl<E: Into<crate::Error>> From<E> for RunFailure {
    fn from(error: E) -> Self {
        RunFailure { error: error.into(), summary: None }
    }
}

impl std::fmt::Display for RunFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.error.fmt(f)
    }
}

impl StackOptions {
    pub fn new(mode: Mode, prefix: &str, controller: ControllerKind) -> Self {
        StackOptions {
            mode,
            prefix: prefix.to_string(),
            controller,
            wait: WaitMode::Spin,
            core: None,
            rt_priority: None,
            record: crate::record::Recording::default(),
            peer_timeout: 10.0,
            plant_args: vec![],
            controller_args: vec![],
            identifier_args: vec![],
            no_identifier: false,
            exe: None,
            run_id: None,
            keep_going: false,
            stop_on_identifier_loss: false,
            live: None,
            plant_cmd: None,
            remote: None,
        }
    }
}

/// Runs the scenario on the three-process stack and records it into `dir`.
pub fn run_stack(sc: &Scenario, opts: &StackOptions, dir: &Path) -> Result<Summary, RunFailure> {
    run_stack_with_progress(sc, opts, dir, &mut |_, _| {})
}

/// [`run_stack`] with a progress hook: `progress(periods recorded, periods in the run)`,
/// called about a thousand times over the run. It only observes the run.
///
/// The phases: [`start::Stack::start`] (children, READY, START), [`watch::Watch::run`]
/// (drain, record, watch the children until the end), [`finish::stop`] (STOP, reap,
/// clean up), then the summary from the children's typed reports.
pub fn run_stack_with_progress(
    sc: &Scenario,
    opts: &StackOptions,
    dir: &Path,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Summary, RunFailure> {
    let mut stack = Stack::start(sc, opts, dir)?;
    let (run_id, start_ns) = (stack.run_id, stack.start_ns);
    let mut rec = Recorder::create(sc, opts.controller, dir, &opts.record, &crate::record::stack::CHANNELS)
        .map_err(crate::Error::io("cannot create the recording"))?;
    rec.set_t0_ns(start_ns);
    let mut watch = Watch::new(sc, opts, &stack, rec);
    let watched = watch.run(&mut stack, progress);
    let ended = finish::stop(stack, &opts.prefix, watch.interrupted);
    watched?;

    let reports = finish::Reports::read(dir);
    let fin = finish::final_state(sc, watch.last_tel.as_ref(), watch.last_bounds.as_ref(), &reports.controller);
    let stack = finish::stack_summary(sc, opts, run_id, &watch, &reports, &ended);
    let end = RunEnd {
        events: finish::run_events(sc, &watch, &reports),
        reached_end: finish::reached_end(sc, &watch, &reports),
        periods_run: (reports.plant.periods_run > 0).then_some(reports.plant.periods_run),
    };
    let summary = watch.rec.finish_as(&fin, Some(stack), end).map_err(crate::Error::io("cannot write the summary"))?;
    let Some(why) = summary.error.clone() else { return Ok(summary) };
    let error = format!("{why}; results in {}", dir.display()).into();
    Err(RunFailure { error, summary: Some(Box::new(summary)) })
}

/// The controller's own arguments (after the contract's common ones).
fn controller_args(opts: &StackOptions, ctl_core: Option<usize>) -> Vec<String> {
    let mut ctl_extra = vec!["--controller".to_string(), opts.controller.to_string()];
    ctl_extra.push("--wait".into());
    ctl_extra.push(match opts.wait {
        WaitMode::Spin => "spin".into(),
        WaitMode::Event => "event".into(),
        WaitMode::Paced => "paced".into(),
    });
    if let Some(c) = ctl_core {
        ctl_extra.extend(["--core".to_string(), c.to_string()]);
    }
    if let Some(p) = opts.rt_priority {
        ctl_extra.extend(["--rt-priority".to_string(), p.to_string()]);
    }
    if opts.no_identifier {
        ctl_extra.push("--no-identifier".into());
    }
    ctl_extra.extend(opts.controller_args.iter().cloned());
    ctl_extra
}
