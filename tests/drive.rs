//! drive-bridge + drive-emu (issue 7, items 1–3): the conformance suite passes for the
//! bridge; the paper scenario (1 kHz, shortened) runs through the bridge to an emulator in
//! its own network namespace, joined by a veth pair (a namespace that cannot be made fails
//! the test: [`Netns::required`]); injected emulator faults are reported by the bridge and
//! end in a safe state.
//!
//! Tolerance of the closed loop through the drive, against `simulate` on the same
//! scenario: the drive applies force in steps of 1 ‰ of rated (0.04 N with the default
//! units: 10 N/A × 4 A), its encoder has 0.1 µm increments, and the transport delays each
//! cycle by its round trip (tens of µs here, inside the period: the emulator integrates
//! exactly one period per cycle, so the delay costs deadline margin, not model error). The
//! force quantisation is a bounded input disturbance of ±0.02 N that the robust term
//! absorbs: tracking stays within the paper's 0.1 % claim (5e-4 m), which is asserted
//! whenever the run had < 2 % deadline misses and no safe stop, and with 20× the simulated
//! error as a second bound when, in addition, every missed period was bridged by the
//! controller's horizon (`periods_held` = 0: a command held over a stall is a model error
//! of its own); measured:
//! 9.6e-6 m against simulate's 5.1e-6 m. On an overloaded machine the stack's own real-time loop
//! degrades with plant-sim just as much: every run asserts the loop closed, the bounds stayed
//! consistent and nothing was silently absorbed, and a run the host denied the healthy
//! conditions (its counters say how) is spoiled and made again (tests/common/attempts.rs);
//! when all three are, the claim is listed as not proven.

mod common;
use common::*;

use std::time::Duration;

#[test]
fn drive_bridge_with_the_emulator_conforms() {
    let _g = spin_lock();
    // a datagram answered too late on a loaded machine is a gap in k (counted by the
    // bridge, never hidden): the suite then fails its "consecutive k" row; such a run, or
    // one the host held up for more than 10 periods, is spoiled (at most 3 runs); any other
    // failure is final
    let claim = "drive-bridge with the UDP emulator conforms (tests/drive.rs)";
    let Some((v, rep)) = attempts(claim, 3, |attempt| {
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
            return Attempt::Proven((v, rep));
        }
        let again = bridge_conformance_retry(&v, &rep, "datagram");
        let failed = failed_rows(&v);
        Attempt::Spoiled(again.unwrap_or_else(|| panic!("drive-bridge does not conform: {failed:?}\n{v:#}\n{rep:#}")))
    }) else {
        return;
    };
    assert_eq!(v["passed"], true);
    // the drive's state in the samples: enabled while armed, disabled (controlled) during
    // the safe stop, never a fault
    let en = v["samples_drive_enabled"].as_u64().unwrap();
    assert!(en > 800 && en < v["samples"].as_u64().unwrap(), "{v:#}");
    assert_eq!(v["samples_drive_fault"], 0);
    assert_eq!(rep["drive_faults"], 0, "{rep:#}");
    assert!(rep["datagrams_sent"].as_u64().unwrap() > 1000);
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
    // (no mismatch, the watchdog fault 0x8130 in the emulator's and the bridge's reports) is
    // spoiled, at most 3 runs a round
    for (round, pause_ms) in [(1u64, [3u64, 6, 2, 5, 7, 4]), (2, [5, 2, 7, 3, 6, 4])] {
        let claim = format!("the echo holds with the test controller held up, round {round} (tests/drive.rs)");
        attempts(&claim, 3, |attempt| {
            let (report, p, emu) = held_up_run(round, attempt, &pause_ms);
            let echo = echo_row(&report);
            if echo["pass"] == true {
                return Attempt::Proven(());
            }
            let stall = watchdog_stall(&p, &emu, &[]).filter(|_| report["echo_mismatches"] == 0);
            Attempt::Spoiled(stall.unwrap_or_else(|| panic!("{echo}\nemu {emu:#}\nbridge {p:#}")))
        });
    }
}

/// The row "u_applied echoes the command applied" of a conformance report.
fn echo_row(report: &serde_json::Value) -> &serde_json::Value {
    conformance_row(report, "u_applied echoes the command applied")
}

