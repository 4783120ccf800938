//! One control step of each controller variant, from a sample of the state.
//!
//! | kind | adaptation (24) | bounds ρ̂ | robust term |
//! |---|---|---|---|
//! | `smi-arc` | DPVB, Γ | from SMI β: `controller.bounds_rule` (28)–(29) or `follow_smi` | h from ρ̂(t) |
//! | `fixed-arc` | DPVB, Γ | ρ̂(0) for ever | h from ρ̂(0) |
//! | `drc` | none (Γ = 0, θ̂ = θ̂(0)) | ρ̂(0) for ever | h from ρ̂(0) |
//! | `pid` | — | — | — |
//!
//! Order within step k (time t_k): the caller first hands over any β that arrived
//! ([`ControllerCore::apply_bounds`]), then [`ControllerCore::step`] computes u_k from x̄(t_k)
//! with θ̂_k and ρ̂(t_k), and advances θ̂ to θ̂_{k+1} (DPVB, clamped into ρ̂(t_{k+1})).

use crate::arc_law::{adaptation_function, arc_input, robust_gain_h, saturate};
use crate::bound_relocate::{FollowSmi, RelocationCounters};
use crate::bound_shrink::{BoundShrink, ShrinkCounters};
use crate::dpvb::dpvb_step;
use crate::error_dynamics::{lambda_bar, s_and_phi_c};
use crate::pid::Pid;
use crate::trajectory::DesiredTrajectory;
use smiarc_contract::scenario::{BoundsRule, Norm, Scenario};
use smiarc_contract::ModelStructure;
use std::fmt;
use std::str::FromStr;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerKind {
    SmiArc,
    FixedArc,
    Drc,
    Pid,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 4] =
        [ControllerKind::SmiArc, ControllerKind::FixedArc, ControllerKind::Drc, ControllerKind::Pid];

    pub fn as_str(&self) -> &'static str {
        match self {
            ControllerKind::SmiArc => "smi-arc",
            ControllerKind::FixedArc => "fixed-arc",
            ControllerKind::Drc => "drc",
            ControllerKind::Pid => "pid",
        }
    }

    /// Whether this variant uses the identifier's bounds.
    pub fn uses_smi(&self) -> bool {
        matches!(self, ControllerKind::SmiArc)
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A controller name that is none of [`ControllerKind::ALL`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownController(pub String);

impl fmt::Display for UnknownController {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown controller `{}` (expected smi-arc, fixed-arc, drc or pid)", self.0)
    }
}

impl std::error::Error for UnknownController {}

impl FromStr for ControllerKind {
    type Err = UnknownController;
    fn from_str(s: &str) -> Result<Self, UnknownController> {
        ControllerKind::ALL.into_iter().find(|k| k.as_str() == s).ok_or_else(|| UnknownController(s.into()))
    }
}

/// The result of one control step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlOutput {
    /// The applied (saturated) input.
    pub u: f64,
    /// The input before saturation.
    pub u_unsat: f64,
    /// e = x − x_d.
    pub e: f64,
    /// s (30).
    pub s: f64,
    /// x_d(t).
    pub x_d: f64,
    /// h of (35) (0 for PID).
    pub h: f64,
    pub saturated: bool,
}

/// Controller state for one variant. Allocates nothing per step.
#[derive(Debug, Clone)]
pub struct ControllerCore {
    kind: ControllerKind,
    model: ModelStructure,
    traj: DesiredTrajectory,
    period: f64,
    lambda_bar: Vec<f64>,
    ks1: f64,
    ks2: f64,
    epsilon: f64,
    u_max: f64,
    norm: Norm,
    gamma: Vec<f64>,
    /// θ̂ used by the last step (θ̂_k).
    theta_hat: Vec<f64>,
    /// θ̂ for the next step (θ̂_{k+1}).
    theta_next: Vec<f64>,
    shrink: BoundShrink,
    rule: BoundsRule,
    follow: FollowSmi,
    pid: Pid,
    beta_l: Vec<f64>,
    beta_u: Vec<f64>,
    beta_consistent: bool,
    /// u_s = u_s1 + u_s2 of the last step (35), without sign(θ_xn).
    u_s: f64,
    // work space
    xd: Vec<f64>,
    e_bar: Vec<f64>,
    phi_c: Vec<f64>,
    tau: Vec<f64>,
    lo: Vec<f64>,
    up: Vec<f64>,
    dlo: Vec<f64>,
    dup: Vec<f64>,
    lo1: Vec<f64>,
    up1: Vec<f64>,
    dlo1: Vec<f64>,
    dup1: Vec<f64>,
}

