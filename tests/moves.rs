//! `trajectory.kind = "moves"` and `plant.travel` through the CLI (issue 26): the embedded
//! `moves` scenario tracks in `simulate`, lock-step gives the same trace, bad moves are
//! refused naming the field with nothing run, and a measured x outside the travel
//! safe-stops the plant side and is reported.

mod common;
use common::*;
use std::time::Duration;

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn simulate_moves_tracks_every_move_within_the_limits() {
    let d = TempDir::new("moves-sim");
    let out = d.join("sim");
    let o = run(
        &["simulate", "--scenario", "moves", "--out", out.to_str().unwrap(), "--json", "--no-mcap"],
        Duration::from_secs(120),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s = json(&o);
    assert_eq!(s["status"], "ok");
    assert_eq!(s["theta_inside_bounds_always"], true);
    let u = s["max_abs_u"].as_f64().unwrap_or(f64::NAN);
    assert!(u <= 20.0, "|u| = {u} beyond u_max");
    // the whole-run bound, 3e-4 m (measured 1.6e-4 m), and settled at the end
    let e = s["max_abs_error"].as_f64().unwrap_or(f64::NAN);
    assert!(e <= 3e-4, "max |e| = {e} m over the run");
    let last = s["max_abs_error_last2s"].as_f64().unwrap_or(f64::NAN);
    assert!(last <= 2e-5, "max |e| = {last} m over the last 2 s (the hold at 0)");
}

#[test]
fn lockstep_moves_is_bit_identical_to_simulate() {
    let _g = spin_lock();
    let p = prefix("moves-ls");
    let _r = Reaper(p.clone());
    let d = TempDir::new("moves-ls");
    let common = ["--scenario", "moves", "--duration", "4", "--json"];
    let sim_out = d.join("sim");
    let mut args = vec!["simulate", "--out", sim_out.to_str().unwrap()];
    args.extend(common);
    let sim = run(&args, Duration::from_secs(60));
    assert!(sim.status.success(), "{}", stderr(&sim));
    let ls_out = d.join("ls");
    let mut args = vec!["run", "--mode", "lockstep", "--prefix", &p, "--out", ls_out.to_str().unwrap()];
    args.extend(common);
    let ls = run(&args, Duration::from_secs(120));
    assert!(ls.status.success(), "{}", stderr(&ls));
    let (a, b) = (json(&sim), json(&ls));
    assert_eq!(a["trace_rows"], 40_000);
    assert_eq!(a["trace_sha256"], b["trace_sha256"], "lock-step's moves differ from simulate's");
    assert_eq!(b["verdict"]["kind"], "healthy", "{}", b["verdict"]);
    assert!(wait_no_processes(&p, Duration::from_secs(2)).is_some(), "processes left behind");
}

#[test]
fn bad_moves_are_refused_naming_the_field_with_nothing_run() {
    let d = TempDir::new("moves-bad");
    let cases: [(&[&str], &str); 4] = [
        (&["trajectory.v_max=0"], "trajectory.v_max"),
        (&["trajectory.j_max=-200"], "trajectory.j_max"),
        (&["plant.travel=[-0.15,0.15]"], "trajectory.moves[0].target"),
        (&["trajectory.moves=[{target=0.1},{target=-0.2,dwell_s=0.1}]"], "trajectory.moves[1].target"),
    ];
    for (i, (sets, field)) in cases.iter().enumerate() {
        let out = d.join(&format!("r{i}"));
        let mut args = vec!["simulate", "--scenario", "moves", "--out", out.to_str().unwrap()];
        for s in *sets {
            args.extend(["--set", s]);
        }
        let o = run(&args, Duration::from_secs(30));
        let err = stderr(&o);
        assert!(!o.status.success(), "{sets:?} was accepted");
        assert!(err.contains(&format!("`{field}`")), "{sets:?}: {err}");
        assert!(!out.exists(), "{sets:?}: a run folder was written");
    }
    // the travel's error names the time and the value
    let o = run(&["simulate", "--scenario", "moves", "--set", "plant.travel=[-0.15,0.15]"], Duration::from_secs(30));
    let err = stderr(&o);
    assert!(err.contains("leaves plant.travel = [-0.15, 0.15] m: x_d = 0.150") && err.contains(" s"), "{err}");
}

#[test]
fn a_measured_x_outside_the_travel_safe_stops_and_is_reported() {
    let _g = spin_lock();
    let p = prefix("moves-travel");
    let _r = Reaper(p.clone());
    let d = TempDir::new("moves-travel");
    let out = d.join("ls");
    // at k = 10000 (t = 1 s) the measured x jumps by 1 m: outside [-0.15, 0.25]
    let o = run(
        &[
            "run",
            "--mode",
            "lockstep",
            "--scenario",
            "moves",
            "--duration",
            "2",
            "--set",
            "plant.outlier_every=10000",
            "--set",
            "plant.outlier_magnitude=1.0",
            "--prefix",
            &p,
            "--out",
            out.to_str().unwrap(),
            "--json",
        ],
        Duration::from_secs(120),
    );
    assert_eq!(o.status.code(), Some(3), "a fault exits 3: {}", stderr(&o));
    let s = json(&o);
    assert_eq!(s["verdict"]["kind"], "faulted", "{}", s["verdict"]);
    let ev = s["events"].as_array().cloned().unwrap_or_default();
    let fault = ev.iter().find(|e| e["kind"] == "plant_fault" && e["fault"] == "travel");
    let fault = fault.unwrap_or_else(|| panic!("no travel fault in events: {ev:?}"));
    assert_eq!(fault["k"], 10_000);
    assert_eq!(fault["code"], "0x8612");
    assert!(fault["text"].as_str().unwrap_or("").contains("outside plant.travel = [-0.15, 0.25] m"), "{fault}");
    let plant: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("plant.json")).unwrap_or_default()).unwrap_or_default();
    assert_eq!(plant["faults"].as_array().map(|f| f.len()), Some(1), "{}", plant["faults"]);
    assert_eq!(plant["fault_stops"], 1, "one safe stop, by the fault: {plant}");
    assert!(wait_no_processes(&p, Duration::from_secs(2)).is_some(), "processes left behind");
}

fn summary(scenario: &str, d: &TempDir) -> serde_json::Value {
    let out = d.join(scenario);
    let o = run(
        &["simulate", "--scenario", scenario, "--out", out.to_str().unwrap(), "--json", "--no-mcap"],
        Duration::from_secs(120),
    );
    assert!(o.status.success(), "{scenario}: {}", stderr(&o));
    json(&o)
}

/// `excite` (a multisine) stays inside the travel and u_max, and, moving all the time,
/// narrows the friction bound B more than the moves, whose dwells carry no information on it.
#[test]
fn simulate_excite_identifies_within_the_limits() {
    let d = TempDir::new("excite");
    let (ex, mv) = (summary("excite", &d), summary("moves", &d));
    assert_eq!(ex["status"], "ok");
    assert_eq!(ex["theta_inside_bounds_always"], true);
    assert_eq!(ex["saturated_fraction"], 0.0, "a multisine far below u_max");
    let e = ex["max_abs_error"].as_f64().unwrap_or(f64::NAN);
    assert!(e <= 3e-4, "max |e| = {e} m: it starts on the trajectory");
    let width = |s: &serde_json::Value| s["width_ratio_final"][1].as_f64().unwrap_or(f64::NAN);
    assert!(width(&ex) < 0.6 && width(&mv) > 0.75, "B's width: excite {}, moves {}", width(&ex), width(&mv));
}
