//! The stack cases (`stack-spin`, `stack-event`, `stack-default`, …) and the throughput runs: the real
//! three-process stack through the library's launcher (`smiarc::stack_run::run_stack`),
//! the children being this executable's `plant-sim`, `controller` and `identifier` roles
//! (the same code as the `smiarc` binary's subcommands).
//!
//! A stack round trip is the plant's own measurement (`plant-sim`: sample published →
//! command received, CLOCK_MONOTONIC), taken from the run's `plant.json` and
//! `plant_round_trip.hgrm` (see [`crate::hist`]). It counts the commands that arrived
//! within the deadline (0.9·h); those that did not are the run's deadline misses,
//! reported beside it. The plant records from its first sample on: its histogram has no
//! warm-up cut (the first milliseconds of each run are in it).

use crate::error::BenchError;
use crate::hist::{from_cdf_points, stack_run_points, Pcts};
use crate::pingpong::allow_all_cores;
use hdrhistogram::Histogram;
use serde::Serialize;
use smiarc::run_dir::files;
use smiarc::simulate::simulate;
use smiarc::stack_run::{run_stack, StackOptions};
use smiarc_contract::messages::Role;
use smiarc_contract::{load_scenario, Scenario};
use smiarc_controller::process::ControllerReport;
use smiarc_controller::ControllerKind;
use smiarc_ipc::plant_side::PlantReport;
use smiarc_ipc::{Mode, WaitMode};
use std::path::Path;
use std::time::Instant;

/// The paper scenario for `duration_s`.
pub fn paper(duration_s: f64) -> Scenario {
    load_scenario("paper", &[format!("duration_s={duration_s}")]).expect("the embedded paper scenario is valid")
}

/// What one stack run gave.
#[derive(Debug, Clone, Serialize)]
pub struct StackRun {
    pub case: String,
    pub round: usize,
    pub dir: String,
    pub duration_s: f64,
    pub samples_published: u64,
    /// Round trips in the plant's histogram (commands in time).
    pub round_trips: u64,
    pub deadline_misses: u64,
    pub safe_stops: u64,
    pub overruns: u64,
    /// The longest run of consecutive deadline misses (periods): ~500 at 10 kHz is the
    /// kernel's RT throttling (50 ms of every second) stopping a SCHED_FIFO controller.
    pub max_consecutive_misses: u64,
    pub round_trip: Pcts,
    pub plant_wake_late: Pcts,
    /// `--wait paced`: how late the controller woke before each sample (empty otherwise).
    pub controller_wake_late: Pcts,
    pub controller_compute: Pcts,
    pub sample_to_command: Pcts,
    /// The launcher's error, if the run did not end cleanly (its results are still used).
    pub error: Option<String>,
    /// Health messages the attached `smiarc top` received (`stack-spin-top`; None: no
    /// monitor attached).
    pub monitor_received: Option<u64>,
    #[serde(skip)]
    pub hist: Option<Histogram<u64>>,
}

/// How a stack case runs the stack.
#[derive(Debug, Clone)]
pub struct StackCase {
    /// The controller's wait mode.
    pub wait: WaitMode,
    /// The controller's SCHED_FIFO priority (None: the default scheduler).
    pub rt_priority: Option<i32>,
    /// Extra `plant-sim` options.
    pub plant_args: Vec<String>,
    /// `smiarc top` attached during the run ([`crate::monitor`]).
    pub top: bool,
    /// Extra `controller` options.
    pub controller_args: Vec<String>,
}

