//! `smiarc conformance --plant "<command>"`: checks any plant-side process (plant-sim, a
//! drive bridge, someone's own bridge) against docs/plant-contract.md. It starts the
//! process with the contract's arguments (`--prefix`, `--run-id`, `--scenario`, `--mode
//! realtime`, `--out`, `--peer-timeout`), plays the controller side itself over the real
//! ports (a test controller, pinned to the last core like the stack's), and runs the
//! phases, by sample index k:
//!
//! | k | what the test controller does | what is checked |
//! |---|---|---|
//! | 0 … | answers every sample at once with a known u (a slow sine, ±2 N) | READY/START handshake; consecutive k, t = k·h, increasing seq; the declared rate; `u_applied` echoes the command answering k − 1 |
//! | `bad_at` + 0/10/20/30 | sends a bad command first (NaN, foreign run id, an old seq, \|u\| > u_max), each with a distinctive u, then the good one | the bad one is never applied |
//! | `stop_at` (the first armed, in-time sample from 600 on with the miss counter at 0) … | stops answering (no horizon sent yet) | DEADLINE_MISSED reported; the last command held for the budget ([`BUDGET`] = 8 periods, the scenario's `supervision.budget_s`): SAFE_STOP exactly at `stop_at` + budget + 1, with `u_applied` = 0 |
//! | `stop_at` + 20 … | answers again, without ARM_REQUEST (u = 3 N) | stays safe-stopped, `u_applied` = 0 |
//! | `stop_at` + 70 … | sets ARM_REQUEST | re-armed within 10 samples, echoes again |
//! | re-armed + 30 (armed, in time, counter 0): *horizon* | 20 commands, each followed by a horizon of 5 distinctive entries (5 N + 0.5 N·j), then silent for 20 | samples t + 1 … t + 5 (t: the first silent one) carry ON_HORIZON and the entries of the horizon of t − 1; SAFE_STOP exactly at t + 6 (the first period beyond the horizon: the horizon, not the budget, runs out), `u_applied` = 0 |
//! | 30 later: *budget* | the same with horizons of 16 (2 × budget) | SAFE_STOP exactly at t + budget + 1 (the budget, not the horizon, runs out) |
//! | 30 later: *leaky counter* | 80 samples with one miss in four (+3 −3: nets 0), then one miss in two | one in four: no SAFE_STOP; one in two: SAFE_STOP where the counter (+3 per miss, −1 per fresh command, limit 32) first exceeds its limit, +2 samples at most, `u_applied` = 0 |
//! | after the last phase + 100 | sends STOP | FINISHED announced, exit code 0 within 3 s, `plant.json` with the rejections by reason |
//!
//! While not in a fault phase the test controller follows the contract itself: after an
//! unexpected safe stop (a loaded machine) it re-arms like the stack's controller, and the
//! echo check follows the status bits (a sample with DEADLINE_MISSED holds the previous
//! input, one with ON_HORIZON carries the entry of the newest horizon sent for its period,
//! one with SAFE_STOP carries 0). The leaky counter is followed from the status bits the
//! plant publishes (`supervision::CounterModel`): a phase starts only with it at 0, and a
//! miss that a loaded machine caused moves the expected trip with it.
//!
//! `u_applied` is compared within `--u-tolerance` (N): 0 would do for plant-sim; a drive
//! applies its force quantised (per-mille of rated), so a bridge reports the quantised
//! value: the tolerance is half a quantum (0.02 N with the default units of drive-bridge).

use play::{Link, Play};
use serde::Serialize;
use smiarc_contract::messages::{ProcessState, ProcessStatus, Role};
use smiarc_contract::{ExitCode, Scenario};
use smiarc_ipc::clock::{nap, now_ns};
use smiarc_ipc::launch::{self, ContractArgs, Controls, Output};
use smiarc_ipc::plant_side::PlantReport;
use smiarc_ipc::ports::{publisher, recv, subscriber, StackPorts, Sub};
use smiarc_ipc::{rt, Domain, IpcError};
use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::Duration;

mod basic;
mod play;
mod supervision;
pub use supervision::BUDGET;

/// How to run the suite.
#[derive(Debug, Clone)]
pub struct ConformanceOptions {
    /// The plant-side command line (words separated by spaces).
    pub plant: String,
    pub prefix: String,
    /// Tolerance of the `u_applied` echo, N.
    pub u_tolerance: f64,
    /// Controller core (default: the last one).
    pub core: Option<usize>,
    pub peer_timeout: f64,
}

