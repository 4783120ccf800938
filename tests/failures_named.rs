//! Issue 32, "Every failure is named where the user looks", items 1–5, each through the
//! CLI: a drive fault (UDP and EtherCAT) is `faulted` with its code in `events`, the printed
//! summary and the exit code; a controller that never comes back fails a `--keep-going`
//! run and its time in safe stop is counted; a lost process is named in the printed
//! summary with its time, and the printed verdict is summary.json's; runs shorter than an
//! SMI period are refused and runs shorter than the metrics' window are `short`, never
//! `healthy`; a healthy real-time run is not `partial`.
//!
//! A host stall can add a fault of its own on top of an injected one (the drive's
//! watchdog, 0x8130, counted by the emulator too): such a run is spoiled and made again
//! (tests/common/attempts.rs, at most 3 runs); the claim itself is never weakened.

mod common;
use common::*;
use std::process::Output;
use std::time::Duration;

/// The run's printed verdict line (`  verdict: …`), from stdout.
fn printed_verdict(out: &Output) -> String {
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find(|l| l.trim_start().starts_with("verdict:"));
    line.unwrap_or_else(|| panic!("no verdict line in the printed summary:\n{text}")).trim().to_string()
}

/// One verdict everywhere: the printed line is summary.json's `verdict.text` and `status`,
/// and the exit code is the status's.
fn assert_one_verdict(out: &Output, s: &serde_json::Value) {
    let line = printed_verdict(out);
    let (text, status) = (s["verdict"]["text"].as_str().unwrap(), s["status"].as_str().unwrap());
    assert_eq!(line, format!("verdict: {text} (status {status})"), "{s:#}");
    let code = match status {
        "ok" => 0,
        "failed" => 1,
        "faulted" => 3,
        "interrupted" => 130,
        other => panic!("unknown status {other}"),
    };
    assert_eq!(out.status.code(), Some(code), "status {status}: {}", String::from_utf8_lossy(&out.stderr));
    if status != "ok" {
        assert!(!line.contains("healthy"), "{line}");
        assert_eq!(s["error"].as_str(), Some(text), "{s:#}");
    }
}

/// The events of a kind.
fn events<'a>(s: &'a serde_json::Value, kind: &str) -> Vec<&'a serde_json::Value> {
    s["events"].as_array().unwrap().iter().filter(|e| e["kind"] == kind).collect()
}

/// A `run` of paper-1khz for `secs` s with the plant side `plant` (None: plant-sim) into
/// `dir`, its human summary on stdout; `during(prefix)` runs while it goes.
fn run_1khz(
    tag: &str,
    secs: &str,
    plant: Option<&str>,
    extra: &[&str],
    during: impl FnOnce(&str),
) -> (Output, serde_json::Value) {
    let p = prefix(tag);
    let _r = Reaper(p.clone());
    let d = TempDir::new(tag);
    let out_dir = d.join("run");
    let mut args = vec!["run", "--scenario", "paper-1khz", "--duration", secs, "--prefix", &p, "--quiet"];
    args.extend(["--trace-every", "0", "--out", out_dir.to_str().unwrap()]);
    if let Some(cmd) = plant {
        args.extend(["--plant-cmd", cmd]);
    }
    args.extend(extra);
    let child = spawn(&args);
    during(&p);
    let out = wait_output(child, Duration::from_secs(90), &args);
    kill_prefix(&p);
    let file = out_dir.join("summary.json");
    assert!(file.exists(), "no summary: {}", String::from_utf8_lossy(&out.stderr));
    (out, read_json(&file))
}

