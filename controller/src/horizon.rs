//! The command horizon: the controller's predicted inputs for the N periods after a
//! command, which a plant applies when the next commands are late (sequence-based or
//! packetized predictive control of the networked-control literature).
//!
//! Both predictors apply the control law itself, (33)–(35), to predicted states; they
//! differ in which states:
//!
//! * [`HorizonPredictor::Desired`]: the desired trajectory. At x̄ = x̄_d the error is 0, so
//!   s = 0, φ_c = φ_c(x̄_d) = [−x_d⁽ⁿ⁾, φ(x̄_d)] and the law reduces to its model part; the
//!   robust feedback u_s of the last step (which corrects the error the plant has now) is
//!   held: u(k+j) = sat(−φ_c(x̄_d(t_{k+j}))ᵀθ̂_{k+1} + sign(θ_xn)·u_s(k)).
//!   φ_c(x̄_d(t_m)) depends on m alone: it is computed once per period for the newest
//!   instant and kept in a ring, so a horizon of N entries costs N dot products.
//! * [`HorizonPredictor::Model`]: the nominal model with θ̂. From x̄(t_k) it integrates
//!   θ̂_xn x⁽ⁿ⁾ = φ(x̄)ᵀθ̂_φ + u over each period (one midpoint step, the input held as the
//!   plant holds it) and applies the full law, with ρ̂ and θ̂ held, at each predicted
//!   state. Where θ̂_xn ≤ 0 (no usable model yet) it falls back to the desired predictor.
//!
//! docs/faults.md compares the two on the real stack; `desired` is the default.
//!
//! Nothing here allocates after construction, and nothing runs on the critical path: the
//! controller shell predicts after the command is published.

use crate::arc_law::{arc_input, robust_gain_h, saturate};
use crate::core::{ControllerCore, ControllerKind};
use crate::error_dynamics::{lambda_bar, s_and_phi_c};
use crate::trajectory::DesiredTrajectory;
use smiarc_contract::scenario::{HorizonPredictor, Norm, Scenario};
use smiarc_contract::ModelStructure;

/// Predicts command horizons for one controller.
#[derive(Debug, Clone)]
pub struct HorizonPlanner {
    predictor: HorizonPredictor,
    kind: ControllerKind,
    model: ModelStructure,
    traj: DesiredTrajectory,
    lambda_bar: Vec<f64>,
    period: f64,
    ks1: f64,
    ks2: f64,
    epsilon: f64,
    u_max: f64,
    norm: Norm,
    len: usize,
    ring: PhiRing,
    // work space
    xd: Vec<f64>,
    x: Vec<f64>,
    x_mid: Vec<f64>,
    dx: Vec<f64>,
    e_bar: Vec<f64>,
    phi_c: Vec<f64>,
    phi: Vec<f64>,
}

/// φ_c(x̄_d(t_m)) for consecutive sample indices m, p values each.
#[derive(Debug, Clone)]
struct PhiRing {
    p: usize,
    cap: usize,
    /// The sample index of the oldest entry held, and how many are held.
    first: u64,
    count: usize,
    data: Vec<f64>,
}

impl PhiRing {
    fn new(p: usize, cap: usize) -> Self {
        PhiRing { p, cap, first: 0, count: 0, data: vec![0.0; p * cap.max(1)] }
    }

    fn slot(&self, m: u64) -> usize {
        (m % self.cap as u64) as usize * self.p
    }

    /// Makes the ring hold exactly m ∈ [from, from + n), computing the missing entries.
    fn cover(&mut self, from: u64, n: usize, mut fill: impl FnMut(u64, &mut [f64])) {
        let end = from + n as u64;
        let held_end = self.first + self.count as u64;
        let keep_from = from.max(self.first);
        let reuse = self.count > 0 && keep_from < held_end && from >= self.first;
        let start = if reuse { held_end } else { from };
        for m in start..end {
            let i = self.slot(m);
            fill(m, &mut self.data[i..i + self.p]);
        }
        self.first = from;
        self.count = n;
    }

