//! Unknown bounds (docs/unknown-bounds.md): the `follow_smi` bounds rule against the
//! paper's `shrink`, on plants whose θ lies outside ρ̂(0).
//!
//! * bit-identical to `shrink` when θ is inside ρ̂(0), for every embedded scenario;
//! * a few cases of the sweep (the full table: `sweep_table`, ignored, command in the doc):
//!   max |e| last 2 s ≤ fixed-arc's and ≤ 3× smi-arc's with a correct ρ̂(0), θ inside ρ̂
//!   from the relocation on, ρ̂ never beyond the evidence;
//! * random plants outside ρ̂(0): the relocated ρ̂ contains the exact set of θ consistent
//!   with all SMI data so far (ball ∩ slabs, clarabel);
//! * outliers: no relocation caused by the spikes, even by spikes that corrupt what the
//!   paper's rule shrinks to;
//! * an infeasible task is reported with its figure.

#[path = "../identifier/tests/support/exact.rs"]
mod exact;

use smiarc::metrics::RunMetrics;
use smiarc::simulate::simulate;
use smiarc::summary::Summary;
use smiarc_contract::scenario::EMBEDDED;
use smiarc_contract::{load_scenario, Scenario};
use smiarc_controller::trajectory::DesiredTrajectory;
use smiarc_controller::{ControllerCore, ControllerKind};
use smiarc_identifier::smi::{SmiStatus, SmiStep};
use smiarc_identifier::SmiCore;
use smiarc_plant::ClassOnePlant;
use std::cell::RefCell;

