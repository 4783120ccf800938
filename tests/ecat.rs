//! drive-bridge as an EtherCAT master (ethercrab) against the emulated EtherCAT CiA 402
//! drive (`smiarc ecat-emu`) across a veth pair into a network namespace (issue 14): the
//! conformance suite, the paper scenario tracking as in `simulate`, lost frames and wrong
//! working counters counted and seen as gaps, the SM watchdog, link down. Raw EtherCAT
//! frames cannot go over loopback: where a namespace cannot be made, every test fails
//! (under `CI=true`, which runs as root, that is a broken set-up); outside CI,
//! `SMIARC_ALLOW_NO_NETNS=1` makes them say NOT RUN and list themselves as not proven
//! instead (docs/testing.md). The emulator's protocol is also tested in-process by
//! smiarc-drive's unit tests, against ethercrab's own code.

mod common;
use common::*;

use std::time::Duration;

/// The test's namespace ([`Netns::required`]): under `CI=true` a namespace that cannot be
/// made fails the test; outside CI too, unless `SMIARC_ALLOW_NO_NETNS=1` (then NOT RUN,
/// listed).
fn netns(test: &str) -> Option<Netns> {
    Netns::required(&format!("{test} (tests/ecat.rs)"))
}

fn bridge(n: &Netns, flags: &str) -> String {
    format!("{} drive-bridge --ethercat {} {flags}", smiarc(), n.veth)
}

fn rtt(p: &serde_json::Value) -> String {
    let r = &p["cycle_round_trip"];
    format!("p50 {} ns, p99 {} ns, max {} ns (n = {})", r["p50"], r["p99"], r["max"], r["count"])
}

#[test]
fn conformance_passes_for_the_ethercat_bridge() {
    let _g = spin_lock();
    let Some(n) = netns("ethercat conformance") else { return };
    // a frame answered too late on a loaded machine is a counted gap in k: the suite then
    // fails its "consecutive k" row; such a run, or one the host held up past 10 periods,
    // is spoiled (at most 3 runs)
    let Some((v, p)) =
        attempts("the EtherCAT bridge conforms (tests/ecat.rs)", 3, |attempt| conformance_once(&n, attempt))
    else {
        return;
    };
    assert_eq!(v["passed"], true);
    let en = v["samples_drive_enabled"].as_u64().unwrap();
    assert!(en > 800 && en < v["samples"].as_u64().unwrap(), "{v:#}");
    assert_eq!(v["samples_drive_fault"], 0);
    assert_eq!(p["drive_faults"], 0, "{p:#}");
    assert_eq!(p["wkc_errors"], 0, "{p:#}");
    assert!(p["frames_sent"].as_u64().unwrap() > 1000, "{p:#}");
    assert!(p["cycle_round_trip"]["count"].as_u64().unwrap() > 1000);
}

/// One conformance run of the EtherCAT bridge: what holds whatever the host did (the
/// CiA 402 set-up, the AL states) is asserted; (report, plant.json) when it passed.
fn conformance_once(n: &Netns, attempt: u32) -> Attempt<(serde_json::Value, serde_json::Value)> {
    let dir = TempDir::new(&format!("ecat-conf{attempt}"));
    let mut emu = EcatEmu::start(n, &[], &dir.join("emu.json"));
    let prefix = prefix(&format!("ecat_conf{attempt}"));
    let _r = Reaper(prefix.clone());
    let d = dir.path().to_str().unwrap();
    let out = run(
        &["conformance", "--plant", &bridge(n, ""), "--prefix", &prefix, "--out", d, "--json"],
        Duration::from_secs(60),
    );
    emu.stop();
    let v = json(&out);
    let p = read_json(&dir.join("plant.json"));
    let e = read_json(&dir.join("emu.json"));
    eprintln!(
        "ethercat conformance (attempt {attempt}): cycle round trip {}, cycles lost {}",
        rtt(&p),
        p["datagrams_lost"]
    );
    // the start-up did the CiA 402 set-up by SDO in PRE-OP, and the drive went to OP
    assert_eq!(p["link"], "ethercat", "{p:#}");
    let written: Vec<String> = serde_json::from_value(e["sdo_written"].clone()).unwrap();
    for w in ["0x6060:0 = 0xA", "0x60C2:1 = 0x1", "0x1C12:1 = 0x1600", "0x1A00:6 = 0x60770010", "0x1C13:0 = 0x1"] {
        assert!(written.iter().any(|x| x == w), "{w} not written: {written:?}");
    }
    assert_eq!(e["sdo_aborts"], 0, "{e:#}");
    assert!(e["al_transitions"].as_u64().unwrap() >= 4, "INIT → PRE-OP → SAFE-OP → OP → INIT: {e:#}");
    assert_eq!(e["al_state"], "INIT", "the bridge's ordered stop: {e:#}");
    if out.status.success() {
        return Attempt::Proven((v, p));
    }
    let failed = failed_rows(&v);
    let again = bridge_conformance_retry(&v, &p, "frame");
    Attempt::Spoiled(again.unwrap_or_else(|| panic!("the EtherCAT bridge does not conform: {failed:?}\n{v:#}\n{p:#}")))
}

