//! The `attempts` rule of tests/common/attempts.rs (issue 31): a claim passes only on an
//! attempt that proved it, a spoiled claim is listed with its evidence and fails unless
//! allowed, and the host evidence is what the stack's counters say.

mod common;
use common::attempts::*;
use serde_json::json;
use std::cell::Cell;

fn list(tag: &str, ok: bool) -> (common::TempDir, NotProven) {
    let d = common::TempDir::new(&format!("attempts-{tag}"));
    let file = d.join("not-proven.txt");
    (d, NotProven { file, ok })
}

#[test]
fn it_passes_on_the_first_proven_attempt_and_lists_nothing() {
    let (_d, l) = list("proven", false);
    let calls = Cell::new(0);
    let v = attempts_with(&l, "claim", 3, |i| {
        calls.set(i);
        if i < 2 {
            Attempt::Spoiled("held up".into())
        } else {
            Attempt::Proven(i * 10)
        }
    });
    assert_eq!((v, calls.get()), (Some(20), 2));
    assert!(!l.file.exists(), "a proven claim is not listed");
}

#[test]
fn every_attempt_spoiled_is_listed_and_passes_only_when_allowed() {
    let (_d, l) = list("allowed", true);
    let calls = Cell::new(0);
    let v: Option<()> = attempts_with(&l, "claim A", 3, |i| {
        calls.set(i);
        Attempt::Spoiled(format!("stall {i}"))
    });
    assert_eq!((v, calls.get()), (None, 3));
    let text = std::fs::read_to_string(&l.file).unwrap();
    assert_eq!(text, "claim A | 3 attempt(s), all spoiled | #1: stall 1 ; #2: stall 2 ; #3: stall 3\n");
}

#[test]
#[should_panic(expected = "NOT PROVEN on this host: claim B")]
fn every_attempt_spoiled_fails_unless_allowed() {
    let (_d, l) = list("refused", false);
    let _: Option<()> = attempts_with(&l, "claim B", 2, |_| Attempt::Spoiled("stall".into()));
}

#[test]
#[should_panic(expected = "the claim itself")]
fn a_failure_is_not_retried() {
    let (_d, l) = list("failure", true);
    let _: Option<()> = attempts_with(&l, "claim C", 3, |i| {
        assert!(i == 1, "retried after a failure");
        panic!("the claim itself failed")
    });
}

#[test]
fn a_stop_after_a_silence_beyond_the_budget_is_the_hosts_one_within_it_is_not() {
    let mut s = json!({"status": "ok", "safe_stops": 1, "budget_exhaustions": 1, "max_consecutive_misses": 200, "supervision_budget_periods": 150});
    assert!(supervision_stall(&s).is_some());
    s["status"] = "failed".into();
    assert!(supervision_stall(&s).is_none(), "a failed run's silence (its controller gone) is not the host's");
    let s = json!({"status": "ok", "safe_stops": 1, "budget_exhaustions": 1, "max_consecutive_misses": 100, "supervision_budget_periods": 150});
    assert!(supervision_stall(&s).is_none());
    let s = json!({"status": "ok", "safe_stops": 1, "fault_stops": 1, "max_consecutive_misses": 200, "supervision_budget_periods": 150});
    assert!(supervision_stall(&s).is_none(), "a fault's stop is not the host's");
}

#[test]
fn a_watchdog_stall_needs_both_reports() {
    let p = json!({"error_codes": ["0x8130"]});
    assert!(watchdog_stall(&p, &json!({"watchdog_faults": 1}), &[]).is_some());
    assert!(watchdog_stall(&p, &json!({"watchdog_faults": 0}), &[]).is_none());
    assert!(watchdog_stall(&json!({"error_codes": []}), &json!({"watchdog_faults": 1}), &[]).is_none());
    let two = json!({"error_codes": ["0x8130", "0x2310"]});
    assert!(watchdog_stall(&two, &json!({"watchdog_faults": 1}), &[]).is_none());
    assert!(watchdog_stall(&two, &json!({"watchdog_faults": 1}), &["0x2310"]).is_some());
}

#[test]
fn a_stale_plant_that_woke_on_time_is_not_the_hosts() {
    let late = |ns: u64| json!({"plant_stale": true, "latency_ns": {"plant_wake_late": {"max": ns}}});
    assert!(plant_stale_stall(&late(1_500_000_000), 2.0).is_some());
    assert!(plant_stale_stall(&late(2_000_000), 2.0).is_none());
}

#[test]
fn the_list_line_names_the_claim_and_each_attempts_evidence() {
    let l = not_proven_line("claim X", &["a\nb".into(), "c".into()]);
    assert_eq!(l, "claim X | 2 attempt(s), all spoiled | #1: a b ; #2: c");
}

#[test]
#[should_panic(expected = "under CI=true (root) that is a broken set-up")]
fn no_namespace_under_ci_fails() {
    let _ = common::Netns::create_or("t", Err("ip: denied".into()), common::netns::NoNetns::Fail);
}

#[test]
#[should_panic(
    expected = "NOT RUN: cannot make a network namespace with a veth pair (ip: denied); run as root, or set SMIARC_ALLOW_NO_NETNS=1"
)]
fn no_namespace_outside_ci_fails_unless_allowed() {
    let _ = common::Netns::create_or("t", Err("ip: denied".into()), common::netns::NoNetns::FailUnlessAllowed);
}
