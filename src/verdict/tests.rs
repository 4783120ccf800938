//! One test per event kind: its severity, and the verdict, status and exit code a run with
//! only that event gets.

use super::*;
use smiarc_ipc::plant_side::SafeStopCounters;

fn lost(role: &str, rejoined: bool, ends_run: bool) -> Event {
    let kind = EventKind::ProcessLost { role: role.into(), how: "signal: 9 (SIGKILL)".into(), rejoined, ends_run };
    Event::new(Some(1.25), kind, format!("{role} lost"))
}

/// (verdict word, status, exit code) of a run with these events.
fn judged(events: &[Event]) -> (Severity, RunStatus, u8) {
    let v = verdict(events);
    (v.kind, v.status(), v.exit_code())
}

#[test]
fn no_events_is_healthy_ok_and_exit_0() {
    let v = verdict(&[]);
    assert_eq!((v.kind, v.status(), v.exit_code()), (Severity::Healthy, RunStatus::Ok, 0));
    assert_eq!(v.error(), None);
    assert!(v.text.starts_with("healthy"), "{}", v.text);
}

#[test]
fn a_process_that_exited_at_the_end_is_information() {
    let kind = EventKind::ProcessExited { role: "plant".into(), how: "exit status: 0".into(), ok: true };
    let e = Event::new(Some(3.0), kind, "x");
    assert_eq!(e.severity(), Severity::Healthy);
    assert_eq!(judged(&[e]), (Severity::Healthy, RunStatus::Ok, 0));
    // at the end, but not cleanly: degraded
    let kind = EventKind::ProcessExited { role: "plant".into(), how: "exit status: 1".into(), ok: false };
    assert_eq!(judged(&[Event::new(Some(3.0), kind, "x")]).0, Severity::Degraded);
}

#[test]
fn a_plant_side_that_ended_early_without_a_reason_fails_the_run() {
    let kind = EventKind::EndedEarly { periods_run: 1200, periods_planned: 3000 };
    let e = Event::new(Some(1.2), kind, "the plant side ended after 1200 of 3000 periods");
    assert_eq!(judged(&[e]), (Severity::Failed, RunStatus::Failed, 1));
}

#[test]
fn a_lost_plant_fails_the_run() {
    let (k, st, code) = judged(&[lost("plant", false, true)]);
    assert_eq!((k, st, code), (Severity::Failed, RunStatus::Failed, 1));
    // even if the launcher did not end the run for it (it always does)
    assert_eq!(lost("plant", false, false).severity(), Severity::Failed);
}

#[test]
fn a_lost_controller_fails_the_run_unless_it_rejoined() {
    assert_eq!(judged(&[lost("controller", false, true)]).0, Severity::Failed);
    // --keep-going, and it never came back: the run ended without its controller
    assert_eq!(judged(&[lost("controller", false, false)]).0, Severity::Failed);
    // --keep-going, and a restarted controller rejoined
    assert_eq!(judged(&[lost("controller", true, false)]), (Severity::Degraded, RunStatus::Ok, 0));
}

#[test]
fn a_lost_identifier_degrades_and_fails_only_when_it_ends_the_run() {
    assert_eq!(judged(&[lost("identifier", false, false)]), (Severity::Degraded, RunStatus::Ok, 0));
    assert_eq!(judged(&[lost("bridge", true, false)]).0, Severity::Degraded);
    assert_eq!(judged(&[lost("identifier", false, true)]).0, Severity::Failed, "--stop-on-identifier-loss");
    let v = verdict(&[lost("identifier", false, false)]);
    assert!(v.text.contains("identifier lost") && v.text.contains("at 1.250 s"), "{}", v.text);
}

#[test]
fn a_process_that_reported_failed_fails_the_run() {
    let kind = EventKind::ProcessFailed { role: "controller".into(), reason: "found its input stale".into() };
    let e = Event::new(Some(2.0), kind, "controller found its input stale");
    assert_eq!(judged(&[e]), (Severity::Failed, RunStatus::Failed, 1));
}

#[test]
fn a_plant_fault_is_faulted_with_exit_3_and_named_in_the_verdict() {
    let f = PlantFault {
        kind: FaultKind::Drive,
        k: 1500,
        t_s: 1.5,
        code: Some("0x2310".into()),
        text: "continuous over-current".into(),
    };
    let e = Event::plant_fault(&f);
    let v = verdict(&[e]);
    assert_eq!((v.kind, v.status(), v.exit_code()), (Severity::Faulted, RunStatus::Faulted, 3));
    assert!(v.text.contains("drive fault 0x2310 (continuous over-current)"), "{}", v.text);
    assert!(!v.text.contains("doctor"), "a fault is not a stall: {}", v.text);
    assert_eq!(v.error().as_deref(), Some(v.text.as_str()));
}