impl ControllerCore {
    pub fn from_scenario(sc: &Scenario, kind: ControllerKind) -> Self {
        let c = &sc.controller;
        let p = sc.n_params();
        let n = sc.model.order;
        let mut lb = vec![0.0; n];
        lambda_bar(n, c.lambda, &mut lb);
        let gamma = if kind == ControllerKind::Drc { vec![0.0; p] } else { c.gamma.clone() };
        let mut core = ControllerCore {
            kind,
            model: sc.model.clone(),
            traj: DesiredTrajectory::from_scenario(sc),
            period: sc.rates.control_period_s,
            lambda_bar: lb,
            ks1: c.ks1,
            ks2: c.ks2,
            epsilon: c.epsilon,
            u_max: c.u_max,
            norm: c.norm,
            gamma,
            theta_hat: c.theta_hat0.clone(),
            theta_next: c.theta_hat0.clone(),
            shrink: BoundShrink::new(&c.rho_lower0, &c.rho_upper0, sc.rates.smi_period_s, c.shrink_profile),
            rule: c.bounds_rule,
            follow: FollowSmi::new(p),
            pid: Pid::new(c.pid.kp, c.pid.ki, c.pid.kd, c.u_max, sc.rates.control_period_s),
            beta_l: vec![f64::NAN; p],
            beta_u: vec![f64::NAN; p],
            beta_consistent: false,
            u_s: 0.0,
            xd: vec![0.0; n + 1],
            e_bar: vec![0.0; n],
            phi_c: vec![0.0; p],
            tau: vec![0.0; p],
            lo: c.rho_lower0.clone(),
            up: c.rho_upper0.clone(),
            dlo: vec![0.0; p],
            dup: vec![0.0; p],
            lo1: vec![0.0; p],
            up1: vec![0.0; p],
            dlo1: vec![0.0; p],
            dup1: vec![0.0; p],
        };
        core.shrink.evaluate(0.0, &mut core.lo, &mut core.up, &mut core.dlo, &mut core.dup);
        core
    }

    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    /// Hands over SMI bounds β that arrived at time `t` (before the step at `t`), with the
    /// identifier's `consistent` flag. They are recorded for every variant but only move ρ̂
    /// for `smi-arc`, by the scenario's `controller.bounds_rule`.
    pub fn apply_bounds(&mut self, t: f64, beta_l: &[f64], beta_u: &[f64], consistent: bool) {
        self.beta_l.copy_from_slice(beta_l);
        self.beta_u.copy_from_slice(beta_u);
        self.beta_consistent = consistent;
        if !self.kind.uses_smi() {
            return;
        }
        match self.rule {
            BoundsRule::Shrink => self.shrink.apply_beta(t, beta_l, beta_u),
            BoundsRule::FollowSmi => self.follow.apply(&mut self.shrink, t, beta_l, beta_u, consistent),
        }
    }

