use super::*;

const LIM: MoveLimits = MoveLimits { v_max: 0.5, a_max: 5.0, j_max: 200.0 };

fn pick_and_place() -> Vec<PlannedMove> {
    [0.2, -0.1, 0.0].iter().map(|&target| PlannedMove { target, dwell_s: 0.5 }).collect()
}

fn planned(start: f64, repeat: u32) -> MovesProfile {
    match MovesProfile::plan(start, &pick_and_place(), repeat, LIM) {
        Ok(p) => p,
        Err(e) => panic!("plan: {e:?}"),
    }
}

#[test]
fn sampled_at_the_period_the_limits_hold() {
    let prof = planned(0.0, 2);
    let h = 1e-4;
    let (mut s, mut prev) = ([0.0; 4], [0.0; 4]);
    let steps = (prof.end() / h) as usize + 10;
    let (mut v_peak, mut a_peak) = (0.0f64, 0.0f64);
    for k in 0..steps {
        prof.sample(k as f64 * h, &mut s);
        assert!(s[1].abs() <= LIM.v_max * (1.0 + 1e-9), "|ẋ_d| = {} at k = {k}", s[1]);
        assert!(s[2].abs() <= LIM.a_max * (1.0 + 1e-9), "|ẍ_d| = {} at k = {k}", s[2]);
        assert!(s[3].abs() <= LIM.j_max * (1.0 + 1e-9), "|x⃛_d| = {} at k = {k}", s[3]);
        if k > 0 {
            let jerk = (s[2] - prev[2]) / h;
            assert!(jerk.abs() <= LIM.j_max * 1.01, "finite-difference jerk {jerk} at k = {k}");
        }
        v_peak = v_peak.max(s[1].abs());
        a_peak = a_peak.max(s[2].abs());
        prev = s;
    }
    // the moves are long enough to reach both limits (a profile that crawls would pass above)
    assert!(v_peak > 0.99 * LIM.v_max && a_peak > 0.99 * LIM.a_max, "peaks {v_peak}, {a_peak}");
}

#[test]
fn position_velocity_and_acceleration_are_continuous() {
    let prof = planned(0.05, 1);
    for w in prof.segments.windows(2) {
        let (a, b) = (w[0], w[1]);
        let mut left = [0.0; 3];
        // the previous segment's state at the next one's start, by its own cubic
        let d = b.t0 - a.t0;
        left[0] = a.p + d * (a.v + d * (a.a / 2.0 + d * a.j / 6.0));
        left[1] = a.v + d * (a.a + d * a.j / 2.0);
        left[2] = a.a + d * a.j;
        for (i, (l, r)) in left.iter().zip([b.p, b.v, b.a]).enumerate() {
            assert!((l - r).abs() < 1e-9, "derivative {i} jumps by {} at t = {}", l - r, b.t0);
        }
    }
}

#[test]
fn each_target_is_reached_exactly_and_held_at_rest_for_its_dwell() {
    let prof = planned(0.0, 6);
    let d = prof.dwells();
    assert_eq!(d.len(), 18);
    let mut s = [0.0; 3];
    for (i, w) in d.iter().enumerate() {
        assert_eq!(w.target, [0.2, -0.1, 0.0][i % 3], "dwell {i}");
        assert!((w.end - w.start - 0.5).abs() < 1e-12, "dwell {i} lasts {}", w.end - w.start);
        for f in [0.0, 0.3, 0.999] {
            prof.sample(w.start + f * (w.end - w.start), &mut s);
            assert_eq!(s, [w.target, 0.0, 0.0], "dwell {i} at fraction {f}");
        }
    }
    // 0 → 0.2 → −0.1 → 0: 0.525 + 0.725 + 0.325 s of motion and 1.5 s of dwells, six times
    assert!((prof.end() - 6.0 * 3.075).abs() < 1e-3, "end {}", prof.end());
    prof.sample(prof.end() + 100.0, &mut s);
    assert_eq!(s, [0.0, 0.0, 0.0], "after the last dwell the last target holds");
}

#[test]
fn before_the_first_move_the_start_holds() {
    let prof = planned(0.137, 1);
    let mut s = [9.0; 5];
    prof.sample(-1.0, &mut s);
    assert_eq!(s[..3], [0.137, 0.0, 0.0]);
    assert_eq!(s[4], 0.0, "entries beyond the jerk are 0");
    assert_eq!(prof.position(0.0), 0.137);
}

#[test]
fn a_move_to_where_the_axis_stands_is_only_a_dwell() {
    let moves = [PlannedMove { target: 0.1, dwell_s: 0.25 }];
    let prof = match MovesProfile::plan(0.1, &moves, 1, LIM) {
        Ok(p) => p,
        Err(e) => panic!("{e:?}"),
    };
    assert_eq!(prof.dwells()[0].start, 0.0);
    assert!((prof.end() - 0.25).abs() < 1e-15);
    assert_eq!(prof.position(0.2), 0.1);
}
