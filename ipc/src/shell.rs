//! The role runtime: what every stack process (plant side, controller, identifier) does
//! around its own step, in one place (docs/plant-contract.md, "Start-up handshake",
//! "Shutdown", "Exit codes"):
//!
//! 1. read the scenario, open the prefix's iceoryx2 domain and the stack's services;
//! 2. let the role build itself on them ([`Context`]);
//! 3. [`RoleStep::before_ready`] (a drive bridge enables its drive), announce READY, wait
//!    (bounded: `--peer-timeout`) for START, calling [`RoleStep::while_waiting`] between
//!    polls; announce RUNNING;
//! 4. call [`RoleStep::step`] until it ends the run, or STOP / SIGINT / SIGTERM does;
//! 5. [`RoleStep::wind_down`]; after a completed run wait (bounded) for STOP, so that what
//!    the role published last stays readable until the launcher has taken it;
//! 6. write `<out>/<role>.json` ([`RoleStep::report`]) and the role's histograms, print
//!    its summary lines, announce FINISHED or FAILED (with the `fail_reason`), and return
//!    the [`ExitCode`].
//!
//! A role implements only its step: which ports it holds, what one pass of its loop does,
//! and what its report says. The runtime adds nothing to the hot loop but one relaxed check
//! of the stop flag per pass.

use crate::clock::nap;
use crate::error::IpcError;
use crate::latency::Latency;
use crate::lifecycle::{Lifecycle, StartOutcome};
use crate::ports::StackPorts;
use crate::{Domain, StackArgs};
use serde::Serialize;
use smiarc_contract::messages::fail_reason;
use smiarc_contract::validate::{Reject, RejectCounts};
use smiarc_contract::{ConfigError, ExitCode, ProcessState, Role, Scenario};
use std::collections::BTreeMap;

/// Why a process could not run at all (exit [`ExitCode::Error`]).
#[derive(Debug, thiserror::Error)]
pub enum ShellError {
    /// An argument is invalid (the message names it).
    #[error("{0}")]
    Config(String),
    /// The scenario is invalid (the error names the field).
    #[error(transparent)]
    Scenario(#[from] ConfigError),
    /// The iceoryx2 domain, a service or a port could not be opened.
    #[error(transparent)]
    Ports(#[from] IpcError),
    /// A device or the OS refused something (a socket, a drive link).
    #[error("{0}")]
    Device(String),
    /// The role's own typed error (e.g. the drive crate's `DriveError`), kept as it is.
    #[error(transparent)]
    Role(Box<dyn std::error::Error + Send + Sync>),
}

impl ShellError {
    /// A role's own error.
    pub fn role(e: impl std::error::Error + Send + Sync + 'static) -> ShellError {
        ShellError::Role(Box::new(e))
    }
}

/// A role gave up: its exit code and the reason (into the report's `failure`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failure {
    pub code: ExitCode,
    pub why: String,
}

impl Failure {
    /// A peer never came, or went silent in lock-step (exit 3).
    pub fn no_peer(why: impl Into<String>) -> Self {
        Failure { code: ExitCode::NoPeer, why: why.into() }
    }

    /// A peer went stale during the run (exit 4).
    pub fn stale(why: impl Into<String>) -> Self {
        Failure { code: ExitCode::PeerStale, why: why.into() }
    }
}

/// What one pass of a role's loop says about the run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Continue,
    /// The run is over as planned (the last sample): wait for STOP, exit 0.
    Completed,
    /// The run is over, but not as planned (e.g. a bridge that never published): exit 0.
    Ended,
    /// STOP or a signal: exit 0.
    Stopped,
    /// Give up.
    Failed(Failure),
}

/// How the run ended, for the role's report.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Outcome {
    /// The run went to its planned end.
    pub completed: bool,
    /// STOP or a signal ended it before its end.
    pub stopped_early: bool,
    /// Why it failed, if it did.
    pub failure: Option<String>,
    pub exit: ExitCode,
    /// Control messages the life-cycle rejected (foreign run, old seq).
    pub control_rejected: u64,
}

impl Outcome {
    fn of(flow: &Flow, control_rejected: u64) -> Outcome {
        let (exit, failure) = match flow {
            Flow::Failed(f) => (f.code, Some(f.why.clone())),
            _ => (ExitCode::Ok, None),
        };
        Outcome {
            completed: *flow == Flow::Completed,
            stopped_early: *flow == Flow::Stopped,
            failure,
            exit,
            control_rejected,
        }
    }
}

/// What a role is built from.
pub struct Context<'a> {
    pub args: &'a StackArgs,
    pub sc: Scenario,
    /// The run id (`--run-id`, or a fresh one).
    pub run_id: u64,
    pub ports: StackPorts,
}

impl Context<'_> {
    /// Whether the run is in lock-step.
    pub fn lockstep(&self) -> bool {
        self.args.mode == crate::Mode::Lockstep
    }
}