/// Runs the paper scenario on the stack in real time for `duration_s` and reads the
/// plant's round trips. `prefix` must be unused; `dir` is created.
pub fn stack_round(
    case: &str,
    round: usize,
    prefix: &str,
    how: &StackCase,
    duration_s: f64,
    dir: &Path,
) -> Result<StackRun, BenchError> {
    std::fs::create_dir_all(dir).map_err(BenchError::io(format!("cannot create {}", dir.display())))?;
    let sc = paper(duration_s);
    let mut opts = StackOptions::new(Mode::Realtime, prefix, ControllerKind::SmiArc);
    opts.wait = how.wait;
    opts.record = smiarc::record::Recording::every(1);
    opts.plant_args = how.plant_args.clone();
    opts.controller_args = how.controller_args.clone();
    opts.rt_priority = how.rt_priority;
    // the monitor gets the run's length and a margin for the start-up; it leaves when the
    // stack is gone
    let observer = if how.top { Some(crate::monitor::Observer::start(prefix, duration_s + 30.0)?) } else { None };
    let r = run_stack(&sc, &opts, dir);
    let watched = observer.map(|o| o.finish(std::time::Duration::from_secs(5)));
    // the launcher ran in this process: its node is gone only now
    let _ = smiarc_ipc::domain::remove_leftovers(&opts.prefix);
    allow_all_cores();
    let mut error = r.err().map(|f| f.error.to_string());
    let monitor_received = match watched {
        Some(Ok(n)) => Some(n),
        Some(Err(e)) => {
            error = error.or(Some(e.to_string())); // the row's text
            Some(0)
        }
        None => None,
    };
    let plant: PlantReport = files::read_report(dir, Role::Plant)
        .ok_or_else(|| format!("no plant report in {} ({})", dir.display(), error.clone().unwrap_or_default()))?;
    let ctl: ControllerReport = files::read_report(dir, Role::Controller).unwrap_or_default();
    let exact = plant.round_trip;
    let hgrm = std::fs::read_to_string(dir.join("plant_round_trip.hgrm")).unwrap_or_default();
    let hist = from_cdf_points(&stack_run_points(&hgrm, &exact));
    Ok(StackRun {
        case: case.to_string(),
        round,
        dir: dir.display().to_string(),
        duration_s,
        samples_published: plant.samples_published,
        round_trips: exact.count,
        deadline_misses: plant.safe_stop.deadline_misses,
        safe_stops: plant.safe_stop.safe_stops,
        overruns: plant.overruns,
        max_consecutive_misses: plant.safe_stop.max_consecutive_misses,
        round_trip: exact,
        plant_wake_late: plant.wake_late,
        controller_wake_late: ctl.wake_late,
        controller_compute: ctl.compute,
        sample_to_command: ctl.sample_to_command,
        error,
        monitor_received,
        hist: Some(hist),
    })
}

/// Simulated seconds per wall-clock second of one way of running the paper scenario.
#[derive(Debug, Clone, Serialize)]
pub struct Throughput {
    pub what: String,
    pub simulated_s: f64,
    /// Wall-clock seconds of each repetition.
    pub wall_s: Vec<f64>,
    /// simulated_s / median(wall_s).
    pub realtime_factor: f64,
    pub note: String,
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        f64::NAN
    } else {
        s[s.len() / 2]
    }
}

/// What a throughput run of `simulate` records: (label, recording, note).
pub fn simulate_recordings() -> [(&'static str, smiarc::record::Recording, &'static str); 3] {
    use smiarc::record::Recording;
    [
        ("mcap", Recording::every(1), "every period in run.mcap (the default)"),
        ("mcap+csv", Recording::every(1).with_csv(), "every period in run.mcap and trace.csv (--csv)"),
        ("none", Recording::every(0).without_mcap(), "nothing recorded (--trace-every 0 --no-mcap)"),
    ]
}

/// `smiarc simulate` (one process, deterministic), `reps` times, recording `rec`.
pub fn simulate_throughput(
    duration_s: f64,
    (label, rec, note): (&str, smiarc::record::Recording, &str),
    reps: usize,
    dir: &Path,
) -> Result<Throughput, BenchError> {
    let sc = paper(duration_s);
    let mut wall = vec![];
    for i in 0..reps.max(1) {
        let d = dir.join(format!("simulate-{label}-{}", i + 1));
        std::fs::create_dir_all(&d).map_err(BenchError::io(format!("cannot create {}", d.display())))?;
        let t = Instant::now();
        simulate(&sc, ControllerKind::SmiArc, &d, &rec).map_err(BenchError::io("simulate"))?;
        wall.push(t.elapsed().as_secs_f64());
    }
    let m = median(&wall);
    Ok(Throughput {
        what: format!("simulate, records {label}"),
        simulated_s: duration_s,
        realtime_factor: duration_s / m,
        wall_s: wall,
        note: note.into(),
    })
}

/// A lock-step three-process run (bit-identical to simulate): the launcher's run time
/// (START → last telemetry, `summary.wall_time_s`) and the whole call with start-up and
/// shutdown.
pub fn lockstep_throughput(prefix: &str, duration_s: f64, dir: &Path) -> Result<Throughput, BenchError> {
    let sc = paper(duration_s);
    let d = dir.join("lockstep");
    std::fs::create_dir_all(&d).map_err(BenchError::io(format!("cannot create {}", d.display())))?;
    let opts = StackOptions::new(Mode::Lockstep, prefix, ControllerKind::SmiArc);
    let t = Instant::now();
    let r = run_stack(&sc, &opts, &d);
    let _ = smiarc_ipc::domain::remove_leftovers(prefix);
    let total = t.elapsed().as_secs_f64();
    allow_all_cores();
    let s = r.map_err(|f| f.error.to_string())?;
    Ok(Throughput {
        what: "lock-step stack (3 processes), trace_every 1".into(),
        simulated_s: duration_s,
        realtime_factor: duration_s / s.wall_time_s,
        wall_s: vec![s.wall_time_s],
        note: format!("run time START → last telemetry; {total:.2} s with start-up and shutdown"),
    })
}