    /// One control step at time `t` with the measured state `xbar`.
    pub fn step(&mut self, t: f64, xbar: &[f64]) -> ControlOutput {
        self.traj.derivatives(t, &mut self.xd);
        let s = s_and_phi_c(&self.model, &self.lambda_bar, xbar, &self.xd, &mut self.e_bar, &mut self.phi_c);
        self.shrink.evaluate(t, &mut self.lo, &mut self.up, &mut self.dlo, &mut self.dup);
        // θ̂ was clamped into ρ̂(t + h) by the last step; the caller's t_k may differ from
        // that t + h in the last bit, so clamp again at t_k: P1 (26) holds exactly here.
        for i in 0..self.theta_next.len() {
            self.theta_next[i] = self.theta_next[i].max(self.lo[i]).min(self.up[i]);
        }
        self.theta_hat.copy_from_slice(&self.theta_next);
        let e = self.e_bar[0];
        if self.kind == ControllerKind::Pid {
            let de = if self.model.order >= 2 { self.e_bar[1] } else { 0.0 };
            let (u_unsat, u) = self.pid.step(e, de);
            return ControlOutput { u, u_unsat, e, s, x_d: self.xd[0], h: 0.0, saturated: u != u_unsat };
        }
        let sign = self.model.sign_theta_xn;
        let h = robust_gain_h(&self.phi_c, &self.lo, &self.up, self.ks2, self.model.delta, self.norm);
        let terms = arc_input(&self.phi_c, &self.theta_next, s, h, self.ks1, self.epsilon, sign);
        let u = saturate(terms.u_unsat, self.u_max);
        self.u_s = if (terms.u_s1 + terms.u_s2).is_finite() { terms.u_s1 + terms.u_s2 } else { 0.0 };
        // adaptation (24) with τ (41), towards θ̂_{k+1}
        adaptation_function(&self.phi_c, s, sign, &mut self.tau);
        if !self.tau.iter().all(|v| v.is_finite()) {
            // a non-finite state gives no information: keep θ̂ (u is already safe: NaN → 0)
            return ControlOutput {
                u,
                u_unsat: terms.u_unsat,
                e,
                s,
                x_d: self.xd[0],
                h,
                saturated: u != terms.u_unsat,
            };
        }
        self.shrink.evaluate(t + self.period, &mut self.lo1, &mut self.up1, &mut self.dlo1, &mut self.dup1);
        dpvb_step(
            &mut self.theta_next,
            &self.gamma,
            &self.tau,
            self.period,
            (&self.lo, &self.up, &self.dlo, &self.dup),
            (&self.lo1, &self.up1),
        );
        ControlOutput { u, u_unsat: terms.u_unsat, e, s, x_d: self.xd[0], h, saturated: u != terms.u_unsat }
    }

    /// The robust feedback u_s = u_s1 + u_s2 (35) of the last step, without sign(θ_xn)
    /// (0 for PID, and after a non-finite step).
    pub fn robust_feedback(&self) -> f64 {
        self.u_s
    }
    /// θ̂ used by the last step.
    pub fn theta_hat(&self) -> &[f64] {
        &self.theta_hat
    }
    /// θ̂ for the next step.
    pub fn theta_hat_next(&self) -> &[f64] {
        &self.theta_next
    }
    /// ρ̂_l, ρ̂_u at the last step.
    pub fn rho(&self) -> (&[f64], &[f64]) {
        (&self.lo, &self.up)
    }
    /// The last β handed over (NaN before the first).
    pub fn beta(&self) -> (&[f64], &[f64]) {
        (&self.beta_l, &self.beta_u)
    }
    /// φ_c at the last step.
    pub fn phi_c(&self) -> &[f64] {
        &self.phi_c
    }
    pub fn shrink_counters(&self) -> ShrinkCounters {
        self.shrink.counters()
    }
    pub fn shrink(&self) -> &BoundShrink {
        &self.shrink
    }
    /// What the `follow_smi` rule did (all zero under `shrink`).
    pub fn relocation_counters(&self) -> RelocationCounters {
        self.follow.counters()
    }
    /// The `follow_smi` evidence E (the ∩ of the consistent β's).
    pub fn evidence(&self) -> (&[f64], &[f64]) {
        self.follow.evidence()
    }
    /// Whether the last β handed over was flagged consistent.
    pub fn beta_consistent(&self) -> bool {
        self.beta_consistent
    }
    pub fn bounds_rule(&self) -> BoundsRule {
        self.rule
    }
    pub fn period(&self) -> f64 {
        self.period
    }
    pub fn u_max(&self) -> f64 {
        self.u_max
    }
}