/// A role's step: the only part of a process that is its own.
pub trait RoleStep {
    /// The role's report (`<out>/<role>.json`).
    type Report: Serialize;

    /// Before READY (a drive bridge enables its drive here). A failure is reported like
    /// one during the run.
    fn before_ready(&mut self, _life: &mut Lifecycle) -> Result<(), Failure> {
        Ok(())
    }

    /// Between polls while waiting for START.
    fn while_waiting(&mut self) {
        nap(200_000);
    }

    /// START arrived: the run begins at `start_ns` (CLOCK_MONOTONIC).
    fn started(&mut self, _start_ns: u64) {}

    /// One pass of the role's loop.
    fn step(&mut self, life: &mut Lifecycle) -> Flow;

    /// After the loop (also after a STOP or a time-out before START), before the report.
    fn wind_down(&mut self) {}

    /// The report of the run.
    fn report(&mut self, outcome: &Outcome) -> Self::Report;

    /// Histograms saved as `<out>/<name>.hgrm`.
    fn histograms(&self) -> Vec<&Latency> {
        vec![]
    }

    /// What the process prints at the end (stderr, one line each).
    fn log_lines(&self, report: &Self::Report) -> Vec<String>;
}

/// Runs a role as a process: `process` names it in its messages, `role` in its status and
/// its report; `build` makes its step on the opened ports. Returns the exit code.
pub fn run<R: RoleStep>(
    process: &str,
    role: Role,
    args: &StackArgs,
    build: impl FnOnce(&Context) -> Result<R, ShellError>,
) -> ExitCode {
    match run_role(process, role, args, build) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("{process}: error: {e}");
            ExitCode::Error
        }
    }
}

fn run_role<R: RoleStep>(
    process: &str,
    role: Role,
    args: &StackArgs,
    build: impl FnOnce(&Context) -> Result<R, ShellError>,
) -> Result<ExitCode, ShellError> {
    let sc = args.scenario()?;
    let domain = Domain::open(&args.prefix, role.name())?;
    let lockstep = args.mode == crate::args::Mode::Lockstep;
    let ports = StackPorts::open_for(&domain, &sc, lockstep)?;
    let ctx = Context { args, sc, run_id: args.effective_run_id(), ports };
    let mut step = build(&ctx)?;
    let mut life = Lifecycle::new(&ctx.ports, role, ctx.run_id)?;
    let flow = match step.before_ready(&mut life) {
        Err(f) => {
            eprintln!("{process}: {}", f.why);
            Flow::Failed(f)
        }
        Ok(()) => match life.ready_and_wait_for_start_with(args.peer_timeout, || step.while_waiting()) {
            StartOutcome::Start(t) => {
                life.announce(ProcessState::Running, 0);
                step.started(t);
                run_loop(&mut step, &mut life)
            }
            StartOutcome::Stopped => Flow::Stopped,
            StartOutcome::TimedOut => Flow::Failed(Failure::no_peer("no START within --peer-timeout")),
        },
    };
    step.wind_down();
    if flow == Flow::Completed {
        life.wait_for_stop(2.0);
    }
    let outcome = Outcome::of(&flow, life.rejected);
    finish(process, role, &args.out_dir(), &mut step, &mut life, &outcome);
    drop(domain);
    Ok(outcome.exit)
}

/// The loop: the role's step until it ends the run, or STOP / a signal does.
fn run_loop<R: RoleStep>(step: &mut R, life: &mut Lifecycle) -> Flow {
    loop {
        if life.should_stop() {
            return Flow::Stopped;
        }
        match step.step(life) {
            Flow::Continue => {}
            end => return end,
        }
    }
}

fn finish<R: RoleStep>(
    process: &str,
    role: Role,
    out: &std::path::Path,
    step: &mut R,
    life: &mut Lifecycle,
    outcome: &Outcome,
) {
    let rep = step.report(outcome);
    for h in step.histograms() {
        let _ = h.save(out);
    }
    if let Err(e) = crate::report::write_report(out, role.name(), &rep) {
        eprintln!("{process}: cannot write {}.json: {e}", role.name());
    }
    for line in step.log_lines(&rep) {
        eprintln!("{process}: {line}");
    }
    let (state, detail) = match outcome.exit {
        ExitCode::Ok => (ProcessState::Finished, 0),
        ExitCode::PeerStale => (ProcessState::Failed, fail_reason::PEER_STALE),
        ExitCode::NoPeer => (ProcessState::Failed, fail_reason::PEER_TIMEOUT),
        ExitCode::Error => (ProcessState::Failed, 0),
    };
    life.announce(state, detail);
}

/// Rejected messages by reason (the reports' `invalid_by_reason`), the reasons with a
/// count only.
pub fn by_reason(counts: &[&RejectCounts]) -> BTreeMap<String, u64> {
    let mut m = BTreeMap::new();
    for r in Reject::ALL {
        let n: u64 = counts.iter().map(|c| c.get(r)).sum();
        if n > 0 {
            m.insert(r.as_str().into(), n);
        }
    }
    m
}