/// One row of the table.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    pub name: String,
    pub pass: bool,
    pub detail: String,
}

/// The suite's result.
#[derive(Debug, Clone, Serialize)]
pub struct ConformanceReport {
    pub plant: String,
    pub scenario: String,
    pub rate_hz: f64,
    pub out: String,
    pub checks: Vec<Check>,
    pub passed: bool,
    pub samples: u64,
    pub mean_period_s: f64,
    /// Publication time − t_k, ns.
    pub lateness_p50_ns: u64,
    pub lateness_p99_ns: u64,
    pub lateness_max_ns: u64,
    /// Receipt − publication of a sample, ns, the largest: how long the host held the
    /// suite itself up. Beyond a few periods, the rows that time the plant's answer to the
    /// suite's own commands (re-arm, DEADLINE_MISSED, the horizon phases) measured the
    /// host, not the plant: the table says so.
    pub held_up_max_ns: u64,
    pub plant_exit_code: Option<i32>,
    /// Samples with DRIVE_ENABLED / DRIVE_FAULT (information: a drive bridge sets them).
    pub samples_drive_enabled: u64,
    pub samples_drive_fault: u64,
    /// The echo row's counts: armed samples whose u_applied was the command the contract
    /// says was applied, and samples (armed or not) whose was not, those answering the
    /// suite's bad commands left out. Both 0 when the plant never came up: read them
    /// together.
    pub echo_checked: u64,
    pub echo_mismatches: u64,
}

impl ConformanceReport {
    pub fn table(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "conformance of `{}` ({} at {} Hz), run folder {}",
            self.plant, self.scenario, self.rate_hz, self.out
        );
        let w = self.checks.iter().map(|c| c.name.chars().count()).max().unwrap_or(0);
        for c in &self.checks {
            let _ = writeln!(s, "  {}  {:<w$}  {}", if c.pass { "PASS" } else { "FAIL" }, c.name, c.detail);
        }
        let n = self.checks.iter().filter(|c| !c.pass).count();
        let _ = writeln!(
            s,
            "{}: {} of {} checks passed",
            if self.passed { "CONFORMS" } else { "DOES NOT CONFORM" },
            self.checks.len() - n,
            self.checks.len()
        );
        let period_ns = 1e9 / self.rate_hz;
        if !self.passed && self.held_up() {
            let _ = writeln!(
                s,
                "  note: the host held this suite up for {:.1} ms ({:.0} periods): rows that time the plant's answer to its commands measured the host; run it again",
                self.held_up_max_ns as f64 / 1e6,
                self.held_up_max_ns as f64 / period_ns
            );
        }
        s
    }

    /// Whether the host held the suite up for more than [`HELD_UP_PERIODS`].
    pub fn held_up(&self) -> bool {
        self.held_up_max_ns as f64 > HELD_UP_PERIODS * 1e9 / self.rate_hz
    }
}

struct Rows(Vec<Check>);
impl Rows {
    fn add(&mut self, name: &str, pass: bool, detail: impl Into<String>) {
        self.0.push(Check { name: name.into(), pass, detail: detail.into() });
    }
}

/// Removes the prefix's iceoryx2 leftovers (dead nodes, then the management segment and
/// the root folder once no node lives) when dropped.
struct PrefixCleanup(String);
impl Drop for PrefixCleanup {
    fn drop(&mut self) {
        let _ = smiarc_ipc::domain::remove_leftovers(&self.0);
    }
}

// phases, in samples (the silent phase starts at the first armed sample from STOP_FROM
// on, whose predecessor was answered in time: a safe stop that a loaded machine caused is
// not taken for the plant's answer to the silence)
const BAD_AT: u64 = 300;
const STOP_FROM: u64 = 600;
const SILENT: u64 = 20;
const NO_ARM: u64 = 50;
const END_AT: u64 = 1000;
const END_LIMIT: u64 = 2000;
/// A suite held up for longer than this many periods ([`ConformanceReport::held_up_max_ns`])
/// cannot time the plant's answers (the supervision budget is 10 periods).
pub const HELD_UP_PERIODS: f64 = 10.0;

