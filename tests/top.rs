//! `smiarc top` against a running stack: `--once --json` field by field, and the live
//! screen under tmux (send-keys, capture-pane). The monitor only reads the launcher's
//! health message; what the stack does is not asserted here beyond what any healthy or
//! degraded run shows (processes running, a rate, bounds that contain θ̂).

mod common;
use common::*;
use std::time::{Duration, Instant};

/// `top --once --json`, retried until the stack publishes (bounded).
fn snapshot(p: &str) -> serde_json::Value {
    let until = Instant::now() + Duration::from_secs(20);
    loop {
        let out = run(&["top", "--prefix", p, "--once", "--json", "--wait", "2"], Duration::from_secs(10));
        if out.status.success() {
            let j = json(&out);
            if j["sample_k"].as_u64().unwrap_or(0) > 500 {
                return j;
            }
        }
        assert!(Instant::now() < until, "no health from {p}: {}", String::from_utf8_lossy(&out.stderr));
        std::thread::sleep(Duration::from_millis(200));
    }
}

#[test]
fn top_once_json_reports_the_running_stack_field_by_field() {
    let _g = spin_lock();
    let (p, child, _d) = stack_1khz("top_json", "8");
    let _r = Reaper(p.clone());
    let j = snapshot(&p);
    assert_eq!((j["prefix"].as_str(), j["mode"].as_str()), (Some(p.as_str()), Some("realtime")));
    assert_eq!((j["control_period_s"].as_f64(), j["duration_s"].as_f64()), (Some(1e-3), Some(8.0)));
    let rate = j["rate_hz"].as_f64().unwrap();
    assert!(rate > 100.0 && rate < 2000.0, "rate {rate} Hz at a 1 kHz loop");
    let roles: Vec<(&str, &str)> = j["processes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["role"].as_str().unwrap(), r["state"].as_str().unwrap()))
        .collect();
    assert_eq!(roles, [("plant", "running"), ("controller", "running"), ("identifier", "running")]);
    for r in j["processes"].as_array().unwrap() {
        assert!(r["pid"].as_u64().unwrap() > 0);
    }
    let names: Vec<&str> = j["parameters"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["M", "B", "A_f", "d_bar"]);
    let units: Vec<&str> = j["parameters"].as_array().unwrap().iter().map(|p| p["unit"].as_str().unwrap()).collect();
    assert_eq!(units, ["kg", "N·s/m", "N", "N"], "each parameter's unit (issue 32)");
    for par in j["parameters"].as_array().unwrap() {
        let f = |k: &str| par[k].as_f64().unwrap();
        assert!(f("rho_l0") <= f("rho_l") && f("rho_l") <= f("theta_hat") && f("theta_hat") <= f("rho_u"), "{par}");
        assert!(f("rho_u") <= f("rho_u0") && f("beta_l") <= f("beta_u"), "{par}");
        assert!(par["theta_true"].is_number(), "a simulated plant's θ is known: {par}");
    }
    let rt = &j["round_trip"];
    let us = |k: &str| rt[k].as_f64().unwrap();
    assert!(rt["count"].as_u64().unwrap() > 0 && us("p50_us") > 0.0);
    assert!(us("p50_us") <= us("p90_us") && us("p90_us") <= us("p99_us") && us("p99_us") <= us("max_us"), "{rt}");
    assert!(j["bounds_received"].as_u64().unwrap() > 0 && j["obe_updates"].as_u64().unwrap() > 0);
    assert!(j["e_abs_max_m"].as_f64().unwrap().is_finite() && j["u_max_n"].as_f64() == Some(20.0));
    for k in
        ["late_periods", "periods_on_horizon", "safe_stops", "periods_in_safe_stop", "samples_lost", "seq", "run_id"]
    {
        assert!(j[k].is_u64(), "{k}: {}", j[k]);
    }
    // watching does not occupy the prefix: the run was not refused and ends normally
    let out = wait_output(child, Duration::from_secs(60), &["run"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn top_shows_the_processes_a_rate_and_the_bounds_under_tmux() {
    let _g = spin_lock();
    let (p, child, _d) = stack_1khz("top_tmux", "8");
    let _r = Reaper(p.clone());
    let _ = snapshot(&p); // the stack is up
    let cmd = format!("{} top --prefix {p}", smiarc());
    let screen = tmux_screen(&cmd, showing_a_running_stack, Duration::from_secs(15));
    for want in
        ["plant", "controller", "identifier", "running", "round trip", "M ", "B ", "A_f", "d_bar", "θ̂", "ρ̂ [", "β ["]
    {
        assert!(screen.contains(want), "`{want}` not on the screen:\n{screen}");
    }
    let out = wait_output(child, Duration::from_secs(60), &["run"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

/// The screen shows a non-zero rate, the identifier and the last parameter.
pub fn showing_a_running_stack(text: &str) -> bool {
    let rate = text.split("rate ").nth(1).and_then(|r| r.split_whitespace().next()).and_then(|r| r.parse::<f64>().ok());
    rate.is_some_and(|r| r > 0.0) && text.contains("identifier") && text.contains("d_bar")
}

/// `top --once` of a stack that has run `t` s (its own time), as `args` ask.
fn once_at(p: &str, t: f64, json_out: bool) -> std::process::Output {
    wait_until_run_time(p, t);
    let mut a = vec!["top", "--prefix", p, "--once", "--wait", "2"];
    if json_out {
        a.push("--json");
    }
    let out = run(&a, Duration::from_secs(10));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    out
}

/// Item 9: mid-run, `samples_lost` counts what the run's summary counts (samples the
/// controller or the identifier never received; superseded samples are not lost, and the
/// count never goes down), and `silent_s` is the time since the process was last heard
/// (a running process is heard every period), not since its last state change.
#[test]
fn item_9_top_once_json_counts_lost_samples_as_the_summary_and_hears_running_processes() {
    let _g = spin_lock();
    let (p, child, d) = stack_1khz("item9_json", "6");
    let _r = Reaper(p.clone());
    let j = json(&once_at(&p, 2.5, true));
    for r in j["processes"].as_array().unwrap() {
        let silent = r["silent_s"].as_f64().unwrap_or(f64::NAN);
        // 2.5 s into the run: the last state change (running) was ≥ 2.5 s ago
        assert!(silent < 1.0, "{} last heard {silent} s ago while running: {j}", r["role"]);
    }
    let out = wait_output(child, Duration::from_secs(60), &["run"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s = read_json(&d.join("run").join("summary.json"));
    let (mid, end) = (j["samples_lost"].as_u64().unwrap(), s["samples_lost"].as_u64().unwrap());
    assert!(
        mid <= end,
        "top said {mid} samples lost at t = {} s, the summary {end} at the end (superseded: {})",
        j["t_s"],
        s["samples_superseded"]
    );
}

/// Item 9: `--once` without `--json` is a snapshot for a person: lines of text naming the
/// stack, each process and each parameter, not JSON.
#[test]
fn item_9_top_once_without_json_prints_a_text_snapshot() {
    let _g = spin_lock();
    let (p, child, _d) = stack_1khz("item9_text", "5");
    let _r = Reaper(p.clone());
    let out = once_at(&p, 1.0, false);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(serde_json::from_str::<serde_json::Value>(text.trim()).is_err(), "JSON, not text:\n{text}");
    assert!(text.starts_with(&format!("stack `{p}`")) && text.contains(" Hz control"), "{text}");
    for want in ["plant", "controller", "identifier", "running", "samples lost", "round trip", "d_bar", "θ̂"] {
        assert!(text.contains(want), "`{want}` not in the snapshot:\n{text}");
    }
    let _ = wait_output(child, Duration::from_secs(60), &["run"]);
}

/// Item 9: the live view without a terminal says that it needs one and exits 1 (it
/// panicked with 101), with or without a prefix.
#[test]
fn item_9_the_live_view_without_a_terminal_says_it_needs_one() {
    for args in [vec!["top"], vec!["top", "--prefix", "item9_noterm"]] {
        let out = run(&args, Duration::from_secs(10));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("needs a terminal") && err.contains("--once"), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

/// Item 9: the box of counts is titled for what it shows: the counts since the start,
/// the latency over the last 100 ms (it was titled "last 100 ms" over whole-run counts).
#[test]
fn item_9_the_stack_box_is_titled_for_what_it_counts() {
    let _g = spin_lock();
    let (p, child, _d) = stack_1khz("item9_box", "6");
    let _r = Reaper(p.clone());
    let _ = snapshot(&p);
    let cmd = format!("{} top --prefix {p}", smiarc());
    let screen = tmux_screen(&cmd, showing_a_running_stack, Duration::from_secs(15));
    assert!(!screen.contains("stack (last 100 ms)"), "{screen}");
    for want in ["counts since the start", "since the start: late periods", "last 100 ms: round trip", "last heard"] {
        assert!(screen.contains(want), "`{want}` not on the screen:\n{screen}");
    }
    let _ = wait_output(child, Duration::from_secs(60), &["run"]);
}

/// The running stacks as `top --once` without a prefix sees them: `Ok(prefix)` when one
/// runs, `Err(message)` otherwise (none, or several).
fn only_stack() -> Result<String, String> {
    let out = run(&["top", "--once", "--json", "--wait", "2"], Duration::from_secs(10));
    if out.status.success() {
        return Ok(json(&out)["prefix"].as_str().unwrap_or("").to_string());
    }
    Err(String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Item 9: with exactly one stack running, `smiarc top` (no prefix) attaches to it, as the
/// README says, instead of opening the list. Other stacks on this machine (other tests,
/// other users) make the list right: the test waits (bounded) until its stack is alone.
#[test]
fn item_9_the_live_view_attaches_to_the_only_running_stack() {
    let _g = spin_lock();
    let (p, child, _d) = stack_1khz("item9_one", "30");
    let _r = Reaper(p.clone());
    let _ = snapshot(&p);
    let until = Instant::now() + Duration::from_secs(25);
    let alone = || only_stack().as_deref() == Ok(p.as_str());
    let screen = loop {
        assert!(Instant::now() < until, "the stack {p} was never the only one running: {:?}", only_stack());
        if alone() {
            let ready = |t: &str| showing_a_running_stack(t) || t.contains("running stacks");
            let screen = tmux_screen(&format!("{} top", smiarc()), ready, Duration::from_secs(15));
            // the list is right if another stack started meanwhile: then look again
            if !screen.contains("running stacks") || alone() {
                break screen;
            }
        }
        std::thread::sleep(Duration::from_millis(500));
    };
    assert!(!screen.contains("running stacks"), "the list, not the one running stack:\n{screen}");
    assert!(screen.contains(&format!("smiarc top · {p} ·")), "not attached to {p}:\n{screen}");
    kill_prefix(&p);
    let _ = wait_output(child, Duration::from_secs(20), &["run"]);
}

/// Item 14: `top --prefix` on a prefix where no stack runs makes nothing in shared memory:
/// `--once` says no stack runs there (exit 1), the live view waits without attaching.
#[test]
fn item_14_top_on_a_prefix_without_a_stack_leaves_no_shared_memory() {
    let p = prefix("item14_nosuch");
    let _r = Reaper(p.clone());
    let out = run(&["top", "--prefix", &p, "--once", "--wait", "1"], Duration::from_secs(10));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains(&format!("no stack runs on prefix `{p}`")), "{err}");
    assert_eq!(leftovers_of(&p), Vec::<String>::new(), "after `top --once`");
    let cmd = format!("{} top --prefix {p}", smiarc());
    let screen = tmux_screen(&cmd, |t| t.contains("no health message yet"), Duration::from_secs(15));
    assert!(screen.contains(&format!("prefix `{p}`")), "{screen}");
    assert_eq!(leftovers_of(&p), Vec::<String>::new(), "after the live view");
}

/// Item 14: a monitor that stays after its stack ended removes what the prefix left when it
/// quits (the launcher's own removal found the monitor's node alive and left them).
#[test]
fn item_14_a_monitor_that_outlives_its_stack_leaves_nothing() {
    let _g = spin_lock();
    let (p, child, _d) = stack_1khz("item14_outlive", "3");
    let _r = Reaper(p.clone());
    let _ = snapshot(&p);
    let cmd = format!("{} top --prefix {p}", smiarc());
    // the header says so once no health came for over a second: the stack has ended
    let screen = tmux_screen(&cmd, |t| t.contains("(no health for"), Duration::from_secs(30));
    assert!(screen.contains(&format!("smiarc top · {p} ·")), "{screen}");
    let out = wait_output(child, Duration::from_secs(30), &["run"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(leftovers_of(&p), Vec::<String>::new(), "after the stack and its monitor ended");
}
