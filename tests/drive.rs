//! drive-bridge + drive-emu (issue 7, items 1–3): the conformance suite passes for the
//! bridge; the paper scenario (1 kHz, shortened) runs through the bridge to an emulator in
//! its own network namespace, joined by a veth pair (loopback where namespaces cannot be
//! made: reported); injected emulator faults are reported by the bridge and end in a safe
//! state.
//!
//! Tolerance of the closed loop through the drive, against `simulate` on the same
//! scenario: the drive applies force in steps of 1 ‰ of rated (0.04 N with the default
//! units: 10 N/A × 4 A), its encoder has 0.1 µm increments, and the transport delays each
//! cycle by its round trip (tens of µs here, inside the period: the emulator integrates
//! exactly one period per cycle, so the delay costs deadline margin, not model error). The
//! force quantisation is a bounded input disturbance of ±0.02 N that the robust term
//! absorbs: tracking stays within the paper's 0.1 % claim (5e-4 m), which is asserted
//! whenever the run had < 2 % deadline misses and no safe stop, and with 20× the simulated
//! error as a second bound when, in addition, no command was missed more than twice in a
//! row (a command held over a longer stall is a model error of its own); measured:
//! 9.6e-6 m against simulate's 5.1e-6 m. On an overloaded machine the stack's own real-time loop
//! degrades with plant-sim just as much; the test then reports the numbers and asserts the
//! loop closed, the bounds stayed consistent and nothing was silently absorbed.

mod common;
use common::*;

use std::time::Duration;

#[test]
fn drive_bridge_with_the_emulator_conforms() {
    let _g = spin_lock();
    // a datagram answered too late on a loaded machine is a gap in k (counted by the
    // bridge, never hidden): the suite then fails its "consecutive k" row; such a run is
    // repeated (at most twice more), any other failure is final
    for attempt in 1..=3 {
        let dir = TempDir::new(&format!("drive-conf{attempt}"));
        let mut emu = DriveEmu::start(None, "127.0.0.1:0", &[], &dir.join("emu.json"));
        let prefix = prefix(&format!("drive_conf{attempt}"));
        let plant = format!("{} drive-bridge --drive {}", smiarc(), emu.addr);
        let out = run(
            &["conformance", "--plant", &plant, "--prefix", &prefix, "--out", dir.path().to_str().unwrap(), "--json"],
            Duration::from_secs(60),
        );
        kill_prefix(&prefix);
        emu.stop();
        let v = json(&out);
        let rep = read_json(&dir.join("plant.json"));
        eprintln!(
            "drive-bridge conformance (attempt {attempt}): cycle round trip {} (ns), datagrams lost {}",
            rep["cycle_round_trip"], rep["datagrams_lost"]
        );
        if out.status.success() {
            assert_eq!(v["passed"], true);
            // the drive's state in the samples: enabled while armed, disabled (controlled)
            // during the safe stop, never a fault
            let en = v["samples_drive_enabled"].as_u64().unwrap();
            assert!(en > 800 && en < v["samples"].as_u64().unwrap(), "{v:#}");
            assert_eq!(v["samples_drive_fault"], 0);
            assert_eq!(rep["drive_faults"], 0, "{rep:#}");
            assert!(rep["datagrams_sent"].as_u64().unwrap() > 1000);
            return;
        }
        // a late datagram's counted gap, or the host holding the suite or the bridge up for
        // more than 10 periods (the rows that time the answers then measured the host)
        let failed = failed_rows(&v);
        let again = bridge_conformance_retry(&v, &rep, "datagram");
        assert!(again.is_some() && attempt < 3, "drive-bridge does not conform: {failed:?}\n{v:#}\n{rep:#}");
        eprintln!("drive-bridge conformance: {} ({failed:?}); again", again.unwrap_or_default());
    }
}