/// `smiarc run` of `scenario` for `secs` with the EtherCAT bridge; (summary, plant.json,
/// emulator report).
fn run_stack(
    n: &Netns,
    tag: &str,
    secs: &str,
    emu_flags: &[&str],
    during: impl FnOnce(&str),
) -> (serde_json::Value, serde_json::Value, serde_json::Value) {
    let dir = TempDir::new(tag);
    let mut emu = EcatEmu::start(n, emu_flags, &dir.join("emu.json"));
    let prefix = prefix(tag);
    let _r = Reaper(prefix.clone());
    let plant = bridge(n, "");
    let d = dir.path().to_str().unwrap();
    let args = [
        "run",
        "--scenario",
        "paper-1khz",
        "--duration",
        secs,
        "--prefix",
        &prefix,
        "--out",
        d,
        "--trace-every",
        "0",
        "--plant-cmd",
        &plant,
    ];
    let child = spawn(&args);
    during(&prefix);
    let out = wait_output(child, Duration::from_secs(90), &args);
    emu.stop();
    assert!(
        dir.join("summary.json").exists(),
        "no summary: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        std::fs::read_to_string(dir.join("plant.log")).unwrap_or_default()
    );
    eprintln!("--- {tag}: plant.log\n{}", std::fs::read_to_string(dir.join("plant.log")).unwrap_or_default());
    (read_json(&dir.join("summary.json")), read_json(&dir.join("plant.json")), read_json(&dir.join("emu.json")))
}

fn simulate_max_e_last2s(secs: &str) -> f64 {
    let sc = smiarc_contract::load_scenario("paper-1khz", &[format!("duration_s={secs}")]).unwrap();
    let dir = TempDir::new("ecat-sim");
    let sim = smiarc::simulate::simulate(
        &sc,
        smiarc_controller::ControllerKind::SmiArc,
        dir.path(),
        &smiarc::record::Recording::every(0),
    )
    .unwrap();
    sim.max_abs_error_last2s.unwrap()
}

#[test]
fn the_paper_scenario_through_ethercat_tracks_as_in_simulation() {
    let _g = spin_lock();
    let Some(n) = netns("ethercat paper-1khz") else { return };
    let sim = simulate_max_e_last2s("6");
    // the acceptance holds for a run without a safe stop; a noisy host can stall the
    // stack into one (a supervision stop after a silence beyond the budget), or stall the
    // master past the drive's SM watchdog (the emulator's trip count): such a run is
    // spoiled, at most 3 runs, and one must meet the claim
    let claim = "the paper scenario through EtherCAT tracks as in simulation (tests/ecat.rs)";
    attempts(claim, 3, |attempt| paper_once(&n, attempt, sim));
}

/// One run of [`the_paper_scenario_through_ethercat_tracks_as_in_simulation`].
fn paper_once(n: &Netns, attempt: u32, sim: f64) -> Attempt<()> {
    let (s, p, e) = run_stack(n, &format!("ecat_paper{attempt}"), "6", &[], |_| {});
    let e2 = s["max_abs_error_last2s"].as_f64().unwrap();
    eprintln!(
        "through EtherCAT over a veth pair (run {attempt}): max|e| last 2 s {e2:.3e} m (simulate {sim:.3e}, ×{:.2}), {} deadline misses, {} safe stops, cycle round trip {}, frames sent {} lost {} wrong WKC {}",
        e2 / sim,
        s["deadline_misses"],
        s["safe_stops"],
        rtt(&p),
        p["frames_sent"],
        p["datagrams_lost"],
        p["wkc_errors"]
    );
    assert_eq!(s["theta_inside_bounds_always"], true);
    assert_eq!(e["drive"]["trips"], 0);
    if e["sm_watchdog_trips"] != 0 {
        // the drive faulted and the bridge safe-stopped for good, as it must (its own test
        // is frames_stopped_longer_than_the_watchdog_…)
        assert!(p["drive_faults"].as_u64().unwrap() >= 1, "a watchdog trip is a drive fault: {p:#}");
        return Attempt::Spoiled(format!(
            "the drive's SM watchdog: {} trips in the emulator's report",
            e["sm_watchdog_trips"]
        ));
    }
    // the loop closed through the drive, whatever else the host did
    let steps = p["steps_planned"].as_u64().unwrap();
    assert!(p["samples_published"].as_u64().unwrap() >= steps * 9 / 10, "{p:#}");
    assert_eq!(
        p["samples_skipped_feedback_lost"].as_u64().unwrap() + p["samples_published"].as_u64().unwrap(),
        steps,
        "every sample is published or counted as skipped"
    );
    if s["safe_stops"] != 0 {
        return Attempt::Spoiled(
            supervision_stall(&s).unwrap_or_else(|| panic!("a safe stop without a host stall: {s:#}\n{p:#}")),
        );
    }
    assert_eq!(p["drive_faults"], 0, "{p:#}");
    assert!(e2 <= 3.0 * sim, "max|e| last 2 s = {e2} > 3 × simulate's {sim}");
    assert_eq!(p["final_drive_state"], "switch on disabled", "{p:#}");
    Attempt::Proven(())
}