fn u_test(k: u64) -> f64 {
    (2.0 * (2.0 * std::f64::consts::PI * k as f64 / 250.0).sin() * 1000.0).round() / 1000.0
}

/// Runs the suite. `sc` is the scenario the plant gets (its duration must cover `END_AT`
/// samples: [`prepare_scenario`] makes sure).
pub fn run(sc: &Scenario, opts: &ConformanceOptions, dir: &Path) -> Result<ConformanceReport, crate::Error> {
    let (program, words) = crate::plant_cmd::resolve(&opts.plant, "--plant")?;
    let run_id = smiarc_ipc::args::fresh_run_id();
    let scenario = dir.join(crate::run_dir::files::SCENARIO);
    let text = toml::to_string(sc)?;
    std::fs::write(&scenario, text).map_err(crate::Error::io(format!("cannot write {}", scenario.display())))?;

    // declared before the domain and the plant: dropped after both, on every exit path
    smiarc_contract::services::check_prefix(&opts.prefix).map_err(IpcError::from)?;
    let _one_launcher = smiarc_ipc::prefix_lock::PrefixLock::acquire(&opts.prefix)
        .map_err(|lock| crate::Error::PrefixTaken(IpcError::PrefixLocked { prefix: opts.prefix.clone(), lock }))?;
    let _leftovers = PrefixCleanup(opts.prefix.clone());
    let domain = Domain::open(&opts.prefix, "conformance")?;
    let ports = StackPorts::open(&domain, sc)?;
    let samples = subscriber(&ports.sample, ports.sizing.stream)?;
    let status = subscriber(&ports.status, ports.sizing.status)?;
    let commands = publisher(&ports.command)?;
    let horizons = publisher(&ports.horizon)?;
    let mut controls = Controls::new(publisher(&ports.control)?, run_id);

    let contract = ContractArgs {
        prefix: opts.prefix.clone(),
        run_id,
        scenario,
        mode: smiarc_ipc::Mode::Realtime,
        out: dir.to_path_buf(),
        peer_timeout: opts.peer_timeout,
    };
    let log = dir.join(crate::run_dir::files::log(Role::Plant));
    let mut plant = PlantChild(launch::spawn(&program, &contract.to_args_after(&words), Output::Log(&log))?);
    let mut seen = PlantStates::new(&status, run_id);
    let mut rows = Rows(vec![]);
    if let Err(code) = ready_row(&mut rows, &mut seen, &mut plant.0, &log, opts.peer_timeout) {
        return Ok(report(sc, opts, dir, rows, &Stats::default(), code));
    }
    if let Some(c) = opts.core.or_else(rt::last_core) {
        rt::restrict_to_cores(&[c]);
    }
    let t0 = now_ns() + 20_000_000;
    controls.start(t0)?;
    // SCHED_FIFO where permitted: a loaded machine does not delay the answers
    if rt::realtime(70) {
        rt::set_timer_slack_ns(1);
    }
    let mut play = Play::new(sc, opts, run_id, t0);
    play.run(&Link { samples: &samples, commands: &commands, horizons: &horizons }, &mut plant.0);

    controls.stop();
    let t_stop = now_ns();
    let code = launch::reap_one(&mut plant.0, Duration::from_secs(3));
    seen.poll();
    let stop_s = (now_ns() - t_stop) as f64 / 1e9;
    play.stats.finish(&play.stamps, sc.rates.control_period_s);
    play.stats.echo = play.echo.counts();
    stream_rows(&mut rows, sc, &play, seen.running);
    phase_rows(&mut rows, sc, opts, &play);
    shutdown_row(&mut rows, code, stop_s, seen.finished);
    plant_report_row(&mut rows, dir);
    drop((samples, status, commands, horizons, controls, ports));
    drop(domain);
    let _ = smiarc_ipc::domain::remove_leftovers(&opts.prefix);
    Ok(report(sc, opts, dir, rows, &play.stats, code))
}

/// The plant's announced states (READY, RUNNING, FINISHED) for this run.
struct PlantStates<'a> {
    status: &'a Sub<ProcessStatus>,
    run_id: u64,
    ready: bool,
    running: bool,
    finished: bool,
}

impl<'a> PlantStates<'a> {
    fn new(status: &'a Sub<ProcessStatus>, run_id: u64) -> Self {
        PlantStates { status, run_id, ready: false, running: false, finished: false }
    }