#[test]
fn the_echo_holds_when_the_test_controller_is_held_up() {
    let _g = spin_lock();
    // the host holding up the controller side (here: SIGSTOP of the conformance process for
    // a few ms, six times, around the re-arm and the horizon phases) makes misses, safe
    // stops and late re-arms, and rows that depend on the controller's timing may fail;
    // what the bridge reports it applied must still be what the contract says it applies
    // (a re-arm on a missed period once applied an old command, issue 14)
    // a host stall longer than the drive's watchdog (50 periods) on top of the pauses faults
    // the drive: the echo is then checked on too few armed samples to pass; such a round
    // (no mismatch, a watchdog fault in the emulator's report) is reported and made again
    for (round, pause_ms) in [(1u64, [3u64, 6, 2, 5, 7, 4]), (2, [5, 2, 7, 3, 6, 4])] {
        for attempt in 1..=3 {
            let (report, emu) = held_up_run(round, attempt, &pause_ms);
            let echo = echo_row(&report);
            let no_mismatch = report["echo_mismatches"] == 0;
            let watchdog = emu["watchdog_faults"].as_u64().unwrap_or(0) >= 1;
            if echo["pass"] != true && no_mismatch && watchdog && attempt < 3 {
                eprintln!(
                    "HOST STALL: held-up conformance {round} run {attempt}: the drive's watchdog tripped ({}); again",
                    echo["detail"]
                );
                continue;
            }
            assert_eq!(echo["pass"], true, "{echo}\nemu {emu:#}");
            break;
        }
    }
}

/// The row "u_applied echoes the command applied" of a conformance report.
fn echo_row(report: &serde_json::Value) -> &serde_json::Value {
    conformance_row(report, "u_applied echoes the command applied")
}

/// One held-up conformance run: its report and the emulator's.
fn held_up_run(round: u64, attempt: u64, pause_ms: &[u64]) -> (serde_json::Value, serde_json::Value) {
    let dir = TempDir::new(&format!("drive-held{round}-{attempt}"));
    let mut emu = DriveEmu::start(None, "127.0.0.1:0", &[], &dir.join("emu.json"));
    let prefix = prefix(&format!("drive_held{round}_{attempt}"));
    let plant = format!("{} drive-bridge --drive {}", smiarc(), emu.addr);
    let out = dir.join("run");
    let conf =
        spawn(&["conformance", "--plant", &plant, "--prefix", &prefix, "--out", out.to_str().unwrap(), "--json"]);
    let pid = conf.id() as i32;
    std::thread::sleep(Duration::from_millis(550 + 60 * round));
    for &ms in pause_ms {
        unsafe { libc::kill(pid, libc::SIGSTOP) };
        std::thread::sleep(Duration::from_millis(ms));
        unsafe { libc::kill(pid, libc::SIGCONT) };
        std::thread::sleep(Duration::from_millis(10 + 3 * ms));
    }
    let o = wait_output(conf, Duration::from_secs(60), &["conformance"]);
    kill_prefix(&prefix);
    emu.stop();
    let v = json(&o);
    eprintln!(
        "held-up conformance {round} (run {attempt}): echo {} · failed rows {:?}",
        echo_row(&v)["detail"],
        failed_rows(&v)
    );
    (v, read_json(&dir.join("emu.json")))
}

/// Runs `smiarc run` with the bridge (and `bridge_flags`) to the emulator at `emu_addr`;
/// returns (summary, plant.json).
fn run_through_bridge_with(
    tag: &str,
    emu_addr: &str,
    bind: &str,
    scenario: &str,
    duration: &str,
    dir: &TempDir,
    bridge_flags: &str,
) -> (serde_json::Value, serde_json::Value) {
    let prefix = prefix(tag);
    let plant = format!("{} drive-bridge --drive {emu_addr} --bind {bind} {bridge_flags}", smiarc());
    let out = run(
        &[
            "run",
            "--scenario",
            scenario,
            "--duration",
            duration,
            "--prefix",
            &prefix,
            "--out",
            dir.path().to_str().unwrap(),
            "--trace-every",
            "0",
            "--plant-cmd",
            &plant,
        ],
        Duration::from_secs(90),
    );
    kill_prefix(&prefix);
    assert!(
        dir.join("summary.json").exists(),
        "no summary: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        std::fs::read_to_string(dir.join("plant.log")).unwrap_or_default()
    );
    (read_json(&dir.join("summary.json")), read_json(&dir.join("plant.json")))
}