/// Whether the host faulted the drive before the injected trip: the first fault in
/// `events` is the drive's watchdog (0x8130) or the device's (EtherCAT's SM watchdog),
/// and the emulator's report (`emu`) counted that watchdog. The evidence, if so.
fn watchdog_before_the_trip(s: &serde_json::Value, emu: &serde_json::Value) -> Option<String> {
    let first = events(s, "plant_fault").first().map(|f| (*f).clone()).unwrap_or_default();
    let wd = emu["watchdog_faults"].as_u64().or(emu["drive"]["watchdog_faults"].as_u64()).unwrap_or(0);
    let udp = first["code"] == "0x8130" && wd >= 1;
    let ecat = first["fault"] == "device" && emu["sm_watchdog_trips"].as_u64().unwrap_or(0) >= 1;
    (udp || ecat).then(|| {
        format!(
            "the first plant fault was a watchdog's ({first}), the emulator counted {wd} watchdog faults / {} SM watchdog trips",
            emu["sm_watchdog_trips"]
        )
    })
}

/// A drive trip (0x2310 at cycle 1500) is `faulted`: named with its code as the verdict's
/// cause, in `events`, in the printed summary; exit 3; no stall hint.
fn assert_faulted_by_the_trip(out: &Output, s: &serde_json::Value) {
    assert_eq!(s["status"], "faulted", "{s:#}");
    assert_eq!(s["verdict"]["kind"], "faulted", "{s:#}");
    let faults = events(s, "plant_fault");
    let trip = faults.iter().find(|f| f["code"] == "0x2310").unwrap_or_else(|| panic!("no 0x2310 event: {s:#}"));
    assert_eq!(trip["fault"], "drive", "{trip}");
    let t = trip["t_s"].as_f64().unwrap();
    assert!((1.4..=1.6).contains(&t), "the trip at cycle 1500 of a 1 kHz drive is at ~1.5 s, not {t}");
    let v = s["verdict"]["text"].as_str().unwrap();
    assert!(v.contains("drive fault 0x2310 (continuous over-current)"), "{v}");
    assert!(!v.contains("doctor") && !v.contains("stall"), "a drive fault is not a stall: {v}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("events:") && stdout.contains("drive fault 0x2310"), "{stdout}");
    assert_one_verdict(out, s);
    // the stop's cause: a fault, not the supervision
    assert!(s["fault_stops"].as_u64().unwrap() >= 1, "{s:#}");
    assert!(s["periods_in_safe_stop"].as_u64().unwrap() >= 1000, "{s:#}");
}

/// Item 1, UDP: `drive-emu --trip-at 1500` through `drive-bridge --drive`.
#[test]
fn item_1_a_drive_fault_over_udp_is_faulted_never_ok() {
    let _g = spin_lock();
    attempts("item 1: a drive fault over UDP is faulted (tests/failures_named.rs)", 3, |attempt| {
        let d = TempDir::new(&format!("named-trip{attempt}"));
        let mut emu = DriveEmu::start(None, "127.0.0.1:0", &["--trip-at", "1500"], &d.join("emu.json"));
        let plant = format!("{} drive-bridge --drive {} --bind 127.0.0.1:0", smiarc(), emu.addr);
        let (out, s) = run_1khz(&format!("named_trip{attempt}"), "3", Some(&plant), &[], |_| {});
        emu.stop();
        if let Some(stall) = watchdog_before_the_trip(&s, &read_json(&d.join("emu.json"))) {
            return Attempt::Spoiled(stall);
        }
        assert_faulted_by_the_trip(&out, &s);
        Attempt::Proven(())
    });
}

/// Item 1, EtherCAT: the same trip in `ecat-emu` (the error code comes in the PDO, 0x603F),
/// through `drive-bridge --ethercat` across a veth pair. CI runs as root: a namespace that
/// cannot be made is a broken set-up, and fails ([`Netns::required`]).
#[test]
fn item_1_a_drive_fault_over_ethercat_is_faulted_never_ok() {
    let _g = spin_lock();
    let claim = "item 1: a drive fault over EtherCAT is faulted (tests/failures_named.rs)";
    let Some(n) = Netns::required(claim) else { return };
    attempts(claim, 3, |attempt| {
        let d = TempDir::new(&format!("named-ecat{attempt}"));
        let mut emu = EcatEmu::start(&n, &["--trip-at", "1500"], &d.join("emu.json"));
        let plant = format!("{} drive-bridge --ethercat {}", smiarc(), n.veth);
        let (out, s) = run_1khz(&format!("named_ecat{attempt}"), "3", Some(&plant), &[], |_| {});
        emu.stop();
        if let Some(stall) = watchdog_before_the_trip(&s, &read_json(&d.join("emu.json"))) {
            return Attempt::Spoiled(stall);
        }
        assert_faulted_by_the_trip(&out, &s);
        Attempt::Proven(())
    });
}

/// SIGKILL of the stack's process `sub` (its command line names it) of prefix `p`.
fn kill_role(p: &str, sub: &str) {
    let pids = pids_of(p, sub);
    assert_eq!(pids.len(), 1, "{sub} of {p}: {pids:?}");
    // SAFETY: plain kill(2) of a process this test started.
    unsafe { libc::kill(pids[0], libc::SIGKILL) };
}

/// Waits until the run of prefix `p` has run `t` s, then kills its `sub`.
fn kill_at(p: &str, sub: &str, t: f64) {
    wait_until_run_time(p, t);
    kill_role(p, sub);
}

/// Item 2: `--keep-going` and a controller killed for good: the run ended without its
/// controller, so it failed; its time in safe stop is counted.
#[test]
fn item_2_keep_going_without_the_controller_fails_and_counts_the_safe_stop() {
    let _g = spin_lock();
    let (out, s) = run_1khz("named_keep", "4", None, &["--keep-going"], |p| kill_at(p, "controller", 1.0));
    assert_eq!(s["status"], "failed", "{s:#}");
    let lost = events(&s, "process_lost");
    let ctl = lost.iter().find(|e| e["role"] == "controller").unwrap_or_else(|| panic!("{s:#}"));
    assert_eq!(ctl["rejoined"], false, "{ctl}");
    assert!(ctl["text"].as_str().unwrap().contains("never came back"), "{ctl}");
    // killed ~1 s in, the 4 s run sat ~3 s (3000 periods at 1 kHz) in safe stop
    let periods = s["periods_in_safe_stop"].as_u64().unwrap_or_else(|| panic!("periods_in_safe_stop: {s:#}"));
    assert!(periods >= 2000, "{periods} periods in safe stop: {s:#}");
    assert!(s["verdict"]["text"].as_str().unwrap().contains("controller lost"), "{s:#}");
    assert_one_verdict(&out, &s);
}

/// Item 3: each lost process is named in the printed summary with its time, and the one
/// verdict is printed: a plant or controller killed fails the run (no `doctor` hint), an
/// identifier killed degrades it.
#[test]
fn item_3_a_lost_process_is_named_and_the_verdict_is_one() {
    let _g = spin_lock();
    for (sub, role, verdict) in [
        ("plant-sim", "plant", "failed"),
        ("identifier", "identifier", "degraded"),
        ("controller", "controller", "failed"),
    ] {
        let (out, s) = run_1khz(&format!("named_kill_{role}"), "3", None, &[], |p| kill_at(p, sub, 1.0));
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert_eq!(s["verdict"]["kind"], verdict, "{role}: {s:#}");
        let lost = events(&s, "process_lost");
        let e = lost.iter().find(|e| e["role"] == role).unwrap_or_else(|| panic!("{role}: {s:#}"));
        let t = e["t_s"].as_f64().unwrap();
        assert!((0.95..2.0).contains(&t), "{role} killed ~1 s in, reported at {t}");
        let named = format!("{role} lost");
        assert!(stdout.contains(&named) && stdout.contains("events:"), "{role}: not named in the summary:\n{stdout}");
        assert!(!stdout.contains("healthy"), "{role}: {stdout}");
        assert!(!stdout.contains("doctor"), "a lost {role} is not a stall:\n{stdout}");
        assert_one_verdict(&out, &s);
    }
}

/// Item 4: shorter than one SMI period is refused (run and simulate), naming the field and
/// the period; shorter than the metrics' 2 s window is `short`, never `healthy`.
#[test]
fn item_4_runs_too_short_are_refused_or_called_short() {
    let d = TempDir::new("named-short");
    for (cmd, dur) in [("run", "0.00005"), ("run", "1e-5"), ("simulate", "0.00005")] {
        let out_dir = d.join(&format!("{cmd}-{dur}"));
        let out =
            run(&[cmd, "--duration", dur, "--out", out_dir.to_str().unwrap(), "--quiet"], Duration::from_secs(30));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{cmd} --duration {dur}: {err}");
        assert!(err.contains("duration_s") && err.contains("at least one SMI period"), "{err}");
        assert!(!err.contains("trace-every"), "an option that was never given: {err}");
        assert!(!out_dir.join("summary.json").exists(), "nothing ran, nothing is reported");
    }
    let out_dir = d.join("sim-1s");
    let out =
        run(&["simulate", "--duration", "1", "--out", out_dir.to_str().unwrap(), "--quiet"], Duration::from_secs(60));
    let s = read_json(&out_dir.join("summary.json"));
    assert_eq!(s["verdict"]["kind"], "short", "{s:#}");
    assert!(events(&s, "short_run").len() == 1, "{s:#}");
    assert!(printed_verdict(&out).starts_with("verdict: too short"), "{}", printed_verdict(&out));
    assert_one_verdict(&out, &s);
}

/// Item 5: a healthy real-time run that reached its end is not `partial`, whatever the
/// controller superseded; `steps` is the periods the plant ran.
#[test]
fn item_5_a_run_that_reached_its_end_is_not_partial() {
    let _g = spin_lock();
    let (out, s) = run_1khz("named_partial", "2.5", None, &[], |_| {});
    assert_eq!(s["partial"], false, "{s:#}");
    assert_eq!(s["steps"], 2500, "the plant's periods: {s:#}");
    assert!(s["trace_rows"].as_u64().unwrap() <= 2500, "{s:#}");
    assert_eq!(s["duration_planned_s"], 2.5);
    assert_one_verdict(&out, &s);
    // the same run interrupted is partial
    let (out, s) = run_1khz("named_partial_int", "30", None, &[], |p| {
        wait_until_run_time(p, 1.0);
        for pid in pids_of(p, "run") {
            // SAFETY: plain kill(2) of a process this test started.
            unsafe { libc::kill(pid, libc::SIGINT) };
        }
    });
    assert_eq!((s["partial"].clone(), s["status"].clone()), (true.into(), "interrupted".into()), "{s:#}");
    assert_one_verdict(&out, &s);
}

/// Units everywhere (issue 32, "what a control engineer expects"): each parameter's unit is
/// in summary.json and the printed table; left out of the scenario, it is derived from the
/// basis (x in m, u in N), and a wrong count is refused naming the field.
#[test]
fn parameter_units_are_in_the_summary_and_the_printed_table() {
    let d = TempDir::new("named-units");
    for (i, set) in [None, Some("model.parameter_units=[]")].into_iter().enumerate() {
        let out_dir = d.join(&format!("sim{i}"));
        let mut args = vec!["simulate", "--duration", "0.5", "--trace-every", "0", "--quiet", "--out"];
        args.push(out_dir.to_str().unwrap());
        if let Some(s) = set {
            args.extend(["--set", s]);
        }
        let out = run(&args, Duration::from_secs(60));
        let s = read_json(&out_dir.join("summary.json"));
        assert_eq!(s["parameter_units"], serde_json::json!(["kg", "N·s/m", "N", "N"]), "{set:?}");
        let stdout = String::from_utf8_lossy(&out.stdout);
        let row = stdout.lines().find(|l| l.trim_start().starts_with("B ")).unwrap_or_else(|| panic!("{stdout}"));
        assert!(row.contains("N·s/m"), "{row}");
    }
    let out = run(&["simulate", "--set", "model.parameter_units=[\"kg\"]", "--quiet"], Duration::from_secs(30));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("model.parameter_units"), "{err}");
}
