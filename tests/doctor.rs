//! `smiarc doctor`: the built binary, a 1 s probe with `--json`. Structure and sane values
//! only: the machine is shared and noisy, so nothing here asserts how fast it is.

mod common;
use common::*;
use serde_json::Value;
use std::time::Duration;

fn online_cores() -> usize {
    // SAFETY: sysconf has no preconditions.
    unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) as usize }
}

fn num(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("`{key}` is not a number in {v}"))
}

fn check_core(c: &Value) {
    let lost = num(c, "lost_pct");
    assert!((0.0..=100.0).contains(&lost), "lost_pct {lost}: {c}");
    let (c50, c100, c1000) = (num(c, "over_50us"), num(c, "over_100us"), num(c, "over_1ms"));
    assert!(c1000 <= c100 && c100 <= c50, "counts not nested: {c}");
    assert!(c50 <= num(c, "gaps"), "more gaps over 50 µs than gaps: {c}");
    let (r50, r100, r1000) = (num(c, "over_50us_per_s"), num(c, "over_100us_per_s"), num(c, "over_1ms_per_s"));
    assert!(0.0 <= r1000 && r1000 <= r100 && r100 <= r50, "rates not nested: {c}");
    let longest = num(c, "longest_us");
    assert!(longest >= 0.0, "{c}");
    // the longest gap cannot exceed the probe, and a gap over 1 ms means longest > 1 ms
    assert!(longest <= 1e6 * num(c, "seconds") + 1.0, "{c}");
    assert!(c1000 == 0.0 || longest > 1000.0, "{c}");
    assert!(num(c, "reads") > 0.0, "{c}");
    assert!(c["pinned"].is_boolean() && c["governor"].is_string(), "{c}");
}

#[test]
fn doctor_json_has_one_row_per_core_and_a_verdict_per_rate() {
    let out = run(&["doctor", "--seconds", "1", "--json"], Duration::from_secs(60));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v = json(&out);

    let cores = v["cores"].as_array().expect("cores");
    assert_eq!(cores.len(), online_cores(), "one entry per online core");
    let mut ids: Vec<u64> = cores.iter().map(|c| c["core"].as_u64().unwrap()).collect();
    ids.dedup();
    assert_eq!(ids.len(), cores.len(), "distinct cores");
    cores.iter().for_each(check_core);

    let rates = v["rates"].as_array().expect("rates");
    let hz: Vec<u64> = rates.iter().map(|r| r["rate_hz"].as_u64().unwrap()).collect();
    assert_eq!(hz, [1000, 2000, 4000, 10000]);
    for r in rates {
        let late = num(r, "late_pct");
        assert!((0.0..=100.0).contains(&late), "{r}");
        assert!(["ok", "marginal", "unfit"].contains(&r["grade"].as_str().unwrap()), "{r}");
        assert!(num(r, "slack_us") < num(r, "period_us"), "{r}");
    }
    let verdict: Vec<&str> = v["verdict"].as_array().unwrap().iter().map(|l| l.as_str().unwrap()).collect();
    for label in ["1 kHz:", "2 kHz:", "4 kHz:", "10 kHz:"] {
        assert!(verdict.iter().any(|l| l.starts_with(label)), "no verdict for {label}: {verdict:?}");
    }
    assert!(verdict.iter().any(|l| l.contains("controller.horizon_s")), "{verdict:?}");

    let longest = cores.iter().map(|c| num(c, "longest_us")).fold(0.0, f64::max);
    assert!((num(&v["horizon"], "longest_stall_ms") - longest * 1e-3).abs() < 1e-9, "{}", v["horizon"]);

    let rt = &v["rt"];
    assert!(rt["sched_fifo"].is_boolean(), "{rt}");
    assert_eq!(rt["sched_fifo"].as_bool().unwrap(), rt["sched_fifo_error"].is_null(), "{rt}");
    assert!(v["isolation"]["cmdline"].is_object() && v["governor"].is_string(), "{v}");
    assert_eq!(num(&v["probe"], "seconds"), 1.0);
}

#[test]
fn doctor_rejects_bad_seconds_in_one_line() {
    for bad in ["0", "-1", "601", "nan", "inf"] {
        let arg = format!("--seconds={bad}");
        let out = run(&["doctor", &arg], Duration::from_secs(30));
        assert!(!out.status.success(), "--seconds {bad} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "--seconds {bad}: {err}");
        assert!(err.contains("--seconds"), "--seconds {bad}: {err}");
        assert!(out.stdout.is_empty(), "--seconds {bad}: stdout not empty");
    }
}