    fn get(&self, m: u64) -> &[f64] {
        let i = self.slot(m);
        &self.data[i..i + self.p]
    }
}

impl HorizonPlanner {
    /// A planner of `sc.horizon_len()` entries for controller `kind`.
    pub fn from_scenario(sc: &Scenario, kind: ControllerKind) -> Self {
        let c = &sc.controller;
        let n = sc.model.order;
        let p = sc.n_params();
        let len = sc.horizon_len();
        let mut lb = vec![0.0; n];
        lambda_bar(n, c.lambda, &mut lb);
        HorizonPlanner {
            predictor: c.horizon_predictor,
            kind,
            model: sc.model.clone(),
            traj: DesiredTrajectory::from_scenario(sc),
            lambda_bar: lb,
            period: sc.rates.control_period_s,
            ks1: c.ks1,
            ks2: c.ks2,
            epsilon: c.epsilon,
            u_max: c.u_max,
            norm: c.norm,
            len,
            ring: PhiRing::new(p, len + 1),
            xd: vec![0.0; n + 1],
            x: vec![0.0; n],
            x_mid: vec![0.0; n],
            dx: vec![0.0; n],
            e_bar: vec![0.0; n],
            phi_c: vec![0.0; p],
            phi: vec![0.0; p.saturating_sub(1)],
        }
    }

    /// Entries per horizon (0: no horizon).
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn predictor(&self) -> HorizonPredictor {
        self.predictor
    }

    /// After `core` answered sample `k` (time `t_k`, state `xbar`) with `u_k`: writes the
    /// inputs predicted for periods k+1 … k+len into `out[..len]` and returns len.
    pub fn plan(&mut self, core: &ControllerCore, k: u64, xbar: &[f64], u_k: f64, out: &mut [f64]) -> usize {
        let len = self.len.min(out.len());
        if len == 0 {
            return 0;
        }
        let out = &mut out[..len];
        if self.kind == ControllerKind::Pid {
            // no model in a PID: hold its last input
            out.fill(u_k);
            return len;
        }
        let theta = core.theta_hat_next();
        let model_ok = theta[0] * self.model.sign_theta_xn > 0.0;
        match self.predictor {
            HorizonPredictor::Model if model_ok => self.plan_model(core, k, xbar, u_k, out),
            _ => self.plan_desired(core, k, out),
        }
        len
    }

    /// The desired-trajectory predictor (module docs).
    fn plan_desired(&mut self, core: &ControllerCore, k: u64, out: &mut [f64]) {
        let (model, lb, traj, period) = (&self.model, &self.lambda_bar, &self.traj, self.period);
        let (xd, e_bar) = (&mut self.xd, &mut self.e_bar);
        let n = model.order;
        self.ring.cover(k + 1, out.len(), |m, phi_c| {
            traj.derivatives(m as f64 * period, xd);
            // x̄ = x̄_d: e = 0, s = 0
            s_and_phi_c(model, lb, &xd[..n], xd, e_bar, phi_c);
        });
        let theta = core.theta_hat_next();
        let u_s = core.robust_feedback() * self.model.sign_theta_xn;
        for (j, o) in out.iter_mut().enumerate() {
            let phi_c = self.ring.get(k + 1 + j as u64);
            let u_a = -phi_c.iter().zip(theta).map(|(a, b)| a * b).sum::<f64>();
            *o = saturate(u_a + u_s, self.u_max);
        }
    }