    fn poll(&mut self) {
        while let Ok(Some(st)) = recv::<ProcessStatus>(self.status) {
            if st.header.run_id != self.run_id || st.role() != Ok(Role::Plant) {
                continue;
            }
            match st.state() {
                Ok(ProcessState::Ready) => self.ready = true,
                Ok(ProcessState::Running) => self.running = true,
                Ok(ProcessState::Finished) => self.finished = true,
                _ => {}
            }
        }
    }
}

/// The plant process (killed on drop if still running).
struct PlantChild(Child);

impl Drop for PlantChild {
    fn drop(&mut self) {
        if matches!(self.0.try_wait(), Ok(None)) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// Row "READY handshake": READY within the peer timeout. `Err(exit code)` ends the suite
/// (the plant exited or never became ready).
fn ready_row(
    rows: &mut Rows,
    seen: &mut PlantStates,
    plant: &mut Child,
    log: &Path,
    timeout_s: f64,
) -> Result<(), Option<i32>> {
    let t_ready0 = now_ns();
    let until = t_ready0 + (timeout_s * 1e9) as u64;
    while !seen.ready && now_ns() < until {
        seen.poll();
        if let Ok(Some(st)) = plant.try_wait() {
            let detail = format!("the plant exited during start-up ({st}); see {}", log.display());
            rows.add("READY handshake", false, detail);
            return Err(st.code());
        }
        nap(1_000_000);
    }
    let ready_s = (now_ns() - t_ready0) as f64 / 1e9;
    let detail =
        if seen.ready { format!("READY after {ready_s:.3} s") } else { format!("no READY within {timeout_s} s") };
    rows.add("READY handshake", seen.ready, detail);
    if seen.ready {
        Ok(())
    } else {
        Err(None)
    }
}

/// Rows of the sample stream: RUNNING announced, the declared rate, consecutive k and
/// t = k·h, increasing seq.
fn stream_rows(rows: &mut Rows, sc: &Scenario, play: &Play, running: bool) {
    rows.add("RUNNING after START", running, if running { "announced" } else { "never announced RUNNING" });
    let h = sc.rates.control_period_s;
    let st = &play.stats;
    let h_ns = (h * 1e9).round() as u64;
    let rate_ok = st.samples >= END_AT && (st.mean_period - h).abs() <= 0.01 * h && st.p50 <= h_ns / 2;
    let detail = format!(
        "{} samples, mean period {:.6} s (h = {h}), publication − t_k p50 {} µs p99 {} µs",
        st.samples,
        st.mean_period,
        st.p50 / 1000,
        st.p99 / 1000
    );
    rows.add("samples at the declared rate", rate_ok, detail);
    play.sequence.k_row(rows, st.samples);
    play.sequence.seq_row(rows);
}

/// Rows of the phases: the echo, the bad commands, the hold phase, the supervision's.
fn phase_rows(rows: &mut Rows, sc: &Scenario, opts: &ConformanceOptions, play: &Play) {
    play.echo.echo_row(rows, opts.u_tolerance);
    play.echo.bad_row(rows);
    play.hold.missed_row(rows);
    play.hold.safe_stop_row(rows, sc.supervision.budget_periods(sc.rates.control_period_s));
    play.hold.no_rearm_row(rows);
    play.hold.rearm_row(rows);
    play.sup.rows(rows, opts.u_tolerance);
}

/// Row "clean shutdown on STOP": exit code 0 within 3 s (`code`: `None` when it had to be
/// killed), FINISHED announced.
fn shutdown_row(rows: &mut Rows, code: Option<i32>, stop_s: f64, finished: bool) {
    let exited = code.is_some();
    // the contract's name of the status (docs/plant-contract.md, "Exit codes"), if it is one
    let named = match code.and_then(ExitCode::from_code) {
        Some(c) => format!(" ({c:?})"),
        None => String::new(),
    };
    let detail = format!(
        "{} after {stop_s:.2} s, exit code {code:?}{named}, FINISHED {}",
        if exited { "exited" } else { "no exit code (killed after 3 s, or ended by a signal)" },
        if finished { "announced" } else { "not announced" }
    );
    rows.add("clean shutdown on STOP", code.and_then(ExitCode::from_code) == Some(ExitCode::Ok) && finished, detail);
}

/// Row "plant.json reports rejections and safe stops": every bad command's reason, at
/// least one safe stop and one re-arm.
fn plant_report_row(rows: &mut Rows, dir: &Path) {
    let rep: Option<PlantReport> = crate::run_dir::files::read_report(dir, Role::Plant);
    let (ok, detail) = match &rep {
        None => (false, "no plant.json".to_string()),
        Some(r) => {
            let need = ["non_finite", "foreign_run", "old_seq", "absurd_magnitude"];
            let by = &r.invalid_by_reason;
            let missing: Vec<&str> = need.iter().copied().filter(|k| by.get(*k).copied().unwrap_or(0) == 0).collect();
            let (ss, ra) = (r.safe_stop.safe_stops, r.safe_stop.rearms);
            let note = if missing.is_empty() { String::new() } else { format!(" (missing: {})", missing.join(", ")) };
            let by = serde_json::to_string(by).unwrap_or_default();
            (
                missing.is_empty() && ss >= 1 && ra >= 1,
                format!("invalid_by_reason {by}{note}, safe_stops {ss}, rearms {ra}"),
            )
        }
    };
    rows.add("plant.json reports rejections and safe stops", ok, detail);
}

#[derive(Default)]
struct Stats {
    samples: u64,
    drive_enabled: u64,
    drive_fault: u64,
    /// The echo's (checked, mismatches), from [`basic::Echo::counts`].
    echo: (u64, u64),
    lateness: Vec<u64>,
    held_up_max: u64,
    mean_period: f64,
    p50: u64,
    p99: u64,
    max: u64,
}

impl Stats {
    fn finish(&mut self, stamps: &[u64], h: f64) {
        if stamps.len() >= 2 {
            self.mean_period = (stamps[stamps.len() - 1] - stamps[0]) as f64 / 1e9 / (stamps.len() - 1) as f64;
        } else {
            self.mean_period = 0.0;
        }
        if h <= 0.0 {
            self.mean_period = 0.0;
        }
        let mut l = self.lateness.clone();
        l.sort_unstable();
        if !l.is_empty() {
            self.p50 = l[l.len() / 2];
            self.p99 = l[(l.len() * 99 / 100).min(l.len() - 1)];
            self.max = l[l.len() - 1];
        }
    }
}

fn report(
    sc: &Scenario,
    opts: &ConformanceOptions,
    dir: &Path,
    rows: Rows,
    st: &Stats,
    code: Option<i32>,
) -> ConformanceReport {
    let passed = rows.0.iter().all(|c| c.pass);
    ConformanceReport {
        plant: opts.plant.clone(),
        scenario: sc.name.clone(),
        rate_hz: 1.0 / sc.rates.control_period_s,
        out: dir.display().to_string(),
        checks: rows.0,
        passed,
        samples: st.samples,
        mean_period_s: st.mean_period,
        lateness_p50_ns: st.p50,
        lateness_p99_ns: st.p99,
        lateness_max_ns: st.max,
        held_up_max_ns: st.held_up_max,
        plant_exit_code: code,
        samples_drive_enabled: st.drive_enabled,
        samples_drive_fault: st.drive_fault,
        echo_checked: st.echo.0,
        echo_mismatches: st.echo.1,
    }
}

/// The scenario for the suite: its duration covers the phases (and a margin), so the
/// plant does not end before STOP; the supervision is the suite's (`[supervision]`: a
/// budget of [`BUDGET`] periods, the counter's limit [`supervision::LIMIT`] (4 × that), +3
/// per miss, −1 per fresh command), so the checks know what to expect.
pub fn prepare_scenario(sc: &mut Scenario) {
    let h = sc.rates.control_period_s;
    let need = (END_LIMIT + 2000) as f64 * h;
    if sc.duration_s < need {
        sc.duration_s = need;
    }
    let sv = &mut sc.supervision;
    sv.budget_s = BUDGET as f64 * h;
    sv.miss_increment = supervision::INC;
    sv.miss_decrement = supervision::DEC;
    sv.miss_limit = supervision::LIMIT;
}

/// A run folder for the suite.
pub fn out_dir(out: Option<&Path>) -> std::io::Result<PathBuf> {
    let d = match out {
        Some(p) => p.to_path_buf(),
        None => {
            PathBuf::from("runs").join(format!("{}-conformance-{}", crate::run_dir::utc_stamp(), std::process::id()))
        }
    };
    std::fs::create_dir_all(&d)?;
    Ok(d)
}