#[test]
fn lost_frames_and_wrong_working_counters_are_counted_and_seen_as_gaps() {
    let _g = spin_lock();
    let Some(n) = netns("ethercat lost frames") else { return };
    let flags = ["--drop-every", "100", "--drop-from", "200", "--wkc-every", "150", "--wkc-from", "300"];
    let (s, p, e) = run_stack(&n, "ecat_drop", "3", &flags, |_| {});
    let dropped = e["frames_dropped_injected"].as_u64().unwrap();
    let wrong = e["wkc_errors_injected"].as_u64().unwrap();
    eprintln!(
        "ethercat faults: emulator dropped {dropped}, wrong WKC {wrong}; bridge lost {}, wrong WKC {}, unmatched {}",
        p["datagrams_lost"], p["wkc_errors"], p["frames_unmatched"]
    );
    // 3000 frames: lost every 100th from 200 (28), a wrong WKC every 150th from 300 where
    // none is lost (9); fewer where a stall of the host ended the run's frames early
    assert!(dropped >= 10 && wrong >= 3, "{e:#}");
    // every lost frame is a lost cycle at the bridge; every wrong WKC is one too (counted
    // as such unless its frame came back after the next cycle: then unmatched)
    assert!(p["datagrams_lost"].as_u64().unwrap() >= dropped, "{p:#}");
    let wkc = p["wkc_errors"].as_u64().unwrap();
    assert!(wkc <= wrong && wkc + p["frames_unmatched"].as_u64().unwrap() >= wrong, "bridge {p:#}\nemu {e:#}");
    // none of them became a sample: the stack saw gaps in k
    assert!(p["samples_skipped_feedback_lost"].as_u64().unwrap() >= dropped + wrong - 5, "{p:#}");
    assert!(s["samples_lost"].as_u64().unwrap() >= dropped, "{s:#}");
    // the lost frames alone never trip the drive's watchdog (100 ms); a stall of the
    // shared machine that long does, and is then reported as a device fault
    if e["sm_watchdog_trips"] != 0 {
        assert!(p["device_fault"].as_str().unwrap_or("").contains("SAFE-OP"), "{p:#}");
        eprintln!("ethercat faults: a stall of the host tripped the drive's SM watchdog (reported)");
    } else {
        assert_eq!(p["drive_faults"], 0, "{p:#}");
    }
}

/// SIGSTOP/SIGCONT of the prefix's drive-bridge for `ms` (a stalled master: no frames).
fn stall_bridge(prefix: &str, after: Duration, ms: u64) {
    std::thread::sleep(after);
    let pids = pids_of(prefix, "drive-bridge");
    assert_eq!(pids.len(), 1, "the bridge of {prefix}: {pids:?}");
    // SAFETY: plain kill(2) of a process this test started.
    unsafe { libc::kill(pids[0], libc::SIGSTOP) };
    std::thread::sleep(Duration::from_millis(ms));
    unsafe { libc::kill(pids[0], libc::SIGCONT) };
}