    /// The nominal-model predictor (module docs).
    fn plan_model(&mut self, core: &ControllerCore, k: u64, xbar: &[f64], u_k: f64, out: &mut [f64]) {
        let n = self.model.order;
        self.x.copy_from_slice(&xbar[..n]);
        let theta = core.theta_hat_next();
        let (lo, up) = core.rho();
        let mut u = u_k;
        for (j, o) in out.iter_mut().enumerate() {
            self.integrate_period(theta, u);
            let t = (k + 1 + j as u64) as f64 * self.period;
            self.traj.derivatives(t, &mut self.xd);
            let s = s_and_phi_c(&self.model, &self.lambda_bar, &self.x, &self.xd, &mut self.e_bar, &mut self.phi_c);
            let h = robust_gain_h(&self.phi_c, lo, up, self.ks2, self.model.delta, self.norm);
            let terms = arc_input(&self.phi_c, theta, s, h, self.ks1, self.epsilon, self.model.sign_theta_xn);
            u = saturate(terms.u_unsat, self.u_max);
            if !u.is_finite() || !self.x.iter().all(|v| v.is_finite()) {
                u = 0.0;
            }
            *o = u;
        }
    }

    /// x̄ ← x̄ + h·f(x̄ + h/2·f(x̄)) (midpoint rule) with the input `u` held.
    fn integrate_period(&mut self, theta: &[f64], u: f64) {
        let h = self.period;
        Self::deriv(&self.model, theta, &self.x, u, &mut self.phi, &mut self.dx);
        for i in 0..self.x.len() {
            self.x_mid[i] = self.x[i] + 0.5 * h * self.dx[i];
        }
        Self::deriv(&self.model, theta, &self.x_mid, u, &mut self.phi, &mut self.dx);
        for i in 0..self.x.len() {
            self.x[i] += h * self.dx[i];
        }
    }