#[test]
fn paper_scenario_through_the_bridge_to_an_emulator_in_a_network_namespace() {
    let _g = spin_lock();
    let dir = TempDir::new("drive-netns");
    let netns = match Netns::create() {
        Ok(n) => Some(n),
        Err(e) => {
            eprintln!("drive netns test: cannot create a network namespace ({e}): running over LOOPBACK instead");
            None
        }
    };
    let (listen, bind) = match &netns {
        Some(n) => (format!("{}:0", n.ns_ip), format!("{}:0", n.host_ip)),
        None => ("127.0.0.1:0".to_string(), "127.0.0.1:0".to_string()),
    };
    let mut emu = DriveEmu::start(netns.as_ref().map(|n| n.ns.as_str()), &listen, &[], &dir.join("emu.json"));
    // the shared test machine stalls for a few periods now and then: the bridge applies the
    // controller's horizon for up to the 15 ms budget before its safe stop, so such a stall
    // is not a safe stop that costs millimetres
    let (s, p) = run_through_bridge_with("drive_netns", &emu.addr, &bind, "paper-1khz", "6", &dir, "");
    emu.stop();
    let e = read_json(&dir.join("emu.json"));
    let transport = if netns.is_some() { "veth pair between network namespaces" } else { "loopback" };
    let steps = p["steps_planned"].as_u64().unwrap();
    let misses = s["deadline_misses"].as_u64().unwrap();
    eprintln!(
        "through the drive over {transport}: max|e| last 2 s {:.3e} m (simulate: 5.1e-6), rms {:.3e}, {} deadline misses, {} safe stops, width/initial {}, drive cycle round trip {}, datagrams sent {} lost {}",
        s["max_abs_error_last2s"].as_f64().unwrap(),
        s["rms_error_last2s"].as_f64().unwrap(),
        misses,
        s["safe_stops"],
        s["width_ratio_final"],
        p["cycle_round_trip"],
        p["datagrams_sent"],
        p["datagrams_lost"]
    );
    // the loop closed: the drive was enabled, cycled every period, the stack answered
    assert!(p["enable_cycles"].as_u64().unwrap() >= 3);
    assert!(p["samples_published"].as_u64().unwrap() >= steps * 95 / 100, "{p:#}");
    assert!(p["commands_received"].as_u64().unwrap() >= steps / 4, "{p:#}");
    // no drive fault, unless a host stall took the bridge past the drive's watchdog (the
    // emulator counted it and the bridge reported 0x8130, nothing else)
    let stalled = watchdog_stall(&p, &e, &[]);
    if !stalled {
        assert_eq!(p["drive_faults"], 0, "{p:#}");
        assert_eq!(e["watchdog_faults"], 0, "{e:#}");
    }
    // nothing silently absorbed: every cycle the bridge sent was answered or counted lost
    let sent = p["datagrams_sent"].as_u64().unwrap();
    let answered = p["answers_received"].as_u64().unwrap();
    let lost = p["datagrams_lost"].as_u64().unwrap();
    assert!(answered + lost >= sent - 1 && answered + lost <= sent, "sent {sent} answered {answered} lost {lost}");
    assert_eq!(e["datagrams_received"].as_u64().unwrap(), sent, "{e:#}");
    assert_eq!(
        p["samples_skipped_feedback_lost"].as_u64().unwrap() + p["samples_published"].as_u64().unwrap(),
        steps,
        "every sample is published or counted as skipped"
    );
    // bounds: consistent (θ inside ρ̂ throughout) and identified
    assert_eq!(s["theta_inside_bounds_always"], true);
    assert!(s["obe_updates"].as_u64().unwrap() > 20);
    let wr = s["width_ratio_final"].as_array().unwrap();
    assert!(wr[0].as_f64().unwrap() < 0.05, "M width {}", wr[0]);
    // tracking as in simulation, where the run was a healthy real-time run (< 2 % deadline
    // misses and no safe stop: u = 0 for even a few periods costs millimetres)
    let safe_stops = s["safe_stops"].as_u64().unwrap();
    let stall = s["max_consecutive_misses"].as_u64().unwrap();
    let e2 = s["max_abs_error_last2s"].as_f64().unwrap();
    if misses * 50 < steps && safe_stops == 0 {
        // the paper's claim, even with commands held over a stall of up to 10 periods
        assert!(e2 <= 5e-4, "max|e| last 2 s = {e2}");
    }
    if misses * 50 < steps && safe_stops == 0 && stall <= 2 {
        let sc = smiarc_contract::load_scenario("paper-1khz", &["duration_s=6".to_string()]).unwrap();
        let sim_dir = TempDir::new("drive-netns-sim");
        let sim = smiarc::simulate::simulate(
            &sc,
            smiarc_controller::ControllerKind::SmiArc,
            sim_dir.path(),
            &smiarc::record::Recording::every(0),
        )
        .unwrap();
        let bound = (20.0 * sim.max_abs_error_last2s.unwrap()).min(5e-4);
        assert!(e2 <= bound, "max|e| last 2 s = {e2}, simulate {}, bound {bound}", sim.max_abs_error_last2s.unwrap());
    } else {
        eprintln!(
            "drive netns test: {misses} deadline misses, {safe_stops} safe stops, stalls of up to {stall} periods in {steps}: tracking not compared with simulate"
        );
    }
    // end: the drive disabled in order; or, where a host stall took the bridge past the
    // drive's watchdog (both sides say so), the drive's own state: in fault, not reset
    if stalled {
        eprintln!("HOST STALL: drive netns test: the host held the bridge past the drive's watchdog (0x8130)");
        assert_eq!(p["final_drive_state"], "fault", "{p:#}");
    } else {
        assert_eq!(p["final_drive_state"], "switch on disabled", "{p:#}\nemu {e:#}");
    }
    drop(netns);
}