#[test]
fn frames_stopped_longer_than_the_watchdog_fault_the_drive_and_the_bridge_stays_stopped() {
    let _g = spin_lock();
    let Some(n) = netns("ethercat watchdog") else { return };
    // the drive's watchdog at 30 ms here and the master stalled for 60 ms: with the default
    // 100 ms watchdog the stall would also be one of the controller's plant outages (over
    // 100 ms without a sample), and this test watches the drive's fault alone
    let (s, p, e) = run_stack(&n, "ecat_wd", "4", &["--sm-watchdog-ms", "30"], |pre| {
        stall_bridge(pre, Duration::from_millis(2500), 60)
    });
    eprintln!(
        "ethercat watchdog: emulator {} / bridge {:?}, errors {}",
        e["al_errors"], p["device_fault"], p["error_codes"]
    );
    // the drive: SM watchdog → SAFE-OP + 0x001B, the power stage off with 0x8130
    assert_eq!(e["sm_watchdog_trips"], 1, "{e:#}");
    assert!(e["al_errors"].as_array().unwrap().iter().any(|c| c == "0x001B"), "{e:#}");
    assert_eq!(e["drive"]["watchdog_faults"], 1, "{e:#}");
    // the bridge: a drive fault, a safe stop, and stopped to the end (no reset asked)
    assert!(p["device_fault"].as_str().unwrap_or("").contains("SAFE-OP"), "{p:#}");
    assert!(p["drive_faults"].as_u64().unwrap() >= 1, "{p:#}");
    assert!(p["safe_stops"].as_u64().unwrap() >= 1, "{p:#}");
    // no re-arm after the last safe stop (an earlier one, a stall of the host, may have been)
    assert!(p["rearms"].as_u64().unwrap() < p["safe_stops"].as_u64().unwrap(), "{p:#}");
    assert_eq!(p["fault_resets_sent"], 0, "{p:#}");
    assert!(p["periods_in_safe_stop"].as_u64().unwrap() >= 1000, "{p:#}");
    assert_eq!(e["final_state"], "fault", "{e:#}");
    // the run names it (issue 32): a device fault with the drive's AL status code, and the
    // run is faulted, never ok
    let faults: Vec<&serde_json::Value> =
        s["events"].as_array().unwrap().iter().filter(|f| f["kind"] == "plant_fault").collect();
    let device = faults.iter().find(|f| f["fault"] == "device").unwrap_or_else(|| panic!("{s:#}"));
    assert_eq!(device["code"], "0x001B", "the AL status code of an SM watchdog: {device}");
    assert!(device["text"].as_str().unwrap().contains("SAFE-OP"), "{device}");
    // and the drive's own fault after it, with its code: a device fault first does not hide it
    assert!(faults.iter().any(|f| f["fault"] == "drive" && f["code"] == "0x8130"), "{s:#}");
    assert_eq!(s["status"], "faulted", "{s:#}");
}

#[test]
fn link_down_safe_stops_within_the_budget() {
    let _g = spin_lock();
    let Some(n) = netns("ethercat link down") else { return };
    // 60 ms down: longer than the bridge's budget (15 ms), shorter than the drive's
    // watchdog (100 ms) and the controller's outage limit (100 ms): the bridge stops,
    // and once frames come back the controller re-arms it
    let (s, p, e) = run_stack(&n, "ecat_link", "4", &["--link-down-at", "2.0", "--link-down-for", "0.06"], |_| {});
    let sc = smiarc_contract::load_scenario("paper-1khz", &[]).unwrap();
    let budget = sc.supervision.budget_periods(sc.rates.control_period_s);
    eprintln!(
        "ethercat link down: periods to safe stop {} (budget {budget}), budget exhaustions {}, safe stops {}, re-arms {}, drive {}",
        p["periods_to_safe_stop"], p["budget_exhaustions"], s["safe_stops"], p["rearms"], e["final_state"]
    );
    assert_eq!(e["link_downs_injected"], 1, "{e:#}");
    // the link's silence ran out of the budget: a safe stop after budget + 1 missed
    // periods (a stall of the host may have made others before, never later ones)
    let stops: Vec<u64> = serde_json::from_value(p["periods_to_safe_stop"].clone()).unwrap();
    assert!(p["budget_exhaustions"].as_u64().unwrap() >= 1, "{p:#}");
    assert!(stops.contains(&(budget + 1)), "safe stops after {stops:?} periods, budget {budget}: {p:#}");
    assert!(stops.iter().all(|&k| k <= budget + 1), "{stops:?}");
    // degrade, then recover: the frames came back, the drive kept its state, re-armed
    if e["sm_watchdog_trips"] == 0 && p["completed"] == true {
        assert!(p["rearms"].as_u64().unwrap() >= 1, "{p:#}");
        assert_eq!(p["drive_faults"], 0, "{p:#}");
    } else {
        eprintln!("ethercat link down: the host stalled past the watchdog as well, or the run did not complete");
    }
}
