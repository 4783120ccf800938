//! `smiarc conformance` (issue 7, item 4): plant-sim, the reference implementation, passes;
//! a deliberately broken plant (`broken-plant`, src/bin/broken-plant.rs: a plant of its own
//! on the role runtime that undoes every safe stop) fails with a clear row. drive-bridge + drive-emu: tests/drive.rs.

mod common;
use common::*;
use std::time::Duration;

fn conformance(plant: &str, tag: &str) -> (std::process::Output, serde_json::Value) {
    let dir = TempDir::new(&format!("conf-{tag}"));
    let prefix = prefix(&format!("conf_{tag}"));
    let out = run(
        &["conformance", "--plant", plant, "--prefix", &prefix, "--out", dir.path().to_str().unwrap(), "--json"],
        Duration::from_secs(60),
    );
    kill_prefix(&prefix);
    let v = json(&out);
    (out, v)
}

/// The conformance suite's deliberately broken plant.
fn broken_plant() -> String {
    env!("CARGO_BIN_EXE_broken-plant").to_string()
}

#[test]
fn plant_sim_conforms() {
    let _g = spin_lock();
    let plant = format!("{} plant-sim", smiarc());
    // a run whose suite or plant the host held up past 10 periods (held_up_max_ns,
    // lateness_max_ns) is spoiled: its timing rows measured the host (at most 3 runs)
    let claim = "plant-sim conforms (tests/conformance.rs)";
    let Some(v) = attempts(claim, 3, |i| {
        let (out, v) = conformance(&plant, &format!("sim{i}"));
        if out.status.success() {
            return Attempt::Proven(v);
        }
        let stall = conformance_host_stall(&v);
        Attempt::Spoiled(stall.unwrap_or_else(|| panic!("plant-sim does not conform:\n{v:#}")))
    }) else {
        return;
    };
    assert_eq!(v["passed"], true);
    assert_eq!(v["checks"].as_array().unwrap().len(), 18);
    assert_eq!(v["samples_drive_enabled"], 0, "plant-sim has no drive");
}

#[test]
fn a_plant_that_never_safe_stops_fails_with_a_clear_row() {
    let _g = spin_lock();
    let plant = broken_plant();
    let (out, v) = conformance(&plant, "broken");
    assert!(!out.status.success(), "the broken plant passed:\n{v:#}");
    assert_eq!(v["passed"], false);
    // every row that needs the safe stop fails, and says so
    for stop in [
        "SAFE_STOP after the budget (hold only)",
        "SAFE_STOP at the end of the horizon",
        "SAFE_STOP after the budget (on a longer horizon)",
        "leaky counter: one miss in two",
    ] {
        let r = conformance_row(&v, stop);
        assert_eq!(r["pass"], false, "{r}");
        assert!(r["detail"].as_str().unwrap().contains("no SAFE_STOP"), "{r}");
    }
    // what does not depend on the safe stop still passes: the horizon entries are applied,
    // one miss in four does not stop a plant
    for ok in [
        "READY handshake",
        "consecutive k",
        "bad commands",
        "horizon entries applied",
        "leaky counter: one miss in four",
        "clean shutdown",
    ] {
        assert_eq!(conformance_row(&v, ok)["pass"], true, "{ok}: {}", conformance_row(&v, ok));
    }
}

#[test]
fn the_human_table_names_each_check_and_the_verdict() {
    let _g = spin_lock();
    let dir = TempDir::new("conf-table");
    let prefix = prefix("conf_table");
    let plant = broken_plant();
    let out = run(
        &["conformance", "--plant", &plant, "--prefix", &prefix, "--out", dir.path().to_str().unwrap()],
        Duration::from_secs(60),
    );
    kill_prefix(&prefix);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("FAIL  SAFE_STOP after the budget (hold only)"), "{text}");
    assert!(text.contains("PASS  READY handshake"), "{text}");
    assert!(text.contains("DOES NOT CONFORM"), "{text}");
    assert_eq!(out.status.code(), Some(1));
}