fn fault_run(tag: &str, emu_flags: &[&str]) -> (serde_json::Value, serde_json::Value, serde_json::Value) {
    fault_run_with(tag, emu_flags, "")
}

fn fault_run_with(
    tag: &str,
    emu_flags: &[&str],
    bridge_flags: &str,
) -> (serde_json::Value, serde_json::Value, serde_json::Value) {
    let dir = TempDir::new(tag);
    let mut emu = DriveEmu::start(None, "127.0.0.1:0", emu_flags, &dir.join("emu.json"));
    let (s, p) = run_through_bridge_with(tag, &emu.addr, "127.0.0.1:0", "paper-1khz", "3", &dir, bridge_flags);
    emu.stop();
    let e = read_json(&dir.join("emu.json"));
    (s, p, e)
}

/// The drive's watchdog (50 periods without a cycle) tripped: the host held the bridge
/// that long. Proven by both sides: the emulator counted a watchdog fault and the bridge
/// reported 0x8130 (and no other code beside the `expected` ones).
fn watchdog_stall(p: &serde_json::Value, e: &serde_json::Value, expected: &[&str]) -> bool {
    let codes: Vec<&str> =
        p["error_codes"].as_array().map(|a| a.iter().filter_map(|c| c.as_str()).collect()).unwrap_or_default();
    let watchdog = e["watchdog_faults"].as_u64().unwrap_or(0) >= 1 && codes.contains(&"0x8130");
    watchdog && codes.iter().all(|c| *c == "0x8130" || expected.contains(c))
}

/// An injected-fault run, made again (at most 3 runs) when a host stall tripped the drive's
/// watchdog on top of the injected fault (reported, as the drop test does): the run then
/// tests the watchdog, not the fault's own path to a safe state.
fn fault_run_without_stall(
    tag: &str,
    emu_flags: &[&str],
    bridge_flags: &str,
    expected: &[&str],
) -> (serde_json::Value, serde_json::Value, serde_json::Value) {
    for attempt in 1..=3 {
        let (s, p, e) = fault_run_with(&format!("{tag}{attempt}"), emu_flags, bridge_flags);
        if !watchdog_stall(&p, &e, expected) {
            return (s, p, e);
        }
        assert!(attempt < 3, "three runs, each stalled past the drive's watchdog: {p:#}\n{e:#}");
        eprintln!(
            "HOST STALL: {tag} run {attempt}: the host held the bridge past the drive's watchdog (0x8130); again"
        );
    }
    unreachable!()
}

