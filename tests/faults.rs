//! Faults through the real processes: a process dies, lags or lies, and the loop stays
//! safe and loses nothing it does not report. Each test has its own prefix, bounded waits,
//! and kills what it started. See docs/faults.md.

mod common;
use common::*;
use std::path::Path;
use std::process::Child;
use std::time::Duration;

fn signal(pids: &[i32], sig: i32) {
    assert!(!pids.is_empty(), "nothing to signal");
    for pid in pids {
        // SAFETY: plain kill(2).
        unsafe {
            libc::kill(*pid, sig);
        }
    }
}

/// Starts a process of the stack by hand, as an operator restarting it would.
fn start_role(sub: &str, prefix: &str, run_id: &str, out: &Path, extra: &[&str]) -> Child {
    let scenario = out.join("scenario.toml");
    let mut args = vec![
        sub,
        "--prefix",
        prefix,
        "--run-id",
        run_id,
        "--scenario",
        scenario.to_str().unwrap(),
        "--mode",
        "realtime",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    spawn(&args)
}

/// (column → values) of a trace.
/// ρ̂_l never decreases and ρ̂_u never increases, over the whole trace.
fn assert_rho_never_widens(trace: &Path) {
    for name in ["M", "B", "A_f", "d_bar"] {
        let lo = format!("rho_l_{name}");
        let hi = format!("rho_u_{name}");
        let c = trace_columns(trace, &[&lo, &hi]);
        assert!(c[0].len() > 100, "trace too short");
        for w in c[0].windows(2) {
            assert!(w[1] >= w[0], "ρ̂_l of {name} widened: {} → {}", w[0], w[1]);
        }
        for w in c[1].windows(2) {
            assert!(w[1] <= w[0], "ρ̂_u of {name} widened: {} → {}", w[0], w[1]);
        }
    }
}

fn finish(child: Child, what: &str) -> serde_json::Value {
    let out = wait_output(child, Duration::from_secs(90), &[what]);
    assert!(out.status.success(), "{what} failed: {}", String::from_utf8_lossy(&out.stderr));
    json(&out)
}

/// Runs paper-1khz for 6 s with `--keep-going`, SIGKILLs the process of `role` 1.5 s in,
/// starts a new one by hand `down_ms` later, and returns the run's summary, its folder
/// (kept alive by the returned guards) and the reaper of its prefix.
fn kill_and_restart(
    tag: &str,
    rid: &str,
    role: &str,
    restart_args: &[&str],
    down_ms: u64,
) -> (serde_json::Value, TempDir, std::path::PathBuf, Reaper) {
    let p = prefix(tag);
    let reaper = Reaper(p.clone());
    let d = TempDir::new(tag);
    let out = d.join("run");
    let stack = spawn(&[
        "run",
        "--scenario",
        "paper-1khz",
        "--duration",
        "6",
        "--prefix",
        &p,
        "--run-id",
        rid,
        "--keep-going",
        "--out",
        out.to_str().unwrap(),
        "--json",
        "--csv",
    ]);
    assert!(wait_for_file(&out.join("trace.csv"), Duration::from_secs(20)));
    std::thread::sleep(Duration::from_millis(1500));
    signal(&pids_of(&p, role), libc::SIGKILL);
    std::thread::sleep(Duration::from_millis(down_ms));
    let newcomer = start_role(role, &p, rid, &out, restart_args);
    let s = finish(stack, "run");
    let _ = wait_output(newcomer, Duration::from_secs(10), &[role]);
    (s, d, out, reaper)
}

#[test]
fn identifier_killed_then_restarted_only_tightens() {
    let _g = spin_lock();
    // a host stall beyond the budget safe-stops the plant, and its transient is the host's;
    // a run whose last such stop came too close to the end to judge the recovery is spoiled
    // and made again (tests/common/attempts.rs), at most 3 runs
    let claim = "the identifier killed and restarted: the run keeps tracking, ρ̂ only tightens (tests/faults.rs)";
    attempts(claim, 3, |attempt| {
        let (s, _d, out, _r) = kill_and_restart(&format!("fid{attempt}"), "7001", "identifier", &[], 1500);
        assert!(s["identifier_lost_events"].as_u64().unwrap() >= 1, "the controller did not notice: {s}");
        // the loss is an event with its time, and the restarted identifier rejoined
        let lost: Vec<&serde_json::Value> =
            s["events"].as_array().unwrap().iter().filter(|e| e["kind"] == "process_lost").collect();
        assert!(lost.iter().any(|e| e["role"] == "identifier" && e["rejoined"] == true), "{}", s["events"]);
        assert_eq!(s["verdict"]["kind"], "degraded", "{}", s["verdict"]);
        assert_eq!(s["theta_inside_bounds_always"], true);
        assert!(s["max_abs_u"].as_f64().unwrap() <= 20.0);
        let idr = read_json(&out.join("identifier.json"));
        assert!(idr["smi_steps"].as_u64().unwrap() > 10, "the restarted identifier did not work: {idr}");
        assert!(s["beta_entries_looser"].as_u64().unwrap() > 0, "the fresh OBE's wide β should have been ignored");
        assert_rho_never_widens(&out.join("trace.csv"));
        // keeps tracking: bounded well inside the trajectory's 0.5 m (a quiet machine gives
        // ~1e-5 m). A host stall beyond the budget safe-stops the plant, and its transient is
        // the host's (u = 0 for a 150 ms stall of the controller: 0.9 m on this 2 Hz
        // trajectory, back under 1e-5 m 0.75 s after the re-arm): such a run must recover
        let tracked = tracks_or_recovers(&s, &out.join("trace.csv"), 1e-2);
        eprintln!("identifier lost and rejoined: max |e| last 2 s = {}", s["max_abs_error_last2s"]);
        tracked
    });
}

#[test]
fn controller_killed_gives_safe_stop_and_rearms_on_handshake() {
    let _g = spin_lock();
    let (s, _d, out, _r) = kill_and_restart("fctl", "7002", "controller", &["--controller", "smi-arc"], 1000);
    assert!(s["safe_stops"].as_u64().unwrap() >= 1, "no safe stop: {s}");
    // u = 0 within the budget + 1 period (the horizon, then the stop), and never an entry
    // beyond the horizon
    let budget = s["supervision_budget_periods"].as_u64().unwrap();
    let horizon = s["horizon_periods"].as_u64().unwrap();
    assert_eq!(budget, 15, "paper-1khz: 15 ms");
    for stop in s["periods_to_safe_stop"].as_array().unwrap() {
        assert!(stop.as_u64().unwrap() <= budget + 1, "safe stop after {stop} missed periods (budget {budget})");
    }
    assert!(s["longest_open_loop"].as_u64().unwrap() <= horizon.min(budget), "{s}");
    assert!(s["periods_on_horizon"].as_u64().unwrap() >= 1, "the horizon was not used: {s}");
    assert!(s["rearms"].as_u64().unwrap() >= 1, "the new controller did not re-arm the plant: {s}");
    let plant = read_json(&out.join("plant.json"));
    // u = 0 was applied from the safe stop until the re-arm (≈ 1 s at 1 kHz)
    assert!(plant["periods_in_safe_stop"].as_u64().unwrap() >= 500, "{plant}");
    assert!(s["max_abs_u"].as_f64().unwrap() <= 20.0);
    // the trace records what the plant applied beside the command: they differ around the
    // stop (horizon entries, then u = 0 while the newcomer re-arms), and `identify` filters
    // the applied input, as the live identifier does
    let trace = out.join("trace.csv");
    let c = trace_columns(&trace, &["t", "u", "u_applied"]);
    let differ =
        (1..c[0].len()).filter(|&i| (c[0][i] - c[0][i - 1] - 1e-3).abs() < 1e-9 && c[2][i] != c[1][i - 1]).count();
    assert!(differ >= 1, "no row where the applied input differs from the previous command");
    let id = run(&["identify", trace.to_str().unwrap(), "--json"], Duration::from_secs(60));
    assert!(id.status.success(), "{}", String::from_utf8_lossy(&id.stderr));
    let r = json(&id);
    assert_eq!(r["u_timing"], "held", "identify must use u_applied: {}", r["u_timing"]);
    let (lo, hi) = (r["beta_final"]["lower"].as_array().unwrap(), r["beta_final"]["upper"].as_array().unwrap());
    for (i, th) in [0.1, 0.1, 0.1, 0.0].iter().enumerate() {
        let (l, h) = (lo[i].as_f64().unwrap(), hi[i].as_f64().unwrap());
        assert!(l <= *th && *th <= h, "β[{i}] = [{l}, {h}] excludes the true {th}");
    }
    eprintln!(
        "identify on the trace: {} divergences, applied ≠ previous command in {differ} rows",
        r["obe_divergences"]
    );
}

#[test]
fn frozen_plant_is_detected_and_ends_the_run_non_zero() {
    let _g = spin_lock();
    let p = prefix("fplant");
    let _r = Reaper(p.clone());
    let d = TempDir::new("fplant");
    let out = d.join("run");
    let stack = spawn(&[
        "run",
        "--scenario",
        "paper-1khz",
        "--duration",
        "30",
        "--prefix",
        &p,
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(wait_for_file(&out.join("run.mcap"), Duration::from_secs(20)));
    std::thread::sleep(Duration::from_millis(1000));
    signal(&pids_of(&p, "plant-sim"), libc::SIGSTOP);
    let o = wait_output(stack, Duration::from_secs(20), &["run"]);
    assert!(!o.status.success(), "a frozen plant must end the run with a non-zero exit");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("stale"), "unclear error: {err}");
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["plant_stale"], true);
    let ctl = read_json(&out.join("controller.json"));
    assert!(ctl["failure"].as_str().unwrap().contains("plant stale"), "{ctl}");
}

#[test]
fn a_plant_stalled_for_half_a_second_is_ridden_out() {
    let _g = spin_lock();
    let p = prefix("fstall");
    let _r = Reaper(p.clone());
    let d = TempDir::new("fstall");
    let out = d.join("run");
    let args = ["run", "--scenario", "paper-1khz", "--duration", "4", "--prefix", &p, "--out"];
    let stack = spawn(&[&args[..], &[out.to_str().unwrap(), "--json"]].concat());
    assert!(wait_for_file(&out.join("run.mcap"), Duration::from_secs(20)));
    std::thread::sleep(Duration::from_millis(1000));
    let plant = pids_of(&p, "plant-sim");
    signal(&plant, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(500));
    signal(&plant, libc::SIGCONT);
    let o = wait_output(stack, Duration::from_secs(30), &["run"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "a plant silent for 0.5 s (< --dead-s) must not end the run: {err}");
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["plant_stale"], false, "{s:#}");
    // the controller saw the silence (a host stall may have added outages of its own)
    assert!(s["plant_outages"].as_u64().unwrap() >= 1, "{s:#}");
    let longest = s["longest_plant_silence_ms"].as_f64().unwrap();
    assert!((400.0..2000.0).contains(&longest), "longest silence {longest} ms for a 500 ms stop: {s:#}");
    let events = s["events"].as_array().unwrap();
    assert!(
        events.iter().any(|e| e["kind"] == "plant_outages" && e["text"].as_str().unwrap().contains("plant outage")),
        "{events:?}"
    );
    let ctl = read_json(&out.join("controller.json"));
    assert_eq!(ctl["completed"], true, "{ctl:#}");
}

#[test]
fn killed_plant_ends_the_run_non_zero() {
    let _g = spin_lock();
    let p = prefix("fkplant");
    let _r = Reaper(p.clone());
    let d = TempDir::new("fkplant");
    let out = d.join("run");
    let stack = spawn(&[
        "run",
        "--scenario",
        "paper-1khz",
        "--duration",
        "30",
        "--prefix",
        &p,
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(wait_for_file(&out.join("run.mcap"), Duration::from_secs(20)));
    std::thread::sleep(Duration::from_millis(1000));
    signal(&pids_of(&p, "plant-sim"), libc::SIGKILL);
    let o = wait_output(stack, Duration::from_secs(20), &["run"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("plant"), "unclear error: {err}");
    // --json still prints the summary of what was recorded, with the status and the error
    let s = json(&o);
    assert_eq!(s["status"], "failed", "{s}");
    assert!(s["error"].as_str().unwrap().contains("plant"), "{s}");
    assert_eq!(s["partial"], true);
    assert!(s["duration_s"].as_f64().unwrap() < 30.0);
    assert!(wait_no_processes(&p, Duration::from_secs(5)).is_some(), "processes left behind");
}

#[test]
fn outliers_are_gated_or_handled_and_the_loop_stays_bounded() {
    let _g = spin_lock();
    for (tag, gate) in [("gated", true), ("ungated", false)] {
        let p = prefix(&format!("fout{tag}"));
        let _r = Reaper(p.clone());
        let d = TempDir::new(&format!("fout{tag}"));
        let out = d.join("run");
        let mut args = vec![
            "run",
            "--scenario",
            "paper-1khz",
            "--duration",
            "4",
            "--prefix",
            &p,
            "--out",
            out.to_str().unwrap(),
            "--json",
            "--csv",
            "--set",
            "plant.outlier_every=500",
            "--set",
            "plant.outlier_index=1",
            "--set",
            "plant.outlier_magnitude=5",
        ];
        if !gate {
            args.extend_from_slice(&["--set", "identifier.max_rate=[]"]);
        }
        let s = finish(spawn(&args), "run");
        assert!(s["max_abs_u"].as_f64().unwrap() <= 20.0);
        assert!(s["max_abs_error_last2s"].as_f64().unwrap() < 0.01, "{tag}: e unbounded");
        assert_eq!(s["samples_lost"], 0);
        if gate {
            // 7 spikes (every 0.5 s, after t = 0) → 7 samples rejected, OBE never misled
            assert_eq!(s["outliers_rejected"], 7, "{tag}: {s}");
            assert_eq!(s["theta_inside_bounds_always"], true, "{tag}");
            assert_eq!(s["obe_divergences"], 0, "{tag}");
        } else {
            // the OBE meets inconsistent data: detected and counted, never propagated
            assert!(s["obe_divergences"].as_u64().unwrap() > 0, "{tag}: no divergence detected: {s}");
        }
        assert_rho_never_widens(&out.join("trace.csv"));
    }
}

#[test]
fn theta_outside_initial_bounds_is_reported() {
    let _g = spin_lock();
    let p = prefix("fout0");
    let _r = Reaper(p.clone());
    let d = TempDir::new("fout0");
    let out = d.join("run");
    // payload M = 0.22 > ρ̂_u(0) = 0.2 (still trackable within u_max = 20)
    let s = finish(
        spawn(&[
            "run",
            "--scenario",
            "paper-1khz",
            "--duration",
            "4",
            "--prefix",
            &p,
            "--out",
            out.to_str().unwrap(),
            "--json",
            "--csv",
            "--set",
            "plant.theta=[0.22, 0.1, 0.1, 0.0]",
        ]),
        "run",
    );
    assert_eq!(s["theta_inside_bounds_always"], false);
    assert!(s["inconsistent_with_initial_bounds_steps"].as_u64().unwrap() > 0, "no inconsistency reported: {s}");
    assert_eq!(s["center_outside_initial_bounds"][0], true, "{s}");
    // Theorem 1 (K_ε case): still bounded (after a host-caused safe stop: again, 1 s on)
    assert_tracks_or_recovers(
        "a payload outside ρ̂(0): still bounded (tests/faults.rs)",
        &s,
        &out.join("trace.csv"),
        0.01,
    );
}

#[test]
fn cpu_hog_on_the_shared_core_loses_no_sample() {
    let _g = spin_lock();
    let p = prefix("fhog");
    let _r = Reaper(p.clone());
    let d = TempDir::new("fhog");
    let out = d.join("run");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s2 = stop.clone();
    let hog = std::thread::spawn(move || {
        // SAFETY: a zeroed cpu_set_t is valid; pins this thread to core 0 (the shared core).
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(0, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
        }
        let mut x = 0u64;
        while !s2.load(std::sync::atomic::Ordering::Relaxed) {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
            std::hint::black_box(x);
        }
    });
    let s = finish(
        spawn(&[
            "run",
            "--scenario",
            "paper-1khz",
            "--duration",
            "3",
            "--prefix",
            &p,
            "--out",
            out.to_str().unwrap(),
            "--json",
        ]),
        "run",
    );
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    hog.join().unwrap();
    assert_eq!(s["samples_lost"], 0, "{s}");
    assert_eq!(s["samples_published"], 3000);
    assert!(s["deadline_misses"].is_u64(), "misses are reported");
    eprintln!("with a CPU hog on core 0: deadline misses {}, overruns {}", s["deadline_misses"], s["overruns"]);
}

#[test]
fn two_stacks_side_by_side_do_not_cross_talk() {
    let _g = spin_lock();
    let (pa, pb) = (prefix("isoa"), prefix("isob"));
    let (_ra, _rb) = (Reaper(pa.clone()), Reaper(pb.clone()));
    let d = TempDir::new("iso");
    let sim = run(
        &["simulate", "--duration", "1", "--out", d.join("sim").to_str().unwrap(), "--json"],
        Duration::from_secs(60),
    );
    let a = spawn(&[
        "run",
        "--mode",
        "lockstep",
        "--duration",
        "1",
        "--prefix",
        &pa,
        "--out",
        d.join("a").to_str().unwrap(),
        "--json",
    ]);
    let b = spawn(&[
        "run",
        "--mode",
        "lockstep",
        "--duration",
        "1",
        "--prefix",
        &pb,
        "--out",
        d.join("b").to_str().unwrap(),
        "--json",
    ]);
    let (a, b) = (finish(a, "run a"), finish(b, "run b"));
    let sim = json(&sim);
    for s in [&a, &b] {
        assert_eq!(s["trace_sha256"], sim["trace_sha256"], "a stack's trace was disturbed");
        assert_eq!(s["invalid_messages"], 0);
    }
}

/// The time of an event "`what` exited (…) X s into the run" of a summary.
/// The time of the typed event of `kind` for `role` (`process_lost`, `process_exited`).
fn exit_time(s: &serde_json::Value, kind: &str, role: &str) -> f64 {
    let events = s["events"].as_array().unwrap_or_else(|| panic!("no events: {s}"));
    let e = events.iter().find(|e| e["kind"] == kind && e["role"] == role).unwrap_or_else(|| panic!("{s}"));
    e["t_s"].as_f64().unwrap_or_else(|| panic!("{e}"))
}

/// Issue 32, item 11: a killed controller's exit is stamped with the last period it served
/// (the end of its trace), not when the launcher noticed; controller.json names that period.
#[test]
fn item_11_the_controllers_exit_is_stamped_at_its_last_period() {
    let _g = spin_lock();
    let p = prefix("i32_11");
    let _r = Reaper(p.clone());
    let d = TempDir::new("i32-11");
    let out = d.join("run");
    let o = out.to_str().unwrap();
    let args = ["run", "--scenario", "paper-1khz", "--duration", "30", "--csv", "--json", "--quiet"];
    let stack = spawn(&[&args[..], &["--prefix", &p, "--out", o]].concat());
    wait_until_run_time(&p, 1.0);
    signal(&pids_of(&p, "controller"), libc::SIGKILL);
    let killed = wait_output(stack, Duration::from_secs(30), &["run"]);
    let s = json(&killed);
    let t = trace_columns(&out.join("trace.csv"), &["t"]).remove(0);
    let last = *t.last().expect("a trace");
    let stamp = exit_time(&s, "process_lost", "controller");
    assert!((stamp - last).abs() < 6e-4, "exit stamped {stamp} s, the trace ends at {last} s: {s}");
    // a controller that ends normally says which period was its last
    let lock = d.join("lock");
    let args = ["run", "--mode", "lockstep", "--duration", "0.05", "--quiet", "--prefix", &p];
    let ok = run(&[&args[..], &["--out", lock.to_str().unwrap()]].concat(), Duration::from_secs(60));
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let c = read_json(&lock.join("controller.json"));
    assert_eq!(c["last_period_k"], 499, "{c:#}");
    assert!((c["last_period_s"].as_f64().unwrap_or(f64::NAN) - 0.0499).abs() < 1e-9, "{c:#}");
}
