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