    /// d x̄/dt of the nominal model θ̂_xn x⁽ⁿ⁾ = φ(x̄)ᵀθ̂_φ + u.
    fn deriv(model: &ModelStructure, theta: &[f64], x: &[f64], u: f64, phi: &mut [f64], dx: &mut [f64]) {
        let n = model.order;
        model.phi(x, phi);
        let force = phi.iter().zip(&theta[1..]).map(|(a, b)| a * b).sum::<f64>() + u;
        dx[..n - 1].copy_from_slice(&x[1..n]);
        dx[n - 1] = force / theta[0];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use smiarc_contract::load_scenario;

    fn scenario(extra: &[&str]) -> Scenario {
        let mut ov: Vec<String> =
            vec!["controller.theta_hat0=[0.1,0.1,0.1,0.0]".into(), "controller.horizon_s=0.01".into()];
        ov.extend(extra.iter().map(|s| s.to_string()));
        load_scenario("paper", &ov).unwrap()
    }

    fn desired_state(sc: &Scenario, t: f64) -> Vec<f64> {
        let mut xd = vec![0.0; 3];
        DesiredTrajectory::from_scenario(sc).derivatives(t, &mut xd);
        xd[..2].to_vec()
    }

    #[test]
    fn desired_predictor_is_the_law_on_the_desired_trajectory() {
        let sc = scenario(&[]);
        let h = sc.rates.control_period_s;
        let mut core = ControllerCore::from_scenario(&sc, ControllerKind::Drc);
        let mut plan = HorizonPlanner::from_scenario(&sc, ControllerKind::Drc);
        assert_eq!(plan.len(), 100);
        let k = 1234;
        let x = desired_state(&sc, k as f64 * h);
        let u_k = core.step(k as f64 * h, &x).u;
        assert!(core.robust_feedback().abs() < 1e-9, "on the trajectory s = 0");
        let mut out = [f64::NAN; 256];
        assert_eq!(plan.plan(&core, k, &x, u_k, &mut out), 100);
        // a DRC core (θ̂ fixed) stepped on the desired states gives the same inputs
        let mut reference = ControllerCore::from_scenario(&sc, ControllerKind::Drc);
        for j in 0..100 {
            let t = (k + 1 + j as u64) as f64 * h;
            let u = reference.step(t, &desired_state(&sc, t)).u;
            assert!((u - out[j]).abs() < 1e-9, "entry {j}: {} vs {u}", out[j]);
        }
        assert!(out[100].is_nan(), "nothing beyond len is written");
    }

    #[test]
    fn the_ring_gives_what_a_fresh_planner_gives() {
        let sc = scenario(&[]);
        let core = ControllerCore::from_scenario(&sc, ControllerKind::SmiArc);
        let mut warm = HorizonPlanner::from_scenario(&sc, ControllerKind::SmiArc);
        let x = [0.01, 0.2];
        let (mut a, mut b) = ([0.0; 256], [0.0; 256]);
        // consecutive samples, a jump (a stall), and consecutive again
        for k in [10u64, 11, 12, 80, 81, 500, 501] {
            warm.plan(&core, k, &x, 0.0, &mut a);
            HorizonPlanner::from_scenario(&sc, ControllerKind::SmiArc).plan(&core, k, &x, 0.0, &mut b);
            assert_eq!(a[..100], b[..100], "k = {k}");
        }
    }

    #[test]
    fn model_predictor_follows_the_nominal_closed_loop() {
        // θ̂ fixed (DRC): the closed loop of the law with the nominal model, integrated the
        // same way, is what the model predictor predicts
        let sc = scenario(&["controller.horizon_predictor=\"model\"", "controller.horizon_s=0.005"]);
        let h = sc.rates.control_period_s;
        let mut core = ControllerCore::from_scenario(&sc, ControllerKind::Drc);
        let mut plan = HorizonPlanner::from_scenario(&sc, ControllerKind::Drc);
        let k = 300;
        let x = [desired_state(&sc, k as f64 * h)[0] + 1e-4, 0.1];
        let u_k = core.step(k as f64 * h, &x).u;
        let mut out = [0.0; 256];
        assert_eq!(plan.plan(&core, k, &x, u_k, &mut out), 50);
        let mut sim = plan.clone();
        sim.x.copy_from_slice(&x);
        let theta = core.theta_hat_next().to_vec();
        let mut u = u_k;
        for (j, predicted) in out[..50].iter().enumerate() {
            sim.integrate_period(&theta, u);
            let xs = sim.x.clone();
            u = core.step((k + 1 + j as u64) as f64 * h, &xs).u;
            assert!((u - predicted).abs() < 1e-9, "entry {j}: {predicted} vs {u}");
        }
    }

    #[test]
    fn model_predictor_without_a_usable_mass_estimate_falls_back() {
        // θ̂_xn = 0 at the start of the paper scenario: the desired predictor answers
        let sc = load_scenario("paper", &["controller.horizon_predictor=\"model\"".into()]).unwrap();
        let mut core = ControllerCore::from_scenario(&sc, ControllerKind::Drc);
        let u_k = core.step(0.0, &[0.0, 0.0]).u;
        let mut a = [0.0; 256];
        let mut b = [0.0; 256];
        HorizonPlanner::from_scenario(&sc, ControllerKind::Drc).plan(&core, 0, &[0.0, 0.0], u_k, &mut a);
        let desired = load_scenario("paper", &[]).unwrap();
        HorizonPlanner::from_scenario(&desired, ControllerKind::Drc).plan(&core, 0, &[0.0, 0.0], u_k, &mut b);
        assert_eq!(a[..100], b[..100]);
        assert!(a[..100].iter().all(|u| u.abs() <= sc.controller.u_max));
    }

    #[test]
    fn pid_holds_and_zero_length_plans_nothing() {
        let sc = scenario(&[]);
        let core = ControllerCore::from_scenario(&sc, ControllerKind::Pid);
        let mut out = [0.0; 256];
        assert_eq!(
            HorizonPlanner::from_scenario(&sc, ControllerKind::Pid).plan(&core, 5, &[0.0, 0.0], 3.5, &mut out),
            100
        );
        assert!(out[..100].iter().all(|u| *u == 3.5));
        let off = scenario(&["controller.horizon_s=0"]);
        let mut p = HorizonPlanner::from_scenario(&off, ControllerKind::SmiArc);
        assert!(p.is_empty());
        assert_eq!(p.plan(&core, 5, &[0.0, 0.0], 3.5, &mut out), 0);
    }
}