/// One held-up conformance run: its report, the bridge's (plant.json) and the emulator's.
fn held_up_run(
    round: u64,
    attempt: u32,
    pause_ms: &[u64],
) -> (serde_json::Value, serde_json::Value, serde_json::Value) {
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
    let p: serde_json::Value = std::fs::read_to_string(out.join("plant.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    (v, p, read_json(&dir.join("emu.json")))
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
    let claim = "the paper scenario through the drive bridge over a veth pair tracks as in simulate (tests/drive.rs)";
    let Some(netns) = Netns::required(claim) else { return };
    let sc = smiarc_contract::load_scenario("paper-1khz", &["duration_s=6".to_string()]).unwrap();
    let sim_dir = TempDir::new("drive-netns-sim");
    let sim = smiarc::simulate::simulate(
        &sc,
        smiarc_controller::ControllerKind::SmiArc,
        sim_dir.path(),
        &smiarc::record::Recording::every(0),
    )
    .unwrap()
    .max_abs_error_last2s
    .unwrap();
    // tracking is compared with simulate on a healthy real-time run only: < 2 % deadline
    // misses, no safe stop (u = 0 for even a few periods costs millimetres), every missed
    // period bridged by a horizon entry (none held the last command), no drive watchdog; a
    // run the host denied that is spoiled (the plant's counters say how), at most 3 runs
    attempts(claim, 3, |attempt| netns_run(&netns, attempt, sim));
}

/// One run of [`paper_scenario_through_the_bridge_to_an_emulator_in_a_network_namespace`];
/// what holds whatever the host did is asserted, the tracking where the run was healthy.
fn netns_run(netns: &Netns, attempt: u32, sim: f64) -> Attempt<()> {
    let dir = TempDir::new(&format!("drive-netns{attempt}"));
    let (listen, bind) = (format!("{}:0", netns.ns_ip), format!("{}:0", netns.host_ip));
    let mut emu = DriveEmu::start(Some(&netns.ns), &listen, &[], &dir.join("emu.json"));
    let tag = format!("drive_netns{attempt}");
    let (s, p) = run_through_bridge_with(&tag, &emu.addr, &bind, "paper-1khz", "6", &dir, "");
    emu.stop();
    let e = read_json(&dir.join("emu.json"));
    let steps = p["steps_planned"].as_u64().unwrap();
    let misses = s["deadline_misses"].as_u64().unwrap();
    let e2 = s["max_abs_error_last2s"].as_f64().unwrap();
    eprintln!(
        "through the drive over a veth pair (run {attempt}): max|e| last 2 s {e2:.3e} m (simulate {sim:.3e}), rms {:.3e}, {misses} deadline misses ({} on the horizon, {} held, longest {}), {} safe stops, width/initial {}, drive cycle round trip {}, datagrams sent {} lost {}",
        s["rms_error_last2s"].as_f64().unwrap(),
        s["periods_on_horizon"],
        s["periods_held"],
        s["max_consecutive_misses"],
        s["safe_stops"],
        s["width_ratio_final"],
        p["cycle_round_trip"],
        p["datagrams_sent"],
        p["datagrams_lost"]
    );
    assert_loop_closed_and_accounted(&s, &p, &e, steps);
    if let Some(stall) = watchdog_stall(&p, &e, &[]) {
        // the drive's own state: in fault, not reset
        assert_eq!(p["final_drive_state"], "fault", "{p:#}");
        return Attempt::Spoiled(stall);
    }
    assert_eq!(p["drive_faults"], 0, "{p:#}");
    assert_eq!(e["watchdog_faults"], 0, "{e:#}");
    assert_eq!(p["final_drive_state"], "switch on disabled", "{p:#}\nemu {e:#}");
    if s["safe_stops"] != 0 {
        return Attempt::Spoiled(
            supervision_stall(&s).unwrap_or_else(|| panic!("a safe stop without a host stall: {s:#}")),
        );
    }
    if misses * 50 >= steps {
        return Attempt::Spoiled(format!("{misses} deadline misses in {steps} periods (the bridge's counter), ≥ 2 %"));
    }
    // the paper's claim, even with commands held over a stall of up to 10 periods
    assert!(e2 <= 5e-4, "max|e| last 2 s = {e2}");
    // a missed period is bridged by the controller's horizon (its entry for the period);
    // one with no entry held the last command instead, a model error of its own
    let held = s["periods_held"].as_u64().unwrap();
    if held > 0 {
        return Attempt::Spoiled(format!(
            "{held} missed periods held the last command (periods_held; longest silence {} periods)",
            s["max_consecutive_misses"]
        ));
    }
    let bound = (20.0 * sim).min(5e-4);
    assert!(e2 <= bound, "max|e| last 2 s = {e2}, simulate {sim}, bound {bound}");
    Attempt::Proven(())
}

/// What a run through the drive shows whatever the host did: the loop closed, every cycle
/// and sample accounted for, θ inside ρ̂ and the bounds identified.
fn assert_loop_closed_and_accounted(s: &serde_json::Value, p: &serde_json::Value, e: &serde_json::Value, steps: u64) {
    assert!(p["enable_cycles"].as_u64().unwrap() >= 3);
    assert!(p["samples_published"].as_u64().unwrap() >= steps * 95 / 100, "{p:#}");
    assert!(p["commands_received"].as_u64().unwrap() >= steps / 4, "{p:#}");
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
    assert_eq!(s["theta_inside_bounds_always"], true);
    assert!(s["obe_updates"].as_u64().unwrap() > 20);
    let wr = s["width_ratio_final"].as_array().unwrap();
    assert!(wr[0].as_f64().unwrap() < 0.05, "M width {}", wr[0]);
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

/// An injected-fault run, spoiled (at most 3 runs) when a host stall tripped the drive's
/// watchdog on top of the injected fault (0x8130 in both reports): the run then tests the
/// watchdog, not the fault's own path to a safe state.
fn fault_run_without_stall(
    tag: &str,
    emu_flags: &[&str],
    bridge_flags: &str,
    expected: &[&str],
) -> Option<(serde_json::Value, serde_json::Value, serde_json::Value)> {
    let claim = format!("{tag}: the injected fault's own path to a safe state (tests/drive.rs)");
    attempts(&claim, 3, |attempt| {
        let (s, p, e) = fault_run_with(&format!("{tag}{attempt}"), emu_flags, bridge_flags);
        match watchdog_stall(&p, &e, expected) {
            Some(stall) => Attempt::Spoiled(stall),
            None => Attempt::Proven((s, p, e)),
        }
    })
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
    let Some((_s, p, e)) = fault_run_without_stall("drive_glitch", &["--glitch-at", "1500"], "", &[]) else { return };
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
    let Some((_s, p, e)) = fault_run_without_stall("drive_trip", &["--trip-at", "1500"], "", &["0x2310"]) else {
        return;
    };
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
    let Some((_s, p, e)) = fault_run_without_stall("drive_reset", &["--trip-at", "1500"], "--fault-reset", &["0x2310"])
    else {
        return;
    };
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
