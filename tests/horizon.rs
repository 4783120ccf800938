//! The command horizon and the plant side's supervision through the real processes: the
//! default real-time run (paper, 10 kHz) with the controller stalled by SIGSTOP/SIGCONT,
//! and with the identifier killed. See docs/faults.md ("Stalls").
//!
//! What is asserted holds on a loaded 2-core machine: the injected stalls are compared with
//! a run without them made in the same test, and the supervision's rules are checked on the
//! plant's own counters (every safe stop within the budget + 1 period, no open-loop stretch
//! longer than the budget).

mod common;
use common::*;
use std::time::{Duration, Instant};

fn kill(pids: &[i32], sig: i32) {
    for pid in pids {
        // SAFETY: plain kill(2).
        unsafe {
            libc::kill(*pid, sig);
        }
    }
}

/// Sleeps `d` (the last 2 ms spinning, so a stall is as long as asked).
fn precise_sleep(d: Duration) {
    let end = Instant::now() + d;
    if d > Duration::from_millis(2) {
        std::thread::sleep(d - Duration::from_millis(2));
    }
    while Instant::now() < end {
        std::hint::spin_loop();
    }
}

/// Makes the calling thread the stall injector: SCHED_FIFO 80 on the controller's core
/// (the last one). At the default scheduler its SIGCONT waits behind other tasks for tens
/// of ms, and a stall is longer than asked; while the controller is stopped its core is free.
fn realtime_injector() {
    // SAFETY: affinity and scheduler of the calling thread (pid 0).
    unsafe {
        let n = libc::sysconf(libc::_SC_NPROCESSORS_ONLN).max(1) as usize;
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(n - 1, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
        let param = libc::sched_param { sched_priority: 80 };
        if libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) != 0 {
            eprintln!("warning: SCHED_FIFO not permitted: stalls may be longer than asked");
        }
    }
}

/// Runs the default scenario (paper, 10 kHz) in real time for `secs`; with `stall`, the
/// controller is stopped for that long every 250 ms from 1 s into the run until 1 s
/// before its end. Returns the summary (`--json`) and the number of stalls injected.
fn run_with_stalls(tag: &str, secs: u64, stall: Option<Duration>) -> (serde_json::Value, u32) {
    let p = prefix(tag);
    let _r = Reaper(p.clone());
    let d = TempDir::new(tag);
    let out = d.join("run");
    let dur = secs.to_string();
    let child = spawn(&["run", "--duration", &dur, "--prefix", &p, "--out", out.to_str().unwrap(), "--json"]);
    let mut stalls = 0;
    if let Some(stall) = stall {
        assert!(wait_for_file(&out.join("run.mcap"), Duration::from_secs(30)), "the run did not start");
        let ctl = pids_of(&p, "controller");
        assert!(!ctl.is_empty(), "no controller process");
        std::thread::sleep(Duration::from_secs(1));
        let until = Instant::now() + Duration::from_secs(secs.saturating_sub(2));
        stalls = std::thread::spawn(move || {
            realtime_injector();
            let mut n = 0;
            while Instant::now() < until {
                kill(&ctl, libc::SIGSTOP);
                precise_sleep(stall);
                kill(&ctl, libc::SIGCONT);
                n += 1;
                std::thread::sleep(Duration::from_millis(250) - stall);
            }
            n
        })
        .join()
        .unwrap();
    }
    let o = wait_output(child, Duration::from_secs(secs * 3 + 60), &["run"]);
    assert!(o.status.success(), "{tag}: the run failed: {}", String::from_utf8_lossy(&o.stderr));
    (json(&o), stalls)
}

fn f(s: &serde_json::Value, k: &str) -> f64 {
    s[k].as_f64().unwrap_or_else(|| panic!("no {k} in {s}"))
}

fn n(s: &serde_json::Value, k: &str) -> u64 {
    s[k].as_u64().unwrap_or_else(|| panic!("no {k} in {s}"))
}

/// The supervision's rules, on the plant's counters: each safe stop within the budget + 1
/// period, no open-loop stretch longer than the budget or the horizon.
fn assert_supervision_rules(s: &serde_json::Value) {
    let budget = n(s, "supervision_budget_periods");
    for stop in s["periods_to_safe_stop"].as_array().unwrap() {
        assert!(stop.as_u64().unwrap() <= budget + 1, "a safe stop after {stop} missed periods (budget {budget})");
    }
    assert!(n(s, "longest_open_loop") <= budget.min(n(s, "horizon_periods")), "{s}");
}

