//! The three-process stack, through the real processes: lock-step equals `simulate` bit
//! for bit, real time at 1 kHz loses nothing, Ctrl-C stops everything, a SIGKILLed stack
//! restarts, bad messages are rejected and counted. Each test uses its own prefix, waits
//! boundedly, and kills what it started (also when it fails).

mod common;
use common::*;
use std::time::{Duration, Instant};

#[test]
fn lockstep_trace_is_bit_identical_to_simulate() {
    let _g = spin_lock();
    let p = prefix("lockstep");
    let _r = Reaper(p.clone());
    let d = TempDir::new("lockstep");
    let sim = run(
        &["simulate", "--duration", "2", "--out", d.join("sim").to_str().unwrap(), "--json", "--csv"],
        Duration::from_secs(60),
    );
    assert!(sim.status.success(), "{}", String::from_utf8_lossy(&sim.stderr));
    let ls = run(
        &[
            "run",
            "--mode",
            "lockstep",
            "--duration",
            "2",
            "--prefix",
            &p,
            "--out",
            d.join("ls").to_str().unwrap(),
            "--json",
            "--csv",
        ],
        Duration::from_secs(120),
    );
    assert!(ls.status.success(), "{}", String::from_utf8_lossy(&ls.stderr));
    let (a, b) = (json(&sim), json(&ls));
    assert_eq!(b["mode"], "lockstep");
    assert_eq!(a["trace_rows"], 20_000);
    assert_eq!(a["trace_sha256"], b["trace_sha256"], "lock-step trace differs from simulate's");
    let ta = std::fs::read(d.join("sim/trace.csv")).unwrap();
    let tb = std::fs::read(d.join("ls/trace.csv")).unwrap();
    assert!(ta == tb, "trace files differ");
    assert_eq!(b["samples_lost"], 0);
    assert_eq!(b["deadline_misses"], 0);
    assert_eq!(b["invalid_messages"], 0);
    for f in ["plant.json", "controller.json", "identifier.json", "controller_compute.hgrm", "plant_round_trip.hgrm"] {
        assert!(d.join("ls").join(f).exists(), "{f} missing from the run folder");
    }
    assert!(wait_no_processes(&p, Duration::from_secs(2)).is_some(), "processes left behind");
}

/// The live controller uses the same bounds rule as `simulate`: on `outside-bounds`
/// (θ outside ρ̂(0), `follow_smi`) the relocation fires, at the same step, in both.
#[test]
fn lockstep_follows_the_same_relocation_as_simulate() {
    let _g = spin_lock();
    let p = prefix("lockreloc");
    let _r = Reaper(p.clone());
    let d = TempDir::new("lockreloc");
    let common = ["--scenario", "outside-bounds", "--duration", "1", "--json"];
    let sim_out = d.join("sim");
    let mut sim_args = vec!["simulate", "--out", sim_out.to_str().unwrap()];
    sim_args.extend(common);
    let sim = run(&sim_args, Duration::from_secs(60));
    assert!(sim.status.success(), "{}", String::from_utf8_lossy(&sim.stderr));
    let ls_out = d.join("ls");
    let mut ls_args = vec!["run", "--mode", "lockstep", "--prefix", &p, "--out", ls_out.to_str().unwrap()];
    ls_args.extend(common);
    let ls = run(&ls_args, Duration::from_secs(120));
    assert!(ls.status.success(), "{}", String::from_utf8_lossy(&ls.stderr));
    let (a, b) = (json(&sim), json(&ls));
    assert_eq!(a["bounds_rule"], "follow_smi");
    assert_eq!(a["relocations"], 1, "simulate did not relocate");
    assert_eq!(b["relocations"], 1, "the stack did not relocate");
    assert_eq!(a["first_relocation_s"], b["first_relocation_s"]);
    assert_eq!(a["theta_inside_bounds_since_relocation"], true);
    assert_eq!(a["trace_sha256"], b["trace_sha256"], "lock-step trace differs from simulate's");
    assert_eq!(b["invalid_messages"], 0);
    assert!(wait_no_processes(&p, Duration::from_secs(2)).is_some(), "processes left behind");
}