fn tempdir(tag: &str) -> std::path::PathBuf {
    let tag: String = tag.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
    let d = std::env::temp_dir().join(format!("smiarc-test-{}-ub-{tag}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sim(sc: &Scenario, kind: ControllerKind, trace_every: u64, tag: &str) -> Summary {
    let dir = tempdir(tag);
    let s = simulate(sc, kind, &dir, &smiarc::record::Recording::every(trace_every).without_mcap()).expect("simulate");
    let _ = std::fs::remove_dir_all(&dir);
    s
}

fn scenario(name: &str, sets: &[String]) -> Scenario {
    load_scenario(name, sets).unwrap_or_else(|e| panic!("{name} {sets:?}: {e}"))
}

fn list(v: &[f64]) -> String {
    format!("[{}]", v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(","))
}

/// `simulate`'s loop (src/simulate.rs, same order), with the run's metrics and two hooks:
/// `on_smi` after an SMI step's β was handed over, `on_step` after each control step.
fn drive(
    sc: &Scenario,
    on_smi: &mut dyn FnMut(f64, &SmiStep, &SmiCore, &ControllerCore),
    on_step: &mut dyn FnMut(f64, &ControllerCore),
) -> RunMetrics {
    let mut plant = ClassOnePlant::from_scenario(sc);
    let outliers = ClassOnePlant::outliers_from_scenario(sc);
    let mut smi = SmiCore::from_scenario(sc);
    let mut ctrl = ControllerCore::from_scenario(sc, ControllerKind::SmiArc);
    let mut metrics = RunMetrics::new(sc.rates.control_period_s, &sc.plant.theta);
    let h = sc.rates.control_period_s;
    let mut xbar = vec![0.0; sc.model.order];
    let mut u_held = 0.0;
    for k in 0..sc.steps() {
        let t = k as f64 * h;
        outliers.measure(k, plant.state(), &mut xbar);
        if let Some(step) = smi.push_sample(&xbar, u_held, t) {
            let (bl, bu) = smi.bounds();
            ctrl.apply_bounds(t, bl, bu, step.consistent);
            on_smi(t, &step, &smi, &ctrl);
        }
        let out = ctrl.step(t, &xbar);
        let (rl, ru) = ctrl.rho();
        metrics.control_step(t, out.e, out.u, out.saturated, rl, ru);
        on_step(t, &ctrl);
        plant.step(out.u);
        u_held = out.u;
    }
    metrics
}

// ---------------------------------------------------------------------------------------
// θ inside ρ̂(0): follow_smi is the paper's rule, bit for bit
// ---------------------------------------------------------------------------------------

#[test]
fn follow_smi_is_bit_identical_to_shrink_with_theta_inside_rho0_in_every_embedded_scenario() {
    for (name, _) in EMBEDDED {
        let base = scenario(name, &[]);
        let c = &base.controller;
        let inside = (0..base.n_params())
            .all(|i| c.rho_lower0[i] <= base.plant.theta[i] && base.plant.theta[i] <= c.rho_upper0[i]);
        // a scenario whose plant lies outside ρ̂(0) (outside-bounds) runs with the paper's plant
        let theta = if inside { vec![] } else { vec!["plant.theta=[0.1,0.1,0.1,0.0]".to_string()] };
        let with = |rule: &str| {
            let mut sets = theta.clone();
            sets.push(format!("controller.bounds_rule={rule}"));
            scenario(name, &sets)
        };
        let a = sim(&with("shrink"), ControllerKind::SmiArc, 1, &format!("{name}-shrink"));
        let b = sim(&with("follow_smi"), ControllerKind::SmiArc, 1, &format!("{name}-follow"));
        assert_eq!(b.relocations, 0, "{name}: follow_smi relocated with θ inside ρ̂(0)");
        assert!(b.consistent_beta > 0, "{name}: the identifier flagged no β consistent");
        assert_eq!(a.trace_rows, b.trace_rows);
        assert_eq!(a.trace_sha256, b.trace_sha256, "{name}: follow_smi differs from shrink");
        assert_eq!(a.bounds_final, b.bounds_final, "{name}");
    }
}

// ---------------------------------------------------------------------------------------
// the sweep
// ---------------------------------------------------------------------------------------

/// The paper's ρ̂(0), widened past θ where it misses it by 20 % of its width: what a user
/// who knew the range would have set ("a correct ρ̂(0)").
fn correct_rho0(sc: &Scenario) -> (Vec<f64>, Vec<f64>) {
    let c = &sc.controller;
    let (mut lo, mut up) = (c.rho_lower0.clone(), c.rho_upper0.clone());
    for (i, th) in sc.plant.theta.iter().enumerate() {
        let w = 0.2 * (up[i] - lo[i]);
        if *th > up[i] {
            up[i] = th + w;
        }
        if *th < lo[i] {
            lo[i] = th - w;
        }
    }
    (lo, up)
}

/// x̄(0) = x̄_d(0): the plant starts on the trajectory (from rest, a plant with M ≥ 0.24 never
/// catches up with 20 N, whatever the controller: docs/unknown-bounds.md).
fn on_trajectory(sc: &Scenario) -> String {
    let mut xd = vec![0.0; sc.model.order + 1];
    DesiredTrajectory::from_scenario(sc).derivatives(0.0, &mut xd);
    format!("plant.x0={}", list(&xd[..sc.model.order]))
}

/// One sweep case: the figures of the table row and what the per-step checks saw.
#[derive(Debug, Clone)]
pub struct SweepRow {
    theta: Vec<f64>,
    follow: f64,
    shrink: f64,
    fixed: f64,
    correct: f64,
    relocated_at: Option<f64>,
    /// θ inside ρ̂ at every period from the relocation on.
    inside_since: bool,
    /// ρ̂ inside the evidence (∩ of the consistent β's, recomputed here) at every period
    /// from the relocation on, and the targets equal to it.
    within_evidence: bool,
    infeasible: bool,
    need: f64,
}

/// The per-step checks of a follow_smi run: E (∩ of the consistent β's, recomputed here),
/// the E before the last update, and what was seen after the relocation.
struct Checks {
    ev_l: Vec<f64>,
    ev_u: Vec<f64>,
    prev_l: Vec<f64>,
    prev_u: Vec<f64>,
    inside_since: bool,
    within: bool,
    relocated: bool,
}

impl Checks {
    fn smi_step(&mut self, step: &SmiStep, smi: &SmiCore, ctrl: &ControllerCore) {
        if step.consistent {
            let (bl, bu) = smi.bounds();
            (self.prev_l, self.prev_u) = (self.ev_l.clone(), self.ev_u.clone());
            for i in 0..self.ev_l.len() {
                let (l, u) = (self.ev_l[i].max(bl[i]), self.ev_u[i].min(bu[i]));
                if l <= u {
                    (self.ev_l[i], self.ev_u[i]) = (l, u);
                }
            }
        }
        if ctrl.relocation_counters().relocations > 0 {
            let (tl, tu) = ctrl.shrink().targets();
            self.within &= tl == self.ev_l.as_slice() && tu == self.ev_u.as_slice();
            if !self.relocated {
                // at the relocation ρ̂ jumps onto E itself
                (self.prev_l, self.prev_u) = (self.ev_l.clone(), self.ev_u.clone());
            }
            self.relocated = true;
        }
    }

    fn control_step(&mut self, theta: &[f64], ctrl: &ControllerCore) {
        if !self.relocated {
            return;
        }
        let (rl, ru) = ctrl.rho();
        for i in 0..theta.len() {
            self.inside_since &= rl[i] <= theta[i] && theta[i] <= ru[i];
            // during a ramp ρ̂ lies between the last two evidence sets: inside the older
            self.within &= rl[i] >= self.prev_l[i] && ru[i] <= self.prev_u[i];
        }
    }
}

fn sweep_case(theta: &[f64], with_shrink: bool) -> SweepRow {
    let base = scenario("paper", &[format!("plant.theta={}", list(theta))]);
    let start = on_trajectory(&base);
    let sets = |extra: &[String]| {
        let mut s = vec![format!("plant.theta={}", list(theta)), start.clone()];
        s.extend_from_slice(extra);
        scenario("paper", &s)
    };
    let follow_sc = sets(&["controller.bounds_rule=follow_smi".to_string()]);
    let tag = list(theta);
    // follow_smi with per-step checks, in the loop of `simulate`
    let p = base.n_params();
    let st = RefCell::new(Checks {
        ev_l: vec![f64::NEG_INFINITY; p],
        ev_u: vec![f64::INFINITY; p],
        prev_l: vec![f64::NEG_INFINITY; p],
        prev_u: vec![f64::INFINITY; p],
        inside_since: true,
        within: true,
        relocated: false,
    });
    let m = drive(&follow_sc, &mut |_, step, smi, ctrl| st.borrow_mut().smi_step(step, smi, ctrl), &mut |_, ctrl| {
        st.borrow_mut().control_step(theta, ctrl)
    });
    let Checks { inside_since, within, relocated, .. } = st.into_inner();
    let follow = m.max_abs_error_last2s().unwrap();
    let fol_sum = sim(&follow_sc, ControllerKind::SmiArc, 0, &format!("{tag}-follow"));
    assert_eq!(fol_sum.max_abs_error_last2s, Some(follow), "{tag}: the test's loop differs from simulate");
    let fixed = sim(&sets(&[]), ControllerKind::FixedArc, 0, &format!("{tag}-fixed")).max_abs_error_last2s.unwrap();
    let (lo, up) = correct_rho0(&base);
    let correct_sc =
        sets(&[format!("controller.rho_lower0={}", list(&lo)), format!("controller.rho_upper0={}", list(&up))]);
    let correct = sim(&correct_sc, ControllerKind::SmiArc, 0, &format!("{tag}-correct")).max_abs_error_last2s.unwrap();
    let shrink = if with_shrink {
        sim(&sets(&[]), ControllerKind::SmiArc, 0, &format!("{tag}-shrink")).max_abs_error_last2s.unwrap()
    } else {
        f64::NAN
    };
    SweepRow {
        theta: theta.to_vec(),
        follow,
        shrink,
        fixed,
        correct,
        relocated_at: fol_sum.first_relocation_s,
        inside_since: relocated && inside_since,
        within_evidence: relocated && within,
        infeasible: fol_sum.infeasible.is_some(),
        need: fol_sum.required_input.map(|n| n.at_least_n).unwrap_or(f64::NAN),
    }
}

fn assert_acceptance(r: &SweepRow) {
    let tag = list(&r.theta);
    assert!(r.relocated_at.is_some(), "{tag}: no relocation");
    assert!(r.inside_since, "{tag}: θ left ρ̂ after the relocation");
    assert!(r.within_evidence, "{tag}: ρ̂ beyond the evidence");
    assert!(r.follow <= r.fixed, "{tag}: follow_smi {} > fixed-arc {}", r.follow, r.fixed);
    assert!(
        r.follow <= 3.0 * r.correct,
        "{tag}: follow_smi {} > 3 × smi-arc with correct ρ̂(0) {}",
        r.follow,
        r.correct
    );
}

/// Three cases of the sweep: one coordinate above ρ̂(0), one below, and four outside at once.
#[test]
fn sweep_cases_meet_the_acceptance() {
    for theta in [[0.1, 0.8, 0.1, 0.0], [0.1, 0.1, 0.1, -0.8], [0.22, 0.7, 0.7, 0.6]] {
        let r = sweep_case(&theta, false);
        assert_acceptance(&r);
        assert!(!r.infeasible);
    }
}

/// The whole sweep as the markdown table of docs/unknown-bounds.md (release build:
/// `cargo test --release --test unknown_bounds -- --ignored --nocapture sweep_table`).
#[test]
#[ignore]
fn sweep_table() {
    let cases: &[[f64; 4]] = &[
        [0.22, 0.1, 0.1, 0.0],
        [0.25, 0.1, 0.1, 0.0],
        [0.1, 0.65, 0.1, 0.0],
        [0.1, 0.8, 0.1, 0.0],
        [0.1, 0.1, 0.65, 0.0],
        [0.1, 0.1, 0.8, 0.0],
        [0.1, 0.1, 0.1, 0.7],
        [0.1, 0.1, 0.1, -0.8],
        [0.22, 0.8, 0.1, 0.0],
        [0.1, 0.8, 0.8, 0.0],
        [0.1, 0.8, 0.8, 0.7],
        [0.22, 0.7, 0.7, 0.6],
        [0.25, 0.8, 0.8, 0.7],
    ];
    println!("| θ = [M, B, A_f, d̄] | follow_smi | shrink (paper) | fixed-arc | smi-arc, correct ρ̂(0) | follow / fixed | follow / correct | relocated at | θ ∈ ρ̂ since | ρ̂ ⊆ evidence | needs ≥ (N) | verdict |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for theta in cases {
        let r = sweep_case(theta, true);
        let ok = r.relocated_at.is_some()
            && r.inside_since
            && r.within_evidence
            && r.follow <= r.fixed
            && r.follow <= 3.0 * r.correct;
        println!(
            "| {} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.3} | {:.2} | {} | {} | {} | {:.1}{} | {} |",
            list(theta),
            r.follow,
            r.shrink,
            r.fixed,
            r.correct,
            r.follow / r.fixed,
            r.follow / r.correct,
            r.relocated_at.map(|t| format!("{t:.2} s")).unwrap_or_else(|| "—".into()),
            if r.inside_since { "yes" } else { "**no**" },
            if r.within_evidence { "yes" } else { "**no**" },
            r.need,
            if r.infeasible { " (**infeasible**)" } else { "" },
            if ok { "met" } else { "**not met**" }
        );
    }
}

// ---------------------------------------------------------------------------------------
// random plants outside ρ̂(0) against the exact feasible set
// ---------------------------------------------------------------------------------------

struct XorShift(u64);
impl XorShift {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// Random motor plants with at least one parameter outside ρ̂(0), 2 s each: after the
/// relocation, every 5th SMI step, ρ̂'s targets contain the exact coordinate bounds of
/// {θ : ‖θ − θc(0)‖² ≤ p0, |y'_j − φ'_jᵀθ| ≤ 1 for every SMI datum j so far} (clarabel),
/// and θ itself.
#[test]
fn relocated_bounds_contain_every_theta_consistent_with_the_data_for_random_plants() {
    let mut rng = XorShift(0x15_u64 << 32 | 0x5EED);
    let mut relocated = 0;
    let mut solved = 0;
    let plants = 6;
    for n in 0..plants {
        let mut theta = [rng.range(0.05, 0.2), rng.range(0.0, 0.5), rng.range(0.0, 0.5), rng.range(-0.5, 0.5)];
        // one coordinate (in turn) outside ρ̂(0) by a clear margin (a θ that misses ρ̂(0)
        // by a hair is refuted only once β is narrower than the miss), another maybe too
        let out = n % 4;
        theta[out] = if out == 0 { rng.range(0.21, 0.23) } else { rng.range(0.65, 0.8) };
        if out == 3 && n % 2 == 1 {
            theta[3] = -theta[3];
        }
        let also = (out + 1 + n % 3) % 4;
        if also != 0 && rng.unit() < 0.5 {
            theta[also] = rng.range(0.55, 0.8);
        }
        let base = scenario("paper", &[format!("plant.theta={}", list(&theta))]);
        let sc = scenario(
            "paper",
            &[
                format!("plant.theta={}", list(&theta)),
                on_trajectory(&base),
                "controller.bounds_rule=follow_smi".into(),
                "duration_s=2".into(),
            ],
        );
        let (c0, p0) = (sc.identifier.theta_c0.clone(), sc.identifier.p0);
        let mut data: Vec<(Vec<f64>, f64)> = Vec::new();
        let mut since = 0;
        let mut failures: Vec<String> = Vec::new();
        drive(
            &sc,
            &mut |t, step, smi, ctrl| {
                if matches!(step.status, SmiStatus::Updated | SmiStatus::Skipped) {
                    let (phi, y) = smi.last_datum();
                    data.push((phi.iter().copied().collect(), y));
                }
                if ctrl.relocation_counters().relocations == 0 {
                    return;
                }
                since += 1;
                if since % 5 != 1 {
                    return;
                }
                let (tl, tu) = ctrl.shrink().targets();
                for i in 0..4 {
                    if !(tl[i] <= theta[i] && theta[i] <= tu[i]) {
                        failures.push(format!("t = {t:.2}: θ_{i} = {} outside [{}, {}]", theta[i], tl[i], tu[i]));
                    }
                    for (sign, target) in [(1.0, tl[i]), (-1.0, tu[i])] {
                        let Some(ext) = exact::exact_bound(&c0, p0, &data, i, sign) else { continue };
                        solved += 1;
                        let tol = 1e-6 * (1.0 + ext.abs());
                        if sign * (ext - target) < -tol {
                            failures.push(format!("t = {t:.2}: θ_{i} bound {target} excludes exact {ext}"));
                        }
                    }
                }
            },
            &mut |_, _| {},
        );
        assert!(failures.is_empty(), "plant {}: {failures:?}", list(&theta));
        relocated += (since > 0) as usize;
    }
    assert_eq!(relocated, plants, "every plant outside ρ̂(0) must relocate within 2 s");
    assert!(solved >= 8 * plants * 4, "only {solved} exact bounds solved");
}

// ---------------------------------------------------------------------------------------
// outliers
// ---------------------------------------------------------------------------------------

/// SMI steps (times) at which a spike of the outliers scenario is within the hold-off.
fn near_spike(sc: &Scenario, t: f64) -> bool {
    let every = sc.plant.outlier_every as f64 * sc.rates.control_period_s;
    let since = t % every;
    t >= every - 1e-9 && since <= sc.identifier.evidence_holdoff_s + 1e-9
}

#[test]
fn outliers_with_follow_smi_relocate_nothing() {
    // the outliers scenario: the spikes reach the identifier (divergences), every one of
    // them withholds the consistent flag for its hold-off, and nothing relocates (the run
    // is the paper's, bit for bit: see the first test)
    let sc = scenario("outliers", &["controller.bounds_rule=follow_smi".into(), "duration_s=10".into()]);
    let (mut flagged, mut withheld_near_spikes, mut diverged) = (0u64, 0u64, 0u64);
    let mut reloc = 0;
    let m = drive(
        &sc,
        &mut |t, s, _, ctrl| {
            flagged += s.consistent as u64;
            diverged += matches!(s.status, SmiStatus::Diverged(_)) as u64;
            withheld_near_spikes += (near_spike(&sc, t) && !s.consistent) as u64;
            reloc = ctrl.relocation_counters().relocations;
        },
        &mut |_, _| {},
    );
    let spikes = (sc.duration_s / (sc.plant.outlier_every as f64 * sc.rates.control_period_s)).ceil() as u64 - 1;
    let holdoff = (sc.identifier.evidence_holdoff_s / sc.rates.smi_period_s).ceil() as u64;
    assert!(diverged >= spikes, "{diverged} divergences for {spikes} spikes");
    assert_eq!(withheld_near_spikes, spikes * (1 + holdoff), "β withheld around the spikes");
    assert!(flagged > 300, "the identifier flagged only {flagged} β consistent");
    assert_eq!(reloc, 0, "a relocation in the outliers scenario");
    assert!(m.theta_inside_bounds_always());
    // spikes ten times larger, on a plant at the edge of ρ̂(0) (M = 0.1995 of ρ̂_u(0) = 0.2),
    // corrupt what the paper's rule shrinks to (θ leaves ρ̂ under both rules), and still
    // relocate nothing: follow_smi never acts on the evidence around a detected spike
    let edge = |rule: &str| {
        let sets = [
            "plant.theta=[0.1995,0.1,0.1,0.0]",
            "plant.outlier_every=5050",
            "plant.outlier_magnitude=5",
            "duration_s=10",
            &format!("controller.bounds_rule={rule}"),
        ];
        scenario("outliers", &sets.map(String::from))
    };
    let mut reloc = 0;
    let m = drive(&edge("follow_smi"), &mut |_, _, _, c| reloc = c.relocation_counters().relocations, &mut |_, _| {});
    assert_eq!(reloc, 0, "the large spikes relocated ρ̂");
    let paper = sim(&edge("shrink"), ControllerKind::SmiArc, 0, "edge-shrink");
    assert!(
        !paper.theta_inside_bounds_always,
        "the large spikes should corrupt the paper's ρ̂ (else this case shows nothing)"
    );
    assert_eq!(m.theta_inside_bounds_always(), paper.theta_inside_bounds_always);
    assert_eq!(m.max_abs_error_last2s(), paper.max_abs_error_last2s, "follow_smi is the paper's rule here");
}

#[test]
fn outliers_with_theta_outside_relocate_on_clean_evidence_only() {
    let sc = scenario(
        "outliers",
        &["plant.theta=[0.22,0.7,0.1,0.0]".into(), "controller.bounds_rule=follow_smi".into(), "duration_s=10".into()],
    );
    let mut reloc = None;
    let mut inside_since = true;
    let theta = sc.plant.theta.clone();
    drive(
        &sc,
        &mut |t, _, _, ctrl| {
            if reloc.is_none() && ctrl.relocation_counters().relocations > 0 {
                reloc = Some(t);
            }
        },
        &mut |_, ctrl| {
            if ctrl.relocation_counters().relocations > 0 {
                let (l, u) = ctrl.rho();
                inside_since &= (0..4).all(|i| l[i] <= theta[i] && theta[i] <= u[i]);
            }
        },
    );
    let t = reloc.expect("θ outside ρ̂(0): a relocation");
    assert!(!near_spike(&sc, t), "relocated at {t} s, within a spike's hold-off");
    assert!(inside_since, "θ left ρ̂ after the relocation");
}

// ---------------------------------------------------------------------------------------
// infeasible tasks are said
// ---------------------------------------------------------------------------------------

#[test]
fn an_infeasible_task_is_reported_with_its_figure() {
    let base = scenario("paper", &[]);
    let sets = |theta: &str| vec![format!("plant.theta={theta}"), on_trajectory(&base), "duration_s=1".into()];
    // M = 0.25, B = A_f = 0.8, d̄ = 0.7: the trajectory needs about 21.6 N of u_max = 20 N
    let s = sim(&scenario("paper", &sets("[0.25,0.8,0.8,0.7]")), ControllerKind::SmiArc, 0, "infeasible");
    let need = s.infeasible.expect("infeasible task not reported");
    assert!(need.at_least_n > 20.0 && need.at_least_n < 23.0, "{need:?}");
    assert!(need.at_center_n >= need.at_least_n && need.at_center_n < 23.0, "{need:?}");
    assert_eq!(need.u_max_n, 20.0);
    assert!(need.t_s <= 0.5, "reported only at {} s", need.t_s);
    assert!(s.human().contains("infeasible task"), "{}", s.human());
    // the paper's plant: feasible, and the summary has the figure
    let s = sim(&scenario("paper", &sets("[0.1,0.1,0.1,0.0]")), ControllerKind::SmiArc, 0, "feasible");
    assert!(s.infeasible.is_none(), "{:?}", s.infeasible);
    let need = s.required_input.expect("required input");
    assert!(need.at_least_n > 7.0 && need.at_least_n < 10.0, "{need:?}");
}