#[test]
fn controller_stalls_shorter_than_the_horizon_cost_no_tracking() {
    let _g = spin_lock();
    let stall = Duration::from_millis(5);
    // a stall of 5 ms is 50 periods, within the 15 ms horizon: bridged by the horizon. A
    // host stall of its own on top of an injected one can outlast the horizon, in either
    // run of a pair: that pair measured the host (a supervision stop after a silence beyond
    // the budget, the plant's counters) and is spoiled; at most three pairs, and the claim
    // is never weakened
    let claim =
        "5 ms controller stalls on the horizon cost ≤ 1.5× the tracking of a run without them (tests/horizon.rs)";
    attempts(claim, 3, |attempt| {
        let (base, _) = run_with_stalls(&format!("hzb{attempt}"), 6, None);
        let (s, stalls) = run_with_stalls(&format!("hzs{attempt}"), 6, Some(stall));
        assert!(stalls >= 10, "only {stalls} stalls injected");
        assert_supervision_rules(&s);
        assert!(n(&s, "periods_on_horizon") >= 40 * stalls as u64, "the stalls were not run on the horizon: {s}");
        let (e, e0) = (f(&s, "max_abs_error_last2s"), f(&base, "max_abs_error_last2s"));
        eprintln!(
            "5 ms stalls ({stalls}): max |e| last 2 s {e:.3e} m, without stalls {e0:.3e} m ({:.2}×), {} safe stops (without stalls {})",
            e / e0,
            s["safe_stops"],
            base["safe_stops"]
        );
        for (run, r) in [("with the stalls", &s), ("without stalls", &base)] {
            if r["safe_stops"] != 0 {
                let why =
                    supervision_stall(r).unwrap_or_else(|| panic!("{run}: a safe stop no host stall explains: {r}"));
                return Attempt::Spoiled(format!("the run {run}: {why}"));
            }
        }
        assert!(
            e <= 1.5 * e0,
            "with 5 ms stalls and no safe stop, max |e| last 2 s {e:.3e} m > 1.5× the run without stalls ({e0:.3e} m)"
        );
        Attempt::Proven(())
    });
}

#[test]
fn controller_stalls_beyond_the_budget_safe_stop_and_re_arm() {
    let _g = spin_lock();
    // 20 ms: beyond the 15 ms budget. Each stall: the horizon, then the safe stop, then the
    // controller re-arms the plant by the handshake. Each stop costs ~1e-4 m; a host stall
    // on top of an injected one makes a longer silence (the plant's longest run of missed
    // commands, `max_consecutive_misses`, beyond 1.5× the injected stall) whose transient
    // is the host's: a run with one is reported and made again, at most 3 runs
    let stall = Duration::from_millis(20);
    let claim = "20 ms controller stalls safe-stop, re-arm and keep max |e| last 2 s < 5e-3 m (tests/horizon.rs)";
    attempts(claim, 3, |attempt| {
        let (s, stalls) = run_with_stalls(&format!("hzlong{attempt}"), 6, Some(stall));
        assert!(stalls >= 10, "only {stalls} stalls injected");
        assert_supervision_rules(&s);
        let stops = n(&s, "safe_stops");
        assert!(stops + 1 >= stalls as u64, "{stops} safe stops for {stalls} stalls beyond the budget: {s}");
        // every injected stall is seen as the budget (or the horizon) running out; the
        // host's own stalls may add miss-counter trips, and every safe stop has one of the
        // causes
        let exhausted = n(&s, "budget_exhaustions") + n(&s, "horizon_exhaustions");
        assert!(exhausted + 1 >= stalls as u64, "{exhausted} exhaustions for {stalls} stalls beyond the budget: {s}");
        assert_eq!(exhausted + n(&s, "counter_trips"), stops, "a safe stop without its cause: {s}");
        assert!(n(&s, "rearms") + 1 >= stops, "{} re-arms for {stops} safe stops", n(&s, "rearms"));
        assert!(f(&s, "max_abs_u") <= 20.0);
        let e = f(&s, "max_abs_error_last2s");
        let silence = n(&s, "max_consecutive_misses");
        let stall_periods = (stall.as_secs_f64() / f(&s, "control_period_s")).round() as u64;
        eprintln!(
            "20 ms stalls ({stalls}, run {attempt}): {stops} safe stops, max |e| last 2 s {e:.3e} m, longest silence {silence} periods"
        );
        if e >= 5e-3 && silence * 2 > 3 * stall_periods {
            return Attempt::Spoiled(format!(
                "a silence of {silence} periods (max_consecutive_misses) beyond 1.5× the injected {stall_periods}; max |e| last 2 s {e:.3e} m"
            ));
        }
        // bounded well inside the trajectory's 0.5 m amplitude
        assert!(e < 5e-3, "max |e| last 2 s = {e} m, longest silence {silence} periods (injected {stall_periods})");
        Attempt::Proven(())
    });
}

#[test]
fn losing_the_identifier_is_not_a_stop() {
    let _g = spin_lock();
    // a host stall longer than the budget safe-stops the plant whatever the identifier
    // does, and the transient that follows (its size set by the stall's length) is the
    // host's: such a run, or a baseline with one, is spoiled (the plant's counters say so),
    // at most three attempts, and the tracking claim is checked on a run without one
    let claim = "with the identifier killed, the run tracks as with a live one (tests/horizon.rs)";
    attempts(claim, 3, |attempt| {
        let s = match run_and_kill_identifier(&format!("hzid{attempt}")) {
            Ok(s) => s,
            Err(stale) => return Attempt::Spoiled(stale),
        };
        let e = f(&s, "max_abs_error_last2s");
        eprintln!(
            "run {attempt}, identifier killed at 3 s: max |e| last 2 s = {e:.3e} m, {} safe stops, {} late periods, {} samples lost",
            s["safe_stops"], s["late_periods"], s["samples_lost"]
        );
        if let Some(stall) = supervision_stall(&s) {
            return Attempt::Spoiled(stall);
        }
        assert_eq!(s["safe_stops"], 0, "a safe stop that no host stall explains: {s}");
        tracks_as_with_a_live_identifier(e, attempt)
    });
}

