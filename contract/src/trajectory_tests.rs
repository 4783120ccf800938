use crate::scenario::{load_scenario, Scenario};

fn moves() -> Scenario {
    match load_scenario("moves", &[]) {
        Ok(sc) => sc,
        Err(e) => panic!("the embedded moves scenario: {e}"),
    }
}

/// The error of a scenario that must be refused: (field, rule).
fn refused(sc: &Scenario) -> (String, String) {
    match sc.validate() {
        Err(e) => (e.field, e.rule),
        Ok(()) => panic!("accepted: {:?}", sc.trajectory),
    }
}

#[test]
fn the_embedded_moves_scenario_is_valid_and_replaces_the_base_sine() {
    let sc = moves();
    assert_eq!(sc.trajectory.kind, super::TrajectoryKind::Moves);
    assert_eq!(sc.trajectory.amplitude, None, "the base's sine fields are not merged in");
    assert_eq!(sc.trajectory.moves.len(), 3);
    assert_eq!(sc.plant.travel, Some([-0.15, 0.25]));
}

#[test]
fn limits_that_are_not_positive_are_named() {
    for (name, bad) in [("v_max", 0.0), ("a_max", -1.0), ("j_max", f64::NAN)] {
        let mut sc = moves();
        match name {
            "v_max" => sc.trajectory.v_max = Some(bad),
            "a_max" => sc.trajectory.a_max = Some(bad),
            _ => sc.trajectory.j_max = Some(bad),
        }
        let (field, rule) = refused(&sc);
        assert_eq!(field, format!("trajectory.{name}"));
        assert!(rule.contains("> 0"), "{rule}");
    }
    let mut sc = moves();
    sc.trajectory.j_max = None;
    assert_eq!(refused(&sc), ("trajectory.j_max".into(), "is required for kind = \"moves\"".into()));
}

#[test]
fn a_bad_move_is_named_by_its_index() {
    let mut sc = moves();
    sc.trajectory.moves[2].target = f64::INFINITY;
    assert_eq!(refused(&sc).0, "trajectory.moves[2].target");
    let mut sc = moves();
    sc.trajectory.moves[1].dwell_s = -0.5;
    assert_eq!(refused(&sc).0, "trajectory.moves[1].dwell_s");
    let mut sc = moves();
    sc.trajectory.moves.clear();
    assert_eq!(refused(&sc).0, "trajectory.moves");
    let mut sc = moves();
    sc.trajectory.repeat = Some(0);
    assert_eq!(refused(&sc).0, "trajectory.repeat");
}

#[test]
fn fields_of_another_kind_are_refused() {
    let mut sc = moves();
    sc.trajectory.amplitude = Some(0.5);
    let (field, rule) = refused(&sc);
    assert_eq!(field, "trajectory.amplitude");
    assert!(rule.starts_with("does not apply to kind = \"moves\" (its fields: moves, repeat"), "{rule}");
    let err = load_scenario("paper", &["trajectory.v_max=1.0".into()]).err();
    assert_eq!(err.map(|e| e.field), Some("trajectory.v_max".into()));
    let err = load_scenario("paper", &["trajectory.kind=\"moves\"".into()]).err();
    assert_eq!(err.map(|e| e.field), Some("trajectory.amplitude".into()), "a sine's fields left over");
}

#[test]
fn moves_need_an_order_of_at_most_two() {
    let mut sc = moves();
    sc.model.order = 3;
    sc.plant.x0 = vec![0.0; 3];
    let (field, rule) = refused(&sc);
    assert_eq!(field, "trajectory.kind");
    assert!(rule.contains("model.order must be 1 or 2 (got 3)"), "{rule}");
}