#[test]
fn realtime_1khz_loses_no_sample_and_tracks_like_lockstep() {
    let _g = spin_lock();
    let p = prefix("rt1k");
    let _r = Reaper(p.clone());
    let d = TempDir::new("rt1k");
    let args = |mode: &'static str, out: &str| -> Vec<String> {
        ["run", "--scenario", "paper-1khz", "--duration", "2", "--mode", mode, "--prefix", &p, "--out", out, "--json"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    };
    let rt_out = d.join("rt").display().to_string();
    let ls_out = d.join("ls").display().to_string();
    let rt_args = args("realtime", &rt_out);
    let ls_args = args("lockstep", &ls_out);
    let rt = run(&rt_args.iter().map(|s| s.as_str()).collect::<Vec<_>>(), Duration::from_secs(60));
    assert!(rt.status.success(), "{}", String::from_utf8_lossy(&rt.stderr));
    let ls = run(&ls_args.iter().map(|s| s.as_str()).collect::<Vec<_>>(), Duration::from_secs(60));
    assert!(ls.status.success(), "{}", String::from_utf8_lossy(&ls.stderr));
    let (rt, ls) = (json(&rt), json(&ls));
    assert_eq!(rt["mode"], "realtime");
    assert_eq!(rt["rate_hz"], 1000.0);
    assert_eq!(rt["samples_published"], 2000);
    assert_eq!(rt["samples_lost"], 0, "samples lost: {rt}");
    assert_eq!(rt["theta_inside_bounds_always"], true);
    // Tolerance: a real-time run differs from lock-step only where a command missed its
    // deadline (the last one is held) or the plant woke late; at 1 kHz that is rare. The
    // run's largest error (the start-up transient, u saturated) must agree within 10 %,
    // and the RMS error within 25 % + 0.1 mm.
    let (mr, ml) = (rt["max_abs_error"].as_f64().unwrap(), ls["max_abs_error"].as_f64().unwrap());
    assert!((mr - ml).abs() <= 0.1 * ml, "max |e|: realtime {mr} vs lockstep {ml}");
    let (rr, rl) = (rt["rms_error_last2s"].as_f64().unwrap(), ls["rms_error_last2s"].as_f64().unwrap());
    assert!((rr - rl).abs() <= 0.25 * rl + 1e-4, "rms e: realtime {rr} vs lockstep {rl}");
    let lat = &rt["latency_ns"];
    for k in ["controller_compute", "sample_to_command", "round_trip"] {
        assert!(lat[k]["p50"].as_u64().unwrap() > 0, "{k} not recorded");
        assert!(lat[k]["p99"].as_u64() >= lat[k]["p50"].as_u64());
    }
}