/// The default run (without --keep-going) with its identifier SIGKILLed at 3 s of the
/// run's own time; checks that the run went on and reported the loss, and returns its
/// summary. `Err` (the evidence): the identifier had ended on its own before, having taken
/// the plant for dead (its report's `plant_stale`: no sample for its `--stale-s`, 2 s, a
/// host stall that long); any other end of it fails the test.
fn run_and_kill_identifier(tag: &str) -> Result<serde_json::Value, String> {
    let p = prefix(tag);
    let _r = Reaper(p.clone());
    let d = TempDir::new(tag);
    let out = d.join("run");
    // the trace at 1 kHz: what a safe stop's recovery is judged on
    let mut child = spawn(&[
        "run",
        "--duration",
        "10",
        "--prefix",
        &p,
        "--out",
        out.to_str().unwrap(),
        "--json",
        "--csv",
        "--trace-every",
        "10",
    ]);
    // the launcher's health message says where the run is; a wall-clock wait from the
    // folder's first file would kill it at a varying point
    wait_until_run_time(&p, 3.0);
    let id = pids_of(&p, "identifier");
    if id.is_empty() {
        // it ended on its own before the kill: say how (its report and log, if any)
        let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap_or_else(|e| format!("({f}: {e})"));
        let rep: serde_json::Value = serde_json::from_str(&read("identifier.json")).unwrap_or_default();
        if rep["plant_stale"] == true {
            kill_if_running(&mut child);
            return Err(format!(
                "the identifier took the plant for dead before the kill (identifier.json plant_stale, {} SMI steps)",
                rep["smi_steps"]
            ));
        }
        panic!(
            "no identifier process at 3 s of the run\nidentifier.json: {}\nidentifier.log: {}",
            read("identifier.json"),
            read("identifier.log")
        );
    }
    kill(&id, libc::SIGKILL);
    let o = wait_output(child, Duration::from_secs(90), &["run"]);
    assert!(o.status.success(), "the run must go on and end normally: {}", String::from_utf8_lossy(&o.stderr));
    let s = json(&o);
    assert_eq!(s["status"], "ok");
    assert!(s["events"].to_string().contains("identifier lost"), "{}", s["events"]);
    assert!(n(&s, "identifier_lost_events") >= 1, "the controller did not notice: {s}");
    assert_eq!(s["theta_inside_bounds_always"], true);
    if s["safe_stops"] != 0 {
        // a safe stop's transient is set by the host's stall (u = 0 for as long as it
        // lasts beyond the budget: 0.9 m after 150 ms on the 2 Hz trajectory); the run must
        // still recover, to within 1e-2 m from 1 s after the last stop (a stop too close to
        // the end to judge that spoils the attempt)
        if let Attempt::Spoiled(why) = tracks_or_recovers(&s, &out.join("trace.csv"), 1e-2) {
            return Err(why);
        }
    }
    Ok(s)
}

/// Held bounds track as well as live ones: on a healthy host within 1e-5 m (the live
/// identifier's run gives ~5e-6 m); a noisy host (late periods) costs tracking with a live
/// identifier too, so a larger error is compared with the same run without the kill, made
/// now. A baseline with a safe stop would make any error pass: it spoils the attempt.
fn tracks_as_with_a_live_identifier(e: f64, attempt: u32) -> Attempt<()> {
    if e <= 1e-5 {
        return Attempt::Proven(());
    }
    let base = run_10s_baseline(attempt);
    let e0 = f(&base, "max_abs_error_last2s");
    eprintln!(
        "baseline {attempt} without the kill: {e0:.3e} m, {} late periods, {} safe stops",
        base["late_periods"], base["safe_stops"]
    );
    if base["safe_stops"] != 0 {
        let why = supervision_stall(&base)
            .unwrap_or_else(|| panic!("the baseline: a safe stop no host stall explains: {base}"));
        return Attempt::Spoiled(format!("the baseline without the kill: {why}"));
    }
    assert!(e <= 1.5 * e0.max(1e-5 / 1.5), "max |e| last 2 s = {e}, the same run without the kill {e0}");
    Attempt::Proven(())
}

/// The run of [`losing_the_identifier_is_not_a_stop`] with its identifier alive.
fn run_10s_baseline(attempt: u32) -> serde_json::Value {
    let tag = format!("hzid_base{attempt}");
    let p = prefix(&tag);
    let _r = Reaper(p.clone());
    let d = TempDir::new(&tag);
    let out = d.join("run");
    let o = run(
        &["run", "--duration", "10", "--prefix", &p, "--out", out.to_str().unwrap(), "--json"],
        Duration::from_secs(90),
    );
    assert!(o.status.success(), "the baseline run failed: {}", String::from_utf8_lossy(&o.stderr));
    json(&o)
}
