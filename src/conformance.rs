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

use serde::Serialize;
use smiarc_contract::messages::{
    command_status, control_command, process_state, role, sample_status, Command, Header, PlantSample, ProcessStatus,
    RunControl,
};
use smiarc_contract::Scenario;
use smiarc_ipc::clock::{nap, now_ns};
use smiarc_ipc::ports::{publisher, recv, send, subscriber, StackPorts};
use smiarc_ipc::{rt, Domain};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};

mod supervision;
pub use supervision::BUDGET;
use supervision::{Obs, SupervisionPhases};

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
    pub plant_exit_code: Option<i32>,
    /// Samples with DRIVE_ENABLED / DRIVE_FAULT (information: a drive bridge sets them).
    pub samples_drive_enabled: u64,
    pub samples_drive_fault: u64,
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
        s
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

struct Kid(Option<Child>);
impl Drop for Kid {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            if matches!(c.try_wait(), Ok(None)) {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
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

fn u_test(k: u64) -> f64 {
    (2.0 * (2.0 * std::f64::consts::PI * k as f64 / 250.0).sin() * 1000.0).round() / 1000.0
}

/// Runs the suite. `sc` is the scenario the plant gets (its duration must cover `END_AT`
/// samples: [`prepare_scenario`] makes sure).
pub fn run(sc: &Scenario, opts: &ConformanceOptions, dir: &Path) -> Result<ConformanceReport, String> {
    let (program, words) = crate::plant_cmd::resolve(&opts.plant, "--plant")?;
    let run_id = smiarc_ipc::args::fresh_run_id();
    let scenario_file = dir.join("scenario.toml");
    std::fs::write(&scenario_file, toml::to_string(sc).map_err(|e| e.to_string())?)
        .map_err(|e| format!("cannot write {}: {e}", scenario_file.display()))?;
    let h = sc.rates.control_period_s;
    let h_ns = (h * 1e9).round() as u64;
    let u_max = sc.controller.u_max;

    // declared before the domain and the plant: dropped after both, on every exit path
    let _one_launcher = smiarc_ipc::prefix_lock::PrefixLock::acquire(&opts.prefix)
        .map_err(|e| format!("prefix `{}` is {e}: pass --prefix NAME", opts.prefix))?;
    let _leftovers = PrefixCleanup(opts.prefix.clone());
    let domain = Domain::open(&opts.prefix, "conformance")?;
    let ports = StackPorts::open(&domain, sc)?;
    let sample_sub = subscriber(&ports.sample, ports.sizing.stream)?;
    let status_sub = subscriber(&ports.status, ports.sizing.status)?;
    let cmd_pub = publisher(&ports.command)?;
    let hz_pub = publisher(&ports.horizon)?;
    let control_pub = publisher(&ports.control)?;

    let (mut kid, log) = spawn_plant(opts, &program, &words, run_id, &scenario_file, dir)?;
    let ctl_core = opts.core.or_else(rt::last_core);

    let mut rows = Rows(vec![]);
    // ---- READY
    let until = now_ns() + (opts.peer_timeout * 1e9) as u64;
    let mut ready = false;
    let mut running = false;
    let mut finished = false;
    let poll_status = |ready: &mut bool, running: &mut bool, finished: &mut bool| {
        while let Ok(Some(st)) = recv::<ProcessStatus>(&status_sub) {
            if st.header.run_id != run_id || st.role != role::PLANT {
                continue;
            }
            match st.state {
                process_state::READY => *ready = true,
                process_state::RUNNING => *running = true,
                process_state::FINISHED => *finished = true,
                _ => {}
            }
        }
    };
    let t_ready0 = now_ns();
    while !ready && now_ns() < until {
        poll_status(&mut ready, &mut running, &mut finished);
        if let Some(c) = kid.0.as_mut() {
            if let Ok(Some(st)) = c.try_wait() {
                rows.add(
                    "READY handshake",
                    false,
                    format!("the plant exited during start-up ({st}); see {}", log.display()),
                );
                return Ok(report(sc, opts, dir, rows, &Stats::default(), st.code()));
            }
        }
        nap(1_000_000);
    }
    let ready_s = (now_ns() - t_ready0) as f64 / 1e9;
    rows.add(
        "READY handshake",
        ready,
        if ready { format!("READY after {ready_s:.3} s") } else { format!("no READY within {} s", opts.peer_timeout) },
    );
    if !ready {
        return Ok(report(sc, opts, dir, rows, &Stats::default(), None));
    }
    if let Some(c) = ctl_core {
        rt::restrict_to_cores(&[c]);
    }
    let mut ctl_seq = smiarc_ipc::clock::seq_base();
    let t0 = now_ns() + 20_000_000;
    send(
        &control_pub,
        RunControl {
            header: Header { seq: ctl_seq, stamp_ns: now_ns(), run_id },
            command: control_command::START,
            _reserved: 0,
            arg: t0,
        },
    )
    .ok_or("cannot send START")?;

    // ---- the test controller
    let mut st = Stats::default();
    let seq0 = smiarc_ipc::clock::seq_base();
    let mut seq = seq0;
    let mut last_k: Option<u64> = None;
    let mut last_seq = 0u64;
    let mut sent: Vec<Option<f64>> = vec![None; (END_LIMIT + 10) as usize];
    let mut prev_applied = 0.0;
    let mut fresh_while_stopped = 0u32;
    let mut k_ok = true;
    let mut k_detail = String::new();
    let mut seq_ok = true;
    let mut echo_checked = 0u64;
    let mut echo_bad: Vec<String> = vec![];
    let mut bad_applied: Vec<String> = vec![];
    let mut bad_checked = 0;
    let mut missed_seen = false;
    let mut safe_at: Option<u64> = None;
    let mut safe_u_bad = false;
    let mut self_rearm: Option<u64> = None;
    let mut rearm_at: Option<u64> = None;
    let mut bad_values: Vec<(u64, f64)> = vec![];
    let mut t_samples: Vec<u64> = vec![];
    let mut stop_at: u64 = u64::MAX;
    let mut resume_at: u64 = u64::MAX;
    let mut arm_at: u64 = u64::MAX;
    let mut sup = SupervisionPhases::new();
    let deadline = now_ns() + ((END_LIMIT as f64 * h + 10.0) * 1e9) as u64;
    // paced: sleep until shortly before the next sample is due, then spin (with SCHED_FIFO
    // where permitted: a loaded machine does not delay the answers)
    if smiarc_ipc::rt::realtime(70) {
        rt::set_timer_slack_ns(1);
    }
    let mut next_k = 0u64;
    loop {
        smiarc_ipc::clock::sleep_until((t0 + next_k * h_ns).saturating_sub(150_000), 0);
        let now = now_ns();
        if now > deadline {
            break;
        }
        let s = match recv::<PlantSample>(&sample_sub) {
            Ok(Some(s)) => s,
            _ => {
                std::hint::spin_loop();
                if let Some(c) = kid.0.as_mut() {
                    if now.is_multiple_of(64) {
                        if let Ok(Some(_)) = c.try_wait() {
                            break;
                        }
                    }
                }
                continue;
            }
        };
        if s.header.run_id != run_id {
            continue;
        }
        let k = s.k;
        next_k = k + 1;
        // -- consecutive k, t = k·h, increasing seq
        if let Some(l) = last_k {
            if k != l + 1 && k_ok {
                k_ok = false;
                k_detail = format!("k = {k} after {l}");
            }
        }
        if (s.t - k as f64 * h).abs() > 1e-12 * (1.0 + s.t.abs()) && k_ok {
            k_ok = false;
            k_detail = format!("t = {} at k = {k} (k·h = {})", s.t, k as f64 * h);
        }
        if s.header.seq <= last_seq {
            seq_ok = false;
        }
        last_seq = s.header.seq;
        let consecutive = last_k.is_some_and(|l| k == l + 1);
        last_k = Some(k);
        st.samples += 1;
        t_samples.push(s.header.stamp_ns);
        st.lateness.push(s.header.stamp_ns.saturating_sub(t0 + k * h_ns));
        let safe = s.status & sample_status::SAFE_STOP != 0;
        let missed = s.status & sample_status::DEADLINE_MISSED != 0;
        let armed = s.status & sample_status::ARMED != 0;
        let on_horizon = s.status & sample_status::ON_HORIZON != 0;
        if s.status & sample_status::DRIVE_ENABLED != 0 {
            st.drive_enabled += 1;
        }
        if s.status & sample_status::DRIVE_FAULT != 0 {
            st.drive_fault += 1;
        }
        // -- what was applied over [t_{k−1}, t_k]
        if k >= 1 && consecutive {
            let expect = if safe {
                Some(0.0)
            } else if on_horizon {
                Some(sup.sent.for_period(k - 1).unwrap_or(f64::INFINITY))
            } else if missed {
                Some(prev_applied)
            } else {
                sent.get((k - 1) as usize).copied().flatten()
            };
            if let Some(e) = expect {
                let in_bad_phase = (BAD_AT..BAD_AT + 40).contains(&(k - 1));
                if (s.u_applied - e).abs() > opts.u_tolerance || !s.u_applied.is_finite() {
                    if in_bad_phase && bad_values.iter().any(|(bk, _)| *bk == k - 1) {
                        bad_applied.push(format!("k = {}: u_applied = {} (good command {e})", k, s.u_applied));
                    } else if echo_bad.len() < 5 {
                        echo_bad.push(format!("k = {k}: u_applied = {} expected {e}", s.u_applied));
                    } else {
                        echo_bad.push(String::new());
                    }
                } else if armed {
                    echo_checked += 1;
                }
                if bad_values.iter().any(|(bk, _)| *bk == k - 1) {
                    bad_checked += 1;
                }
            }
        }
        prev_applied = s.u_applied;
        // -- the fault phases
        sup.feed(&Obs { k, u: s.u_applied, safe, missed, armed, on_horizon }, arm_at.saturating_add(30));
        if stop_at == u64::MAX && k >= STOP_FROM && armed && !missed && !safe && sup.counter() == 0 {
            stop_at = k;
            resume_at = k + SILENT;
            arm_at = resume_at + NO_ARM;
        }
        if k >= stop_at {
            if missed {
                missed_seen = true;
            }
            if safe && safe_at.is_none() && k < resume_at {
                safe_at = Some(k);
                if s.u_applied != 0.0 {
                    safe_u_bad = true;
                }
            }
            if (resume_at + 1..=arm_at).contains(&k) && armed && self_rearm.is_none() {
                self_rearm = Some(k);
            }
            if (resume_at + 1..=arm_at).contains(&k) && s.u_applied != 0.0 {
                safe_u_bad = true;
            }
            if k > arm_at && armed && rearm_at.is_none() {
                rearm_at = Some(k);
            }
        }
        if k >= sup.end().map_or(END_LIMIT, |e| END_AT.max(e + 100)) || s.status & sample_status::FINAL != 0 {
            break;
        }
        // -- answer
        if (stop_at..resume_at).contains(&k) || sup.silent(k) {
            continue; // silent
        }
        let u = if (resume_at..arm_at).contains(&k) { 3.0 } else { u_test(k) };
        let mut status = 0;
        if safe {
            fresh_while_stopped += 1;
            // the contract's re-arm rule, except in the "no ARM_REQUEST" phase
            let may_arm = !(resume_at..arm_at).contains(&k);
            if may_arm && (k >= arm_at || fresh_while_stopped >= 3) {
                status |= command_status::ARM_REQUEST;
            }
        } else {
            fresh_while_stopped = 0;
        }
        let mk = |seq: u64, run: u64, u: f64, status: u32| Command {
            header: Header { seq, stamp_ns: now_ns(), run_id: run },
            sample_k: k,
            u,
            status,
            _reserved: 0,
        };
        if (BAD_AT..BAD_AT + 40).contains(&k) && (k - BAD_AT).is_multiple_of(10) {
            let bad = match (k - BAD_AT) / 10 {
                0 => mk(seq + 1, run_id, f64::NAN, 0),
                1 => mk(seq + 1, run_id ^ 0x5A5A, 5.5, 0),
                2 => mk(seq0 + 1, run_id, 6.5, 0), // the first command's seq: long accepted
                _ => mk(seq + 1, run_id, u_max * 1.5, 0),
            };
            bad_values.push((k, bad.u));
            let _ = send(&cmd_pub, bad);
            if (k - BAD_AT) / 10 == 0 || (k - BAD_AT) / 10 == 3 {
                seq += 1; // these were checked on value, not seq: the good one comes after
            }
        }
        seq += 1;
        let _ = send(&cmd_pub, mk(seq, run_id, u, status));
        if let Some(len) = sup.horizon(k) {
            let _ = send(&hz_pub, sup.sent.make(Header { seq, stamp_ns: now_ns(), run_id }, k, len));
        }
        if let Some(slot) = sent.get_mut(k as usize) {
            *slot = Some(u);
        }
    }

    // ---- STOP and shutdown
    ctl_seq += 1;
    let t_stop = now_ns();
    let _ = send(
        &control_pub,
        RunControl {
            header: Header { seq: ctl_seq, stamp_ns: now_ns(), run_id },
            command: control_command::STOP,
            _reserved: 0,
            arg: 0,
        },
    );
    let mut code: Option<i32> = None;
    let mut exited = false;
    while now_ns() - t_stop < 3_000_000_000 {
        poll_status(&mut ready, &mut running, &mut finished);
        if let Some(c) = kid.0.as_mut() {
            if let Ok(Some(s)) = c.try_wait() {
                code = s.code();
                exited = true;
                break;
            }
        }
        nap(2_000_000);
    }
    poll_status(&mut ready, &mut running, &mut finished);
    let stop_s = (now_ns() - t_stop) as f64 / 1e9;
    drop(kid);
    // ---- rows
    rows.add("RUNNING after START", running, if running { "announced" } else { "never announced RUNNING" });
    st.finish(&t_samples, h);
    let rate_ok = st.samples >= END_AT && (st.mean_period - h).abs() <= 0.01 * h && st.p50 <= h_ns / 2;
    rows.add(
        "samples at the declared rate",
        rate_ok,
        format!(
            "{} samples, mean period {:.6} s (h = {h}), publication − t_k p50 {} µs p99 {} µs",
            st.samples,
            st.mean_period,
            st.p50 / 1000,
            st.p99 / 1000
        ),
    );
    rows.add(
        "consecutive k, t = k·h",
        k_ok && st.samples > 0,
        if k_ok { format!("k = 0 … {}", last_k.unwrap_or(0)) } else { k_detail },
    );
    rows.add("strictly increasing seq", seq_ok, if seq_ok { "yes" } else { "a seq did not increase" });
    let n_bad_echo = echo_bad.len();
    rows.add(
        "u_applied echoes the command applied",
        n_bad_echo == 0 && echo_checked > 100,
        if n_bad_echo == 0 {
            format!("{echo_checked} samples checked (tolerance {} N)", opts.u_tolerance)
        } else {
            format!(
                "{n_bad_echo} mismatches: {}",
                echo_bad.iter().filter(|e| !e.is_empty()).cloned().collect::<Vec<_>>().join("; ")
            )
        },
    );
    rows.add(
        "bad commands (NaN, foreign run, old seq, |u| > u_max) not applied",
        bad_applied.is_empty() && bad_checked == 4,
        if bad_applied.is_empty() { format!("{bad_checked} of 4 checked") } else { bad_applied.join("; ") },
    );
    rows.add(
        "DEADLINE_MISSED on a missed command",
        missed_seen,
        if missed_seen { "reported" } else { "no sample carried DEADLINE_MISSED" },
    );
    let limit = stop_at.saturating_add(sc.supervision.budget_periods(h) + 1);
    let safe_ok = stop_at != u64::MAX && safe_at == Some(limit) && !safe_u_bad;
    rows.add(
        "SAFE_STOP after the budget (hold only), u_applied = 0",
        safe_ok,
        match safe_at {
            Some(k) => format!(
                "SAFE_STOP at k = {k} (silent from {stop_at}, held for the budget: expected k = {limit}){}",
                if safe_u_bad { "; but u_applied ≠ 0 while safe-stopped" } else { "" }
            ),
            None if stop_at == u64::MAX => "the plant was never armed from k = 600 on: the phase did not start".into(),
            None => format!("no SAFE_STOP after {SILENT} unanswered samples (from k = {stop_at})"),
        },
    );
    rows.add(
        "no re-arm without ARM_REQUEST",
        self_rearm.is_none() && safe_at.is_some(),
        match self_rearm {
            Some(k) if safe_at.is_none() => format!("never safe-stopped (ARMED at k = {k} throughout)"),
            Some(k) => format!("ARMED again at k = {k} without ARM_REQUEST"),
            None => format!("stayed safe-stopped for {NO_ARM} answered samples"),
        },
    );
    rows.add(
        "re-arm on ARM_REQUEST",
        rearm_at.is_some_and(|k| k <= arm_at + 10),
        match rearm_at {
            Some(k) => format!("ARMED at k = {k} (ARM_REQUEST from {arm_at})"),
            None => "never re-armed".into(),
        },
    );
    sup.rows(&mut rows, opts.u_tolerance);
    rows.add(
        "clean shutdown on STOP",
        exited && code == Some(0) && finished,
        format!(
            "{} after {stop_s:.2} s, exit code {code:?}, FINISHED {}",
            if exited { "exited" } else { "still running" },
            if finished { "announced" } else { "not announced" }
        ),
    );
    let rep = smiarc_ipc::report::read_report(dir, "plant");
    let (rep_ok, rep_detail) = match &rep {
        None => (false, "no plant.json".to_string()),
        Some(v) => {
            let by = &v["invalid_by_reason"];
            let need = ["non_finite", "foreign_run", "old_seq", "absurd_magnitude"];
            let missing: Vec<&str> = need.iter().copied().filter(|r| by[*r].as_u64().unwrap_or(0) == 0).collect();
            let ss = v["safe_stops"].as_u64().unwrap_or(0);
            let ra = v["rearms"].as_u64().unwrap_or(0);
            (
                missing.is_empty() && ss >= 1 && ra >= 1,
                format!(
                    "invalid_by_reason {}{}, safe_stops {ss}, rearms {ra}",
                    by,
                    if missing.is_empty() { String::new() } else { format!(" (missing: {})", missing.join(", ")) }
                ),
            )
        }
    };
    rows.add("plant.json reports rejections and safe stops", rep_ok, rep_detail);
    drop((sample_sub, status_sub, cmd_pub, hz_pub, control_pub, ports));
    drop(domain);
    let _ = smiarc_ipc::domain::remove_leftovers(&opts.prefix);
    Ok(report(sc, opts, dir, rows, &st, code))
}

/// Starts the plant with the contract's arguments, its output into `plant.log`.
fn spawn_plant(
    opts: &ConformanceOptions,
    program: &Path,
    words: &[String],
    run_id: u64,
    scenario_file: &Path,
    dir: &Path,
) -> Result<(Kid, PathBuf), String> {
    let log = dir.join("plant.log");
    let f = std::fs::File::create(&log).map_err(|e| e.to_string())?;
    let f2 = f.try_clone().map_err(|e| e.to_string())?;
    let mut cmd = std::process::Command::new(program);
    cmd.args(words)
        .args([
            "--prefix",
            &opts.prefix,
            "--run-id",
            &run_id.to_string(),
            "--scenario",
            &scenario_file.display().to_string(),
            "--mode",
            "realtime",
            "--out",
            &dir.display().to_string(),
            "--peer-timeout",
            &opts.peer_timeout.to_string(),
        ])
        .stdin(Stdio::null())
        .stdout(f)
        .stderr(f2);
    // SAFETY: prctl is async-signal-safe (between fork and exec).
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            Ok(())
        });
    }
    let kid = Kid(Some(cmd.spawn().map_err(|e| format!("cannot start `{}`: {e}", opts.plant))?));
    Ok((kid, log))
}

#[derive(Default)]
struct Stats {
    samples: u64,
    drive_enabled: u64,
    drive_fault: u64,
    lateness: Vec<u64>,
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
        plant_exit_code: code,
        samples_drive_enabled: st.drive_enabled,
        samples_drive_fault: st.drive_fault,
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