#[test]
fn sigint_stops_all_children_within_one_second() {
    let _g = spin_lock();
    let p = prefix("sigint");
    let _r = Reaper(p.clone());
    let d = TempDir::new("sigint");
    let out = d.join("run");
    let child = spawn(&[
        "run",
        "--scenario",
        "paper-1khz",
        "--duration",
        "60",
        "--prefix",
        &p,
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(wait_for_file(&out.join("run.mcap"), Duration::from_secs(20)), "the run did not start");
    std::thread::sleep(Duration::from_millis(500));
    let before = pids_with_prefix(&p);
    assert!(before.len() >= 3, "expected the three children, found {before:?}");
    let t0 = Instant::now();
    // SAFETY: plain kill(2) to our own child.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let gone = wait_no_processes(&p, Duration::from_secs(5));
    let out_status = wait_output(child, Duration::from_secs(5), &["run"]);
    let took = gone.expect("children still running 5 s after SIGINT");
    assert!(took <= Duration::from_secs(1), "children stopped {took:?} after SIGINT");
    assert!(!out_status.status.success(), "an interrupted run must exit non-zero");
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["interrupted"], true);
    // the truth about a partial run: its status, what was recorded, metrics of that data
    assert_eq!(s["status"], "interrupted");
    assert_eq!(s["partial"], true);
    let dur = s["duration_s"].as_f64().unwrap();
    assert!(dur > 0.3 && dur < 10.0, "recorded duration {dur} (planned 60)");
    assert_eq!(s["duration_planned_s"].as_f64().unwrap(), 60.0);
    let e2 = s["max_abs_error_last2s"].as_f64().expect("last-2-s window of the recorded data, not null");
    assert!(e2 > 0.0, "the window holds the recorded data, so not 0");
    // --json printed the same summary on stdout, though the run failed
    let printed = json(&out_status);
    assert_eq!(printed["status"], "interrupted");
    assert_eq!(printed["duration_s"], s["duration_s"]);
    eprintln!("SIGINT → all children gone in {:?} (launcher done {:?})", took, t0.elapsed());
}

#[test]
fn a_new_run_starts_after_sigkill_of_everything() {
    let _g = spin_lock();
    let p = prefix("sigkill");
    let _r = Reaper(p.clone());
    let d = TempDir::new("sigkill");
    let out1 = d.join("first");
    let first = spawn(&[
        "run",
        "--scenario",
        "paper-1khz",
        "--duration",
        "60",
        "--prefix",
        &p,
        "--out",
        out1.to_str().unwrap(),
    ]);
    assert!(wait_for_file(&out1.join("run.mcap"), Duration::from_secs(20)), "the first run did not start");
    std::thread::sleep(Duration::from_millis(300));
    let pids = pids_with_prefix(&p);
    assert!(pids.len() >= 3, "{pids:?}");
    // SIGKILL the launcher and all three children at once
    // SAFETY: plain kill(2).
    unsafe {
        libc::kill(first.id() as i32, libc::SIGKILL);
        for pid in &pids {
            libc::kill(*pid, libc::SIGKILL);
        }
    }
    let _ = wait_output(first, Duration::from_secs(5), &["run"]);
    assert!(wait_no_processes(&p, Duration::from_secs(5)).is_some());
    let out2 = d.join("second");
    let second = run(
        &[
            "run",
            "--scenario",
            "paper-1khz",
            "--duration",
            "1",
            "--prefix",
            &p,
            "--out",
            out2.to_str().unwrap(),
            "--json",
        ],
        Duration::from_secs(60),
    );
    assert!(second.status.success(), "restart failed: {}", String::from_utf8_lossy(&second.stderr));
    let s = json(&second);
    assert_eq!(s["samples_published"], 1000);
    assert!(
        s["dead_nodes_cleaned_at_start"].as_u64().unwrap() >= 1,
        "the restart should have cleaned the dead nodes of the killed stack: {s}"
    );
}

#[test]
fn bad_messages_are_rejected_and_counted() {
    let _g = spin_lock();
    let p = prefix("inject");
    let _r = Reaper(p.clone());
    let d = TempDir::new("inject");
    let out = d.join("run");
    let run_id = "4242424242";
    let stack = spawn(&[
        "run",
        "--scenario",
        "paper-1khz",
        "--duration",
        "4",
        "--prefix",
        &p,
        "--run-id",
        run_id,
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(wait_for_file(&out.join("run.mcap"), Duration::from_secs(20)), "the run did not start");
    let n = 5u64;
    let inject = |target: &str, fault: &str| {
        let o = run(
            &[
                "inject",
                "--prefix",
                &p,
                "--run-id",
                run_id,
                "--scenario",
                "paper-1khz",
                "--target",
                target,
                "--fault",
                fault,
                "--count",
                "5",
                "--interval-us",
                "2000",
            ],
            Duration::from_secs(20),
        );
        assert!(o.status.success(), "inject failed: {}", String::from_utf8_lossy(&o.stderr));
        let delivered: u64 = String::from_utf8_lossy(&o.stdout).trim().parse().unwrap();
        assert_eq!(delivered, n, "{target}/{fault}: not every injected message reached a receiver");
    };
    inject("sample", "nan");
    inject("sample", "foreign-run");
    inject("sample", "old-seq");
    inject("command", "nan");
    inject("command", "absurd");
    inject("bounds", "foreign-run");
    let o = wait_output(stack, Duration::from_secs(60), &["run"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = json(&o);
    let by = &s["invalid_by_process"];
    // every subscriber of a service rejects each bad message on it
    assert_eq!(by["controller"]["non_finite"], n, "{by}");
    assert_eq!(by["controller"]["foreign_run"], 2 * n, "{by}"); // samples and bounds
    assert_eq!(by["controller"]["old_seq"], n, "{by}");
    assert_eq!(by["identifier"]["non_finite"], n, "{by}");
    assert_eq!(by["identifier"]["foreign_run"], n, "{by}");
    assert_eq!(by["identifier"]["old_seq"], n, "{by}");
    assert_eq!(by["plant"]["non_finite"], n, "{by}");
    assert_eq!(by["plant"]["absurd_magnitude"], n, "{by}");
    // controller 4n (samples: nan, foreign, old; bounds: foreign), identifier 3n, plant 2n
    assert_eq!(s["invalid_messages"], 9 * n);
    // and nothing bad was applied: the run tracked as usual, u stayed within its limit
    assert!(s["max_abs_u"].as_f64().unwrap() <= 20.0);
    assert_eq!(s["theta_inside_bounds_always"], true);
    assert_eq!(s["samples_lost"], 0);
}

#[test]
fn a_second_run_on_a_prefix_in_use_is_refused_with_its_pid() {
    let _g = spin_lock();
    let p = prefix("inuse");
    let _r = Reaper(p.clone());
    let d = TempDir::new("inuse");
    let first_out = d.join("first");
    let first = spawn(&[
        "run",
        "--scenario",
        "paper-1khz",
        "--duration",
        "20",
        "--prefix",
        &p,
        "--out",
        first_out.to_str().unwrap(),
    ]);
    assert!(wait_for_file(&first_out.join("run.mcap"), Duration::from_secs(20)), "the first run did not start");
    let second = run(
        &["run", "--duration", "2", "--prefix", &p, "--out", d.join("second").to_str().unwrap()],
        Duration::from_secs(30),
    );
    assert!(!second.status.success());
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(err.contains(&format!("prefix `{p}` is in use by PID")) && err.contains("--prefix"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    kill_prefix(&p);
    let _ = wait_output(first, Duration::from_secs(10), &["run"]);
}

/// Two launchers that start at the same instant on one prefix: both look for live nodes
/// before either has made one, so only the prefix's lock can tell them apart. Exactly one
/// runs; the other is refused at once, in one line naming the winner's PID, and never
/// reaches iceoryx2 (no `ExceedsMaxSupportedPublishers`, no port dump).
#[test]
fn two_runs_started_together_on_one_prefix_one_runs_one_is_refused() {
    let _g = spin_lock();
    for round in 0..3 {
        let p = prefix(&format!("race{round}"));
        let _r = Reaper(p.clone());
        let d = TempDir::new(&format!("race{round}"));
        let args = |out: &str| {
            let o = d.join(out).to_str().unwrap().to_string();
            vec!["run", "--mode", "lockstep", "--duration", "2", "--prefix", &p, "--out", &o, "--quiet"]
                .into_iter()
                .map(String::from)
                .collect::<Vec<_>>()
        };
        let (a, b) = (args("a"), args("b"));
        let ca = spawn(&a.iter().map(String::as_str).collect::<Vec<_>>());
        let cb = spawn(&b.iter().map(String::as_str).collect::<Vec<_>>());
        let (pa, pb) = (ca.id(), cb.id());
        let oa = wait_output(ca, Duration::from_secs(60), &["run", "a"]);
        let ob = wait_output(cb, Duration::from_secs(60), &["run", "b"]);
        let (winner, loser, loser_out) = match (oa.status.success(), ob.status.success()) {
            (true, false) => (pa, pb, &ob),
            (false, true) => (pb, pa, &oa),
            other => panic!(
                "round {round}: exactly one run must succeed, got {other:?}\na: {}\nb: {}",
                String::from_utf8_lossy(&oa.stderr),
                String::from_utf8_lossy(&ob.stderr)
            ),
        };
        let err = String::from_utf8_lossy(&loser_out.stderr);
        assert!(err.contains(&format!("prefix `{p}` is in use by PID {winner}")), "round {round} ({loser}): {err}");
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
        assert!(!err.contains("ExceedsMaxSupportedPublishers"), "{err}");
    }
}

/// Item 14: a run refused because its prefix is busy makes no run folder (it left one
/// holding only scenario.toml). The prefix is held here by its launcher lock.
#[test]
fn item_14_a_run_refused_on_a_busy_prefix_makes_no_run_folder() {
    let p = prefix("item14_busy");
    let d = TempDir::new("item14_busy");
    let held = smiarc_ipc::prefix_lock::PrefixLock::acquire(&p).expect("the prefix's lock");
    let out_dir = d.join("refused");
    let out = run(
        &["run", "--mode", "lockstep", "--duration", "0.5", "--prefix", &p, "--out", out_dir.to_str().unwrap()],
        Duration::from_secs(30),
    );
    drop(held);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains(&format!("prefix `{p}` is in use by PID {}", std::process::id())), "{err}");
    assert!(!out_dir.exists(), "the refused run made {}", out_dir.display());
    assert_eq!(leftovers_of(&p), Vec::<String>::new());
}

/// Item 14: `cleanup --dry-run` lists what it would remove (each file of a dead prefix)
/// and removes nothing; `cleanup` then removes it.
#[test]
fn item_14_cleanup_dry_run_lists_what_it_would_remove_and_removes_nothing() {
    let p = prefix("item14_dry");
    let _r = Reaper(p.clone());
    let d = TempDir::new("item14_dry");
    // a plant waiting for START, killed: its prefix is dead
    let out = d.path().to_str().unwrap();
    let mut plant =
        spawn(&["plant-sim", "--prefix", &p, "--scenario", "paper-1khz", "--peer-timeout", "20", "--out", out]);
    let nodes = std::path::PathBuf::from(format!("/tmp/smiarc-iceoryx2/{p}/nodes"));
    assert!(wait_for_file(&nodes, Duration::from_secs(10)), "the plant made no node");
    std::thread::sleep(Duration::from_millis(300));
    let _ = plant.kill();
    let _ = plant.wait();
    let before = leftovers_of(&p);
    assert!(!before.is_empty(), "a SIGKILL leaves files behind");
    let out = run(&["cleanup", "--prefix", &p, "--dry-run"], Duration::from_secs(30));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("dry run, nothing removed: dead nodes to clean: 1"), "{text}");
    let shm = before.iter().find(|f| !f.starts_with('/')).expect("a shared-memory file");
    assert!(text.contains(&format!("would remove /dev/shm/{shm}")), "{text}");
    assert_eq!(leftovers_of(&p), before, "--dry-run removed something");
    std::thread::sleep(Duration::from_millis(2200)); // a prefix that just changed is left alone
    let out = run(&["cleanup", "--dry-run"], Duration::from_secs(30));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains(&format!("would remove dead prefix {p}: ")), "{text}");
    assert!(text.contains("dry run, nothing removed"), "{text}");
    assert_eq!(leftovers_of(&p), before, "--dry-run removed something");
    let out = run(&["cleanup", "--prefix", &p], Duration::from_secs(30));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(leftovers_of(&p), Vec::<String>::new(), "after `smiarc cleanup --prefix`");
}

/// Item 15: iceoryx2 is configured explicitly, so its "No config file was loaded" warning
/// is never printed: not on the launcher's stderr, not in any process's log. (It came
/// where a dead-node cleanup met a node half created or half removed, so not every run
/// showed it: three runs.)
#[test]
fn item_15_a_short_run_prints_no_iceoryx2_config_warning() {
    let _g = spin_lock();
    let d = TempDir::new("item15");
    for i in 0..3 {
        let p = prefix(&format!("item15_{i}"));
        let _r = Reaper(p.clone());
        let dir = d.join(&format!("run{i}"));
        let o = dir.to_str().unwrap();
        let args = ["run", "--scenario", "paper-1khz", "--duration", "1", "--prefix", &p, "--quiet", "--out", o];
        let out = run(&args, Duration::from_secs(60));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{err}");
        assert!(!err.contains("No config file was loaded"), "run {i}, stderr: {err}");
        let mut logs = 0;
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.ends_with(".log") {
                logs += 1;
                let text = std::fs::read_to_string(e.path()).unwrap();
                assert!(!text.contains("No config file was loaded"), "run {i}, {name}:\n{text}");
            }
        }
        assert!(logs >= 3, "run {i}: {logs} logs in {}", dir.display());
    }
}