#[test]
fn safe_stops_degrade_and_only_supervision_stops_point_to_doctor() {
    let ss = SafeStopCounters { safe_stops: 2, budget_exhaustions: 2, periods_in_safe_stop: 40, ..Default::default() };
    let e = count_events(&ss, 0, (0, 0.0));
    assert_eq!(e.len(), 1);
    let v = verdict(&e);
    assert_eq!((v.kind, v.status()), (Severity::Degraded, RunStatus::Ok));
    assert!(v.text.contains("2 safe stop(s)") && v.text.contains("smiarc doctor"), "{}", v.text);
    // stops a fault forced: degraded, no stall hint (the fault itself is the cause)
    let ss = SafeStopCounters { safe_stops: 1, fault_stops: 1, ..Default::default() };
    let v = verdict(&count_events(&ss, 0, (0, 0.0)));
    assert_eq!(v.kind, Severity::Degraded);
    assert!(!v.text.contains("doctor"), "{}", v.text);
}

#[test]
fn samples_lost_degrade() {
    let e = count_events(&SafeStopCounters::default(), 7, (0, 0.0));
    assert!(matches!(e[0].kind, EventKind::SamplesLost { n: 7 }));
    assert_eq!(judged(&e), (Severity::Degraded, RunStatus::Ok, 0));
}

#[test]
fn plant_outages_degrade() {
    let e = count_events(&SafeStopCounters::default(), 0, (2, 31.5));
    assert!(matches!(e[0].kind, EventKind::PlantOutages { n: 2, .. }));
    assert!(e[0].text.contains("31.5 ms"), "{}", e[0].text);
    assert_eq!(judged(&e).0, Severity::Degraded);
}

#[test]
fn an_interruption_is_interrupted_with_exit_130() {
    let e = Event::new(None, EventKind::Interrupted, "stopped by SIGINT or SIGTERM");
    assert_eq!(judged(&[e]), (Severity::Interrupted, RunStatus::Interrupted, 130));
}

#[test]
fn an_aborted_run_fails() {
    let e = Event::new(Some(9.0), EventKind::Aborted { reason: "no progress".into() }, "no progress in lock-step mode");
    assert_eq!(judged(&[e]), (Severity::Failed, RunStatus::Failed, 1));
}

#[test]
fn a_run_shorter_than_the_window_is_short_never_healthy() {
    assert!(short_run(2.0, 2.0).is_none());
    let e = short_run(0.05, 2.0).unwrap();
    let v = verdict(&[e]);
    assert_eq!((v.kind, v.status(), v.exit_code()), (Severity::Short, RunStatus::Ok, 0));
    assert!(v.text.starts_with("too short: the run is 0.05 s long"), "{}", v.text);
}

#[test]
fn link_events_are_information() {
    let e = Event::new(None, EventKind::Link, "zenoh: link up");
    assert_eq!(judged(&[e]).0, Severity::Healthy);
}

#[test]
fn the_most_severe_event_is_the_cause_and_the_first_of_them_is_named() {
    let fault = Event::plant_fault(&PlantFault {
        kind: FaultKind::Device,
        k: 10,
        t_s: 0.01,
        code: Some("0x001B".into()),
        text: "the drive left OP".into(),
    });
    let ss = SafeStopCounters { safe_stops: 1, fault_stops: 1, ..Default::default() };
    let mut events = vec![fault, lost("identifier", false, false)];
    events.extend(count_events(&ss, 3, (0, 0.0)));
    let v = verdict(&events);
    assert_eq!(v.kind, Severity::Faulted);
    assert!(v.text.starts_with("faulted: device fault 0x001B"), "{}", v.text);
    // a plant lost after the fault fails the run, and is named first
    events.push(lost("plant", false, true));
    events.push(lost("controller", false, true));
    let v = verdict(&events);
    assert_eq!(v.kind, Severity::Failed);
    assert!(v.text.contains("plant lost") && v.text.contains("(and 1 more, see events)"), "{}", v.text);
}

#[test]
fn times_are_rounded_to_the_nanosecond() {
    assert_eq!(round_ns(5.9999 + 0.0001), 6.0);
    assert_eq!(format!("{}", round_ns(2.9672000000000005)), "2.9672");
    let e = Event::new(Some(0.1 + 0.2), EventKind::Link, "x");
    assert_eq!(e.t_s, Some(0.3));
}

#[test]
fn events_are_typed_in_summary_json() {
    let e = lost("controller", false, false);
    let j = serde_json::to_value(&e).unwrap();
    assert_eq!(j["kind"], "process_lost");
    assert_eq!(j["role"], "controller");
    assert_eq!(j["t_s"], 1.25);
    assert_eq!(serde_json::from_value::<Event>(j).unwrap(), e);
}