#[test]
fn a_move_that_leaves_the_travel_is_refused_with_its_time_and_value() {
    let mut sc = moves();
    sc.plant.travel = Some([-0.15, 0.15]);
    let (field, rule) = refused(&sc);
    assert_eq!(field, "trajectory.moves[0].target", "{rule}");
    assert!(rule.starts_with("the trajectory leaves plant.travel = [-0.15, 0.15] m: x_d = 0.150"), "{rule}");
    assert!(rule.contains(" m > x_max at t = "), "{rule}");
    // the first move crosses 0.15 m while cruising at 0.5 m/s: between 0.3 and 0.4 s
    let t: f64 = rule.rsplit("t = ").next().and_then(|s| s.trim_end_matches(" s").parse().ok()).unwrap_or(-1.0);
    assert!(t > 0.3 && t < 0.4, "{rule}");
    // the second move (to −0.1) against a lower limit
    let mut sc = moves();
    sc.plant.travel = Some([-0.05, 0.25]);
    let (field, rule) = refused(&sc);
    assert_eq!(field, "trajectory.moves[1].target");
    assert!(rule.contains("x_d = -0.05") && rule.contains(" m < x_min at t = "), "{rule}");
}

#[test]
fn a_sine_that_leaves_the_travel_is_refused_at_the_first_sample_outside() {
    let sc = load_scenario("paper", &[]).map(|mut sc| {
        sc.plant.travel = Some([-0.4, 0.4]);
        sc
    });
    let (field, rule) = refused(&sc.unwrap_or_else(|e| panic!("{e}")));
    assert_eq!(field, "trajectory.amplitude");
    // 0.5·sin(4πt) = 0.4 at t = asin(0.8)/(4π) = 0.07379 s: the next 0.1 ms sample
    assert!(rule.ends_with("t = 0.0738 s"), "{rule}");
}

#[test]
fn a_travel_must_be_ordered_and_hold_the_start() {
    let mut sc = moves();
    sc.plant.travel = Some([0.25, -0.15]);
    assert_eq!(refused(&sc).0, "plant.travel");
    let mut sc = moves();
    sc.plant.x0[0] = 0.3;
    let (field, rule) = refused(&sc);
    assert_eq!(field, "plant.x0[0]");
    assert!(rule.contains("outside plant.travel = [-0.15, 0.25] m (got 0.3)"), "{rule}");
}

fn excite() -> Scenario {
    match load_scenario("excite", &[]) {
        Ok(sc) => sc,
        Err(e) => panic!("the embedded excite scenario: {e}"),
    }
}

#[test]
fn a_bad_multisine_is_named_by_its_field() {
    let mut sc = excite();
    sc.trajectory.frequencies_hz[1] = 0.0;
    assert_eq!(refused(&sc).0, "trajectory.frequencies_hz[1]");
    let mut sc = excite();
    sc.trajectory.amplitudes.pop();
    let (field, rule) = refused(&sc);
    assert_eq!(field, "trajectory.amplitudes");
    assert!(rule.contains("one amplitude per frequency (3)"), "{rule}");
    let mut sc = excite();
    sc.trajectory.phases = vec![0.0, f64::NAN, 0.0];
    assert_eq!(refused(&sc).0, "trajectory.phases[1]");
    let mut sc = excite();
    sc.trajectory.frequencies_hz.clear();
    assert_eq!(refused(&sc).0, "trajectory.frequencies_hz");
    let mut sc = excite();
    sc.plant.travel = Some([-0.1, 0.1]);
    let (field, rule) = refused(&sc);
    assert_eq!(field, "trajectory.amplitudes");
    assert!(rule.contains("leaves plant.travel = [-0.1, 0.1] m"), "{rule}");
}

#[test]
fn a_chirp_needs_its_sweep() {
    let mut sc = excite();
    sc.trajectory.kind = super::TrajectoryKind::Chirp;
    sc.trajectory.frequencies_hz.clear();
    sc.trajectory.amplitudes.clear();
    sc.trajectory.phases.clear();
    sc.trajectory.amplitude = Some(0.1);
    sc.trajectory.f0_hz = Some(0.2);
    sc.trajectory.f1_hz = Some(3.0);
    assert_eq!(refused(&sc), ("trajectory.sweep_s".into(), "is required for kind = \"chirp\"".into()));
    sc.trajectory.sweep_s = Some(0.0);
    assert_eq!(refused(&sc).0, "trajectory.sweep_s");
    sc.trajectory.sweep_s = Some(8.0);
    assert_eq!(sc.validate(), Ok(()));
    sc.trajectory.f1_hz = Some(f64::NAN);
    assert_eq!(refused(&sc).0, "trajectory.f1_hz");
}
