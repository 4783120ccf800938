//! The paper's example reproduced in one process (issue: core), checked against the
//! acceptance figures: tracking, input bound, θ inside ρ̂, SMI consistency, shrinkage,
//! the 1 kHz variant, where SMI pays (ε = 5), and determinism.

use smiarc::record::Recording;
use smiarc::simulate::simulate;
use smiarc::summary::Summary;
use smiarc_contract::load_scenario;
use smiarc_controller::ControllerKind;

fn run(scenario: &str, sets: &[&str], kind: ControllerKind, trace_every: u64) -> Summary {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let sc = load_scenario(scenario, &sets).expect("scenario");
    let dir = tempdir(&format!("{scenario}-{kind}-{trace_every}-{}", sets.join("_")));
    let s = simulate(&sc, kind, &dir, &Recording::every(trace_every)).expect("simulate");
    let _ = std::fs::remove_dir_all(&dir);
    s
}

fn tempdir(tag: &str) -> std::path::PathBuf {
    let tag: String = tag.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
    let d = std::env::temp_dir().join(format!("smiarc-test-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn paper_scenario_meets_the_papers_claims_with_margin() {
    let s = run("paper", &[], ControllerKind::SmiArc, 0);
    assert_eq!(s.duration_s, 20.0);
    assert_eq!(s.control_period_s, 1e-4);
    assert!(s.max_abs_error_last2s.unwrap() <= 1e-5, "max |e| last 2 s = {}", s.max_abs_error_last2s.unwrap());
    assert!(s.max_abs_u.unwrap() <= 20.0, "max |u| = {:?}", s.max_abs_u);
    assert!(s.theta_inside_bounds_always, "θ left ρ̂ at {:?}", s.first_time_theta_outside_s);
    assert!(
        s.max_normalized_residual_true_theta <= 1.0,
        "true θ violates the normalised noise bound: {}",
        s.max_normalized_residual_true_theta
    );
    let r = &s.width_ratio_final;
    assert!(r[0] <= 0.02, "width of M: {} of initial", r[0]);
    assert!(r[1] <= 0.20, "width of B: {} of initial", r[1]);
    for (i, ratio) in r.iter().enumerate() {
        assert!(*ratio < 1.0, "width of {} did not shrink: {ratio}", s.parameter_names[i]);
    }
    assert!(s.obe_updates > 0);
    assert_eq!(s.obe_divergences, 0);
    // the true parameters stay inside the final bounds
    for i in 0..4 {
        assert!(s.bounds_final.lower[i] <= s.theta_true[i] && s.theta_true[i] <= s.bounds_final.upper[i]);
    }
}

#[test]
fn one_khz_variant_also_tracks_within_1e_5() {
    let s = run("paper-1khz", &[], ControllerKind::SmiArc, 0);
    assert_eq!(s.control_period_s, 1e-3);
    assert!(s.max_abs_error_last2s.unwrap() <= 1e-5, "max |e| last 2 s = {}", s.max_abs_error_last2s.unwrap());
    assert!(s.theta_inside_bounds_always);
}

#[test]
fn smi_pays_at_small_epsilon() {
    let smi = run("paper", &["controller.epsilon=5"], ControllerKind::SmiArc, 0);
    let fixed = run("paper", &["controller.epsilon=5"], ControllerKind::FixedArc, 0);
    assert!(
        fixed.max_abs_error_last2s.unwrap() >= 5.0 * smi.max_abs_error_last2s.unwrap(),
        "smi-arc {} vs fixed-arc {}",
        smi.max_abs_error_last2s.unwrap(),
        fixed.max_abs_error_last2s.unwrap()
    );
}

#[test]
fn baselines_keep_their_bounds_and_run() {
    for kind in [ControllerKind::FixedArc, ControllerKind::Drc, ControllerKind::Pid] {
        let s = run("paper", &["duration_s=2"], kind, 0);
        assert_eq!(s.bounds_final, s.bounds_initial, "{kind} must not shrink ρ̂");
        assert!(s.max_abs_u.unwrap() <= 20.0);
    }
    let drc = run("paper", &["duration_s=2"], ControllerKind::Drc, 0);
    assert_eq!(drc.theta_hat_final, vec![0.0; 4], "DRC does not adapt");
}

#[test]
fn two_runs_give_the_same_trace() {
    let a = run("paper", &["duration_s=1"], ControllerKind::SmiArc, 1);
    let b = run("paper", &["duration_s=1"], ControllerKind::SmiArc, 1);
    assert_eq!(a.trace_rows, 10_000);
    assert_eq!(a.trace_sha256.len(), 64);
    assert_eq!(a.trace_sha256, b.trace_sha256);
    let c = run("paper", &["duration_s=1", "controller.epsilon=21"], ControllerKind::SmiArc, 1);
    assert_ne!(a.trace_sha256, c.trace_sha256, "the hash must depend on the run");
}

/// Issue 11: the paper scenario integrates the plant with one RK4 step per period (it used
/// four). Its figures agree with four sub-steps to 1 %: max |e| (all and last 2 s), RMS,
/// max |u|, the saturated share and every final width.
#[test]
fn one_plant_substep_gives_the_figures_of_four_to_one_percent() {
    let sc = load_scenario("paper", &[]).expect("scenario");
    assert_eq!(sc.rates.plant_substeps, 1, "the paper scenario's default");
    // explicit, so the run folder's tag differs from the other tests' default run
    let one = run("paper", &["rates.plant_substeps=1"], ControllerKind::SmiArc, 0);
    let four = run("paper", &["rates.plant_substeps=4"], ControllerKind::SmiArc, 0);
    let close = |what: &str, a: f64, b: f64| {
        assert!((a - b).abs() <= 0.01 * b.abs(), "{what}: {a} with one sub-step, {b} with four");
    };
    close("max |e|", one.max_abs_error.unwrap(), four.max_abs_error.unwrap());
    close("max |e| last 2 s", one.max_abs_error_last2s.unwrap(), four.max_abs_error_last2s.unwrap());
    close("RMS e last 2 s", one.rms_error_last2s.unwrap(), four.rms_error_last2s.unwrap());
    close("max |u|", one.max_abs_u.unwrap(), four.max_abs_u.unwrap());
    close("saturated", one.saturated_fraction.unwrap(), four.saturated_fraction.unwrap());
    for (a, b) in one.width_ratio_final.iter().zip(&four.width_ratio_final) {
        close("final width", *a, *b);
    }
    assert_eq!(one.theta_inside_bounds_always, four.theta_inside_bounds_always);
}
