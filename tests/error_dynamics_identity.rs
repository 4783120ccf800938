//! (g) The error dynamics (32), θ_xn ṡ = u + φ_cᵀθ + Δ, checked numerically against the
//! plant's own derivatives, for the paper scenario and for random models of order n = 3
//! (and, in passing, n = 1 … 4); plus the behaviour of one `ControllerCore` step at
//! extreme and non-finite states.
//!
//! The root package has no proptest dev-dependency (and these tests may not change
//! Cargo.toml), so the random inputs come from a fixed-seed SplitMix64 stream: the cases are
//! reproducible, and a failure prints the offending input.

use smiarc_contract::model::{Basis, ModelStructure};
use smiarc_contract::scenario::Trajectory;
use smiarc_contract::{load_scenario, Scenario};
use smiarc_controller::error_dynamics::{lambda_bar, s_and_phi_c};
use smiarc_controller::trajectory::DesiredTrajectory;
use smiarc_controller::{ControllerCore, ControllerKind};
use smiarc_plant::{ClassOnePlant, Uncertainty};
use std::f64::consts::TAU;

struct SplitMix(u64);

impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [a, b).
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }
    /// ±10^U(lo, hi), sometimes exactly 0.
    fn signed_log(&mut self, lo: f64, hi: f64) -> f64 {
        if self.unit() < 0.03 {
            return 0.0;
        }
        let m = 10f64.powf(self.range(lo, hi));
        if self.unit() < 0.5 {
            -m
        } else {
            m
        }
    }
    fn index(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// One evaluation of both sides of (32). Returns (lhs, rhs, scale).
fn both_sides(
    model: &ModelStructure,
    plant: &ClassOnePlant,
    traj: &DesiredTrajectory,
    lambda: f64,
    xbar: &[f64],
    t: f64,
    u: f64,
) -> (f64, f64, f64) {
    let n = model.order;
    let p = model.n_params();
    let theta = plant.theta();
    let mut lb = vec![0.0; n];
    lambda_bar(n, lambda, &mut lb);
    let mut xd = vec![0.0; n + 1];
    traj.derivatives(t, &mut xd);
    let (mut e_bar, mut phi_c) = (vec![0.0; n], vec![0.0; p]);
    let s = s_and_phi_c(model, &lb, xbar, &xd, &mut e_bar, &mut phi_c);
    // s = λ̄ᵀē (31)
    let s_ref: f64 = (0..n).map(|i| lb[i] * (xbar[i] - xd[i])).sum();
    assert_eq!(s, s_ref, "s ≠ λ̄ᵀē at x̄={xbar:?} t={t}");
    // ṡ = Σ λ̄_i (x⁽ⁱ⁺¹⁾ − x_d⁽ⁱ⁺¹⁾) along the plant
    let x_n = plant.highest_derivative(xbar, t, u);
    let mut sdot = 0.0;
    let mut sdot_scale = 0.0;
    for i in 0..n {
        let xi1 = if i + 1 < n { xbar[i + 1] } else { x_n };
        sdot += lb[i] * (xi1 - xd[i + 1]);
        sdot_scale += lb[i].abs() * (xi1.abs() + xd[i + 1].abs());
    }
    let delta = plant.lumped_uncertainty(xbar, t);
    let lhs = theta[0] * sdot;
    let mut rhs = u + delta;
    let mut scale = u.abs() + delta.abs() + theta[0].abs() * sdot_scale;
    for j in 0..p {
        rhs += phi_c[j] * theta[j];
        scale += (phi_c[j] * theta[j]).abs();
    }
    (lhs, rhs, scale)
}

fn assert_identity(
    model: &ModelStructure,
    plant: &ClassOnePlant,
    traj: &DesiredTrajectory,
    lambda: f64,
    xbar: &[f64],
    t: f64,
    u: f64,
) {
    let (lhs, rhs, scale) = both_sides(model, plant, traj, lambda, xbar, t, u);
    assert!(lhs.is_finite() && rhs.is_finite(), "non-finite sides at x̄={xbar:?} t={t} u={u}");
    assert!(
        (lhs - rhs).abs() <= 1e-9 * scale,
        "(32) fails: θ_xn ṡ = {lhs:e}, u + φ_cᵀθ + Δ = {rhs:e} (diff {:e}, scale {scale:e}) \
         at x̄={xbar:?} t={t} u={u} θ={:?} λ={lambda} model={model:?}",
        lhs - rhs,
        plant.theta()
    );
}

fn paper() -> Scenario {
    load_scenario("paper", &[]).expect("paper scenario")
}

/// A state of order n: position O(1), derivatives of random scale (tiny to large, so the
/// steep friction shape is met on both sides of 0).
fn random_state(rng: &mut SplitMix, n: usize) -> Vec<f64> {
    (0..n).map(|i| if i == 0 { rng.range(-1.0, 1.0) } else { rng.signed_log(-6.0, 2.0) }).collect()
}

fn random_input(rng: &mut SplitMix) -> f64 {
    if rng.unit() < 0.8 {
        rng.range(-20.0, 20.0)
    } else {
        rng.signed_log(-3.0, 3.0)
    }
}

#[test]
fn error_dynamics_identity_holds_for_the_paper_scenario() {
    let sc = paper();
    let plant = ClassOnePlant::from_scenario(&sc);
    let traj = DesiredTrajectory::from_scenario(&sc);
    let mut rng = SplitMix(0x5eed_0032);
    for _ in 0..20_000 {
        let xbar = random_state(&mut rng, sc.model.order);
        let t = rng.range(0.0, sc.duration_s);
        let u = random_input(&mut rng);
        assert_identity(&sc.model, &plant, &traj, sc.controller.lambda, &xbar, t, u);
    }
    // and with random λ
    for _ in 0..2_000 {
        let xbar = random_state(&mut rng, 2);
        let lambda = 10f64.powf(rng.range(-1.0, 3.0));
        assert_identity(&sc.model, &plant, &traj, lambda, &xbar, rng.range(0.0, 20.0), random_input(&mut rng));
    }
}

fn random_basis(rng: &mut SplitMix, n: usize) -> Basis {
    match rng.index(4) {
        0 => Basis::NegState { index: rng.index(n) },
        1 => Basis::NegFriction { index: rng.index(n), sigma: 10f64.powf(rng.range(0.0, 3.0)) },
        2 => Basis::NegConstant,
        _ => Basis::NegSinPosition { pitch: rng.range(0.01, 1.0) },
    }
}

/// A random model of order n with its plant, trajectory and λ.
fn random_system(rng: &mut SplitMix, n: usize) -> (ModelStructure, ClassOnePlant, DesiredTrajectory, f64) {
    let m = 1 + rng.index(5);
    let basis: Vec<Basis> = (0..m).map(|_| random_basis(rng, n)).collect();
    let theta_xn = if rng.unit() < 0.8 { rng.range(0.05, 5.0) } else { -rng.range(0.05, 5.0) };
    let mut theta = vec![theta_xn];
    theta.extend((0..m).map(|_| rng.range(-5.0, 5.0)));
    let model = ModelStructure {
        order: n,
        sign_theta_xn: theta_xn.signum(),
        delta: 1.0,
        basis,
        parameter_names: (0..=m).map(|j| format!("theta{j}")).collect(),
        parameter_units: vec![],
    };
    let unc = Uncertainty {
        cogging_amplitude: rng.range(0.0, 0.5),
        cogging_pitch: rng.range(0.005, 1.0),
        disturbance_amplitude: rng.range(0.0, 0.5),
        disturbance_frequency_hz: rng.range(0.0, 10.0),
    };
    let x0 = vec![0.0; n];
    let plant = ClassOnePlant::new(&model, &theta, unc, &x0, 1e-4, 4);
    let (amplitude, frequency_hz) = (rng.range(0.01, 2.0), rng.range(0.1, 5.0));
    let (phase, offset) = (rng.range(0.0, TAU), rng.range(-1.0, 1.0));
    let traj = DesiredTrajectory::from_config(&Trajectory::sine(amplitude, frequency_hz, phase, offset), 0.0);
    let lambda = 10f64.powf(rng.range(-0.5, 2.0));
    (model, plant, traj, lambda)
}

#[test]
fn error_dynamics_identity_holds_for_random_third_order_models() {
    let mut rng = SplitMix(0x0003_0032);
    for _ in 0..300 {
        let (model, plant, traj, lambda) = random_system(&mut rng, 3);
        for _ in 0..100 {
            let xbar = random_state(&mut rng, 3);
            let t = rng.range(0.0, 20.0);
            let u = random_input(&mut rng);
            assert_identity(&model, &plant, &traj, lambda, &xbar, t, u);
        }
    }
}

#[test]
fn error_dynamics_identity_holds_for_orders_one_to_four() {
    let mut rng = SplitMix(0x1234_0032);
    for n in 1..=4 {
        for _ in 0..100 {
            let (model, plant, traj, lambda) = random_system(&mut rng, n);
            for _ in 0..50 {
                let xbar = random_state(&mut rng, n);
                assert_identity(&model, &plant, &traj, lambda, &xbar, rng.range(0.0, 20.0), random_input(&mut rng));
            }
        }
    }
}

/// The ṡ used above is the true time derivative of s along the plant: compare with a
/// difference quotient of s over a short RK4-integrated interval (plant clock starts at t = 0).
#[test]
fn s_dot_of_the_identity_is_the_derivative_along_the_plant() {
    let mut rng = SplitMix(0xd1ff_0032);
    for n in [2usize, 3] {
        for _ in 0..200 {
            let (model, _, traj, lambda) = random_system(&mut rng, n);
            // smooth, slowly varying terms only: keep the difference quotient accurate
            let model = ModelStructure {
                basis: model
                    .basis
                    .iter()
                    .map(|b| match *b {
                        Basis::NegFriction { index, .. } => Basis::NegFriction { index, sigma: 1.0 },
                        Basis::NegSinPosition { .. } => Basis::NegSinPosition { pitch: 2.0 },
                        other => other,
                    })
                    .collect(),
                ..model
            };
            let theta: Vec<f64> = {
                let mut th = vec![rng.range(0.5, 5.0)];
                th.extend((0..model.basis.len()).map(|_| rng.range(-2.0, 2.0)));
                th
            };
            let unc = Uncertainty {
                cogging_amplitude: 0.1,
                cogging_pitch: 2.0,
                disturbance_amplitude: 0.1,
                disturbance_frequency_hz: 1.0,
            };
            let x0: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
            let u = rng.range(-5.0, 5.0);
            let dt = 1e-5;
            let mut plant = ClassOnePlant::new(&model, &theta, unc, &x0, dt, 4);
            let s_at = |x: &[f64], t: f64| {
                let mut lb = vec![0.0; n];
                lambda_bar(n, lambda, &mut lb);
                let mut xd = vec![0.0; n + 1];
                traj.derivatives(t, &mut xd);
                let (mut e, mut phi) = (vec![0.0; n], vec![0.0; model.n_params()]);
                s_and_phi_c(&model, &lb, x, &xd, &mut e, &mut phi)
            };
            let (lhs, rhs, scale) = both_sides(&model, &plant, &traj, lambda, &x0, 0.0, u);
            assert!((lhs - rhs).abs() <= 1e-9 * scale);
            let s0 = s_at(&x0, 0.0);
            plant.step(u);
            let s1 = s_at(plant.state(), dt);
            plant.step(u);
            let s2 = s_at(plant.state(), 2.0 * dt);
            // second-order forward difference: (−3 s0 + 4 s1 − s2) / (2 dt)
            let fd = (-3.0 * s0 + 4.0 * s1 - s2) / (2.0 * dt);
            let sdot = lhs / theta[0];
            assert!(
                (fd - sdot).abs() <= 1e-6 * (1.0 + sdot.abs() + scale / theta[0]),
                "ṡ = {sdot:e} but ds/dt ≈ {fd:e} (n={n}, x0={x0:?}, u={u}, λ={lambda})"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// one ControllerCore step at extreme states

/// A paper-scenario smi-arc core whose θ̂ sits on its (shrunk, non-degenerate) bounds.
fn core_at_the_bounds() -> ControllerCore {
    let sc = paper();
    let h = sc.rates.control_period_s;
    let mut core = ControllerCore::from_scenario(&sc, ControllerKind::SmiArc);
    core.apply_bounds(0.0, &[0.09, 0.08, 0.08, -0.01], &[0.11, 0.12, 0.12, 0.01], true);
    // ẋ = 1 far below the trajectory: s < 0, and Γτ drives every θ̂_i hard onto a bound
    let ratio = sc.smi_ratio() as usize;
    for k in 0..ratio + 10 {
        core.step(k as f64 * h, &[-0.1, 1.0]);
    }
    let (lo, up) = core.rho();
    let th = core.theta_hat_next();
    assert_eq!(lo, &[0.09, 0.08, 0.08, -0.01], "ramp over: ρ̂ = β");
    assert_eq!(up, &[0.11, 0.12, 0.12, 0.01]);
    for i in 0..4 {
        assert!(th[i] == lo[i] || th[i] == up[i], "θ̂_{i} = {} not on a bound [{}, {}]", th[i], lo[i], up[i]);
    }
    core
}

fn assert_theta_hat_safe(core: &ControllerCore, what: &str) {
    let (lo, up) = core.rho();
    for (i, &th) in core.theta_hat_next().iter().enumerate() {
        assert!(th.is_finite() && lo[i] <= th && th <= up[i], "{what}: θ̂_{i} = {th} left [{}, {}]", lo[i], up[i]);
    }
}

#[test]
fn controller_step_is_bounded_at_huge_states_and_zero_at_nan_states() {
    let base = core_at_the_bounds();
    let h = base.period();
    let u_max = base.u_max();
    let t = 250.0 * h;
    let big = 1e300;
    let huge_states: [[f64; 2]; 10] = [
        [big, big],
        [-big, big],
        [big, -big],
        [-big, -big],
        [big, 0.0],
        [0.0, big],
        [0.0, -big],
        [f64::MAX, f64::MAX],
        [1e300, -3e301], // s = λe + ė rounds to 0 while h² = ∞: u_s2 = ∞·0 = NaN
        [f64::INFINITY, f64::NEG_INFINITY],
    ];
    for x in huge_states {
        let mut core = base.clone();
        let out = core.step(t, &x);
        assert!(out.u.is_finite() && out.u.abs() <= u_max, "x̄ = {x:?}: u = {} (u_unsat = {})", out.u, out.u_unsat);
        assert_theta_hat_safe(&core, &format!("after x̄ = {x:?}"));
        // the loop recovers at the next, normal, sample
        let out2 = core.step(t + h, &[0.0, 0.0]);
        assert!(out2.u.is_finite() && out2.u.abs() <= u_max);
    }
    for x in [[f64::NAN, 0.0], [0.0, f64::NAN], [f64::NAN, f64::NAN], [f64::NAN, big]] {
        // at the bounds, and with a fresh core (wide bounds, θ̂ inside)
        let sc = paper();
        for mut core in [base.clone(), ControllerCore::from_scenario(&sc, ControllerKind::SmiArc)] {
            let out = core.step(t, &x);
            assert_eq!(out.u, 0.0, "x̄ = {x:?}: u = {} (u_unsat = {})", out.u, out.u_unsat);
            assert!(out.saturated, "a NaN input replaced by 0 counts as saturated");
            assert_theta_hat_safe(&core, &format!("after x̄ = {x:?}"));
            let out2 = core.step(t + h, &[0.0, 0.0]);
            assert!(out2.u.is_finite() && out2.u.abs() <= u_max);
        }
    }
}