#[test]
fn lost_datagrams_are_counted_and_the_stack_sees_the_gaps() {
    let _g = spin_lock();
    let (s, p, e) = fault_run("drive_drop", &["--drop-every", "100", "--drop-from", "200"]);
    let dropped = e["datagrams_dropped_injected"].as_u64().unwrap();
    assert!(dropped >= 20, "{e:#}");
    // every injected drop is a lost datagram at the bridge (late answers count there too)
    assert!(p["datagrams_lost"].as_u64().unwrap() >= dropped, "bridge {p:#}\nemu {e:#}");
    assert!(p["samples_skipped_feedback_lost"].as_u64().unwrap() >= dropped - 5, "{p:#}");
    // the stack saw them as gaps in k (identifier restarts its filters), not as data
    assert!(s["samples_lost"].as_u64().unwrap() > 0, "{s:#}");
    // no drive fault from the drops themselves; a stall of the shared machine longer than
    // the drive's watchdog (50 periods) faults the drive, reported as such
    if p["drive_faults"] != 0 {
        assert_eq!(p["error_codes"], serde_json::json!(["0x8130"]), "{p:#}");
        assert!(e["watchdog_faults"].as_u64().unwrap() >= 1, "{e:#}");
        eprintln!("drive drop test: a machine stall tripped the drive's watchdog (reported: 0x8130)");
    } else {
        assert_eq!(p["final_drive_state"], "switch on disabled", "{p:#}");
    }
}

#[test]
fn an_encoder_glitch_is_a_drive_fault_the_bridge_safe_stops_and_stays_stopped() {
    let _g = spin_lock();
    let (_s, p, e) = fault_run_without_stall("drive_glitch", &["--glitch-at", "1500"], "", &[]);
    assert_eq!(e["encoder_glitches"], 1, "{e:#}");
    assert_eq!(p["encoder_faults"], 1, "{p:#}");
    assert!(p["samples_skipped_encoder"].as_u64().unwrap() >= 1, "the glitched sample is not published");
    assert!(p["safe_stops"].as_u64().unwrap() >= 1);
    // no re-arm while the fault is latched (no --fault-reset): torque 0 to the end
    let periods = p["periods_in_safe_stop"].as_u64().unwrap();
    assert!(periods >= 1000, "safe-stopped for {periods} periods only: {p:#}");
    assert_eq!(p["final_drive_state"], "switch on disabled", "{p:#}\n{e:#}");
}

#[test]
fn an_over_current_trip_safe_stops_and_is_not_reset_unless_told() {
    let _g = spin_lock();
    let (_s, p, e) = fault_run_without_stall("drive_trip", &["--trip-at", "1500"], "", &["0x2310"]);
    assert_eq!(e["trips"], 1, "{e:#}");
    assert_eq!(p["drive_faults"], 1, "{p:#}");
    assert!(p["error_codes"].as_array().unwrap().iter().any(|c| c == "0x2310"), "{p:#}");
    assert!(p["safe_stops"].as_u64().unwrap() >= 1);
    assert_eq!(p["fault_resets_sent"], 0, "a fault is reset only when told");
    assert!(p["periods_in_safe_stop"].as_u64().unwrap() >= 1000, "{p:#}");
    // the drive is still in fault at the end: nothing moved it again
    assert_eq!(e["final_state"], "fault", "{e:#}");
    assert_eq!(e["final_error_code"], "0x2310");
}

#[test]
fn with_fault_reset_a_trip_is_reset_and_the_controller_re_arms_the_drive() {
    let _g = spin_lock();
    let (_s, p, e) = fault_run_without_stall("drive_reset", &["--trip-at", "1500"], "--fault-reset", &["0x2310"]);
    assert_eq!(e["trips"], 1, "{e:#}");
    assert_eq!(p["drive_faults"], 1, "{p:#}");
    assert!(p["fault_resets_sent"].as_u64().unwrap() >= 1, "{p:#}");
    assert!(e["faults_reset"].as_u64().unwrap() >= 1, "{e:#}");
    // the bridge stayed safe-stopped until the controller re-armed it (ARM_REQUEST)
    assert!(p["safe_stops"].as_u64().unwrap() >= 1);
    assert!(p["rearms"].as_u64().unwrap() >= 1, "{p:#}");
    // and ended with the drive disabled in order, not in fault
    assert_eq!(e["final_state"], "switch on disabled", "{e:#}");
    assert_eq!(p["final_drive_state"], "switch on disabled");
}
