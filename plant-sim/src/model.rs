//! A plant of the paper's class (1):
//!
//! θ_xn x⁽ⁿ⁾ = φ(x̄)ᵀθ_φ + u + Δ(x̄, t)                                         (1)
//!
//! with the *true* parameters θ = [θ_xn, θ_φ…] and a lumped uncertainty Δ that the
//! controller only knows by its bound δ. For the linear motor (51) (docs/paper-notes.md items 1–3):
//!
//! M ẍ = u − B ẋ − A_f S_f(ẋ) − d̄ − F_r(x) − d(t),
//!
//! i.e. φ = [−ẋ, −S_f(ẋ), −1], θ = [M, B, A_f, d̄], and Δ = −(F_r(x) + d(t)) with the
//! cogging F_r(x) = a_r sin(2πx/pitch) and the disturbance d(t) = a_d sin(2π f t)
//! (docs/paper-notes.md: |Δ| ≤ 0.04 < δ = 0.05). d̄ is the nominal (constant) part of cogging and
//! disturbance, a parameter to identify.

use crate::rk4::Rk4;
use crate::rotor::Rotor;
use smiarc_contract::model::{Basis, ModelStructure};
use smiarc_contract::Scenario;
use std::f64::consts::TAU;

/// The part of the dynamics that is not in the parametrised model: Δ(x̄, t) = −F_r(x) − d(t).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uncertainty {
    pub cogging_amplitude: f64,
    pub cogging_pitch: f64,
    pub disturbance_amplitude: f64,
    pub disturbance_frequency_hz: f64,
}

impl Uncertainty {
    pub const NONE: Uncertainty = Uncertainty {
        cogging_amplitude: 0.0,
        cogging_pitch: 1.0,
        disturbance_amplitude: 0.0,
        disturbance_frequency_hz: 0.0,
    };

    /// Δ(x̄, t) of (1).
    #[inline]
    pub fn delta(&self, xbar: &[f64], t: f64) -> f64 {
        let fr = self.cogging_amplitude * (TAU * xbar[0] / self.cogging_pitch).sin();
        let d = self.disturbance_amplitude * (TAU * self.disturbance_frequency_hz * t).sin();
        -(fr + d)
    }

    /// Δ for the stages of one RK4 sub-step from (x̄₀, t₀): both sines from one `sin_cos`
    /// each ([`crate::rotor`]).
    #[inline]
    pub fn stage(&self, xbar0: &[f64], t0: f64) -> StageDelta {
        let wc = TAU / self.cogging_pitch;
        let wd = TAU * self.disturbance_frequency_hz;
        StageDelta {
            unc: *self,
            x0: xbar0[0],
            t0,
            cogging: Rotor::at(TAU * xbar0[0] / self.cogging_pitch),
            disturbance: Rotor::at(wd * t0),
            wc,
            wd,
        }
    }

    /// A bound of |Δ| (for checking a scenario against its δ).
    pub fn bound(&self) -> f64 {
        self.cogging_amplitude + self.disturbance_amplitude
    }
}

/// Δ(x̄, t) of (1) near the start (x̄₀, t₀) of an RK4 sub-step (see [`Uncertainty::stage`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageDelta {
    unc: Uncertainty,
    x0: f64,
    t0: f64,
    cogging: Rotor,
    disturbance: Rotor,
    wc: f64,
    wd: f64,
}

impl StageDelta {
    /// Δ(x̄, t) = −(F_r(x) + d(t)).
    #[inline]
    pub fn delta(&self, xbar: &[f64], t: f64) -> f64 {
        let fr = self.unc.cogging_amplitude * self.cogging.sin_plus(self.wc * (xbar[0] - self.x0));
        let d = self.unc.disturbance_amplitude * self.disturbance.sin_plus(self.wd * (t - self.t0));
        -(fr + d)
    }
}

/// x⁽ⁿ⁾ of (1) for basis φ, true θ and Δ = `delta`.
#[inline]
fn accel(basis: &[Basis], theta: &[f64], delta: f64, xbar: &[f64], u: f64) -> f64 {
    let mut f = u + delta;
    for (b, th) in basis.iter().zip(&theta[1..]) {
        f += b.eval(xbar) * th;
    }
    f / theta[0]
}

/// A plant of class (1) with its true parameters and state, integrated by RK4 with a held
/// input. Allocates nothing per step.
#[derive(Debug, Clone)]
pub struct ClassOnePlant {
    basis: Vec<Basis>,
    theta: Vec<f64>,
    uncertainty: Uncertainty,
    order: usize,
    x: Vec<f64>,
    rk4: Rk4,
    period: f64,
    substeps: u32,
    steps: u64,
}

impl ClassOnePlant {
    /// `theta` = [θ_xn, θ_φ…] (true), `x0` = x̄(0), `period` = h, `substeps` RK4 steps per h.
    pub fn new(
        model: &ModelStructure,
        theta: &[f64],
        uncertainty: Uncertainty,
        x0: &[f64],
        period: f64,
        substeps: u32,
    ) -> Self {
        assert_eq!(theta.len(), model.basis.len() + 1, "θ must have p = m + 1 entries");
        assert_eq!(x0.len(), model.order, "x̄(0) must have n entries");
        ClassOnePlant {
            basis: model.basis.clone(),
            theta: theta.to_vec(),
            uncertainty,
            order: model.order,
            x: x0.to_vec(),
            rk4: Rk4::new(model.order),
            period,
            substeps: substeps.max(1),
            steps: 0,
        }
    }

    /// The scenario's plant (validated scenarios only).
    pub fn from_scenario(sc: &Scenario) -> Self {
        let p = &sc.plant;
        ClassOnePlant::new(
            &sc.model,
            &p.theta,
            Uncertainty {
                cogging_amplitude: p.cogging_amplitude,
                cogging_pitch: p.cogging_pitch,
                disturbance_amplitude: p.disturbance_amplitude,
                disturbance_frequency_hz: p.disturbance_frequency_hz,
            },
            &p.x0,
            sc.rates.control_period_s,
            sc.rates.plant_substeps,
        )
    }

    /// The scenario's measurement outliers.
    pub fn outliers_from_scenario(sc: &Scenario) -> crate::Outliers {
        crate::Outliers {
            every: sc.plant.outlier_every,
            index: sc.plant.outlier_index,
            magnitude: sc.plant.outlier_magnitude,
        }
    }

    /// x⁽ⁿ⁾ = (φ(x̄)ᵀθ_φ + u + Δ(x̄, t)) / θ_xn.
    #[inline]
    pub fn highest_derivative(&self, xbar: &[f64], t: f64, u: f64) -> f64 {
        accel(&self.basis, &self.theta, self.uncertainty.delta(xbar, t), xbar, u)
    }

    /// Δ(x̄, t) of the true plant.
    pub fn lumped_uncertainty(&self, xbar: &[f64], t: f64) -> f64 {
        self.uncertainty.delta(xbar, t)
    }

    /// Advances one control period h with the input `u` held (zero-order hold): `substeps`
    /// RK4 steps, the uncertainty's trigonometry computed once per sub-step and shared by
    /// its four stages ([`Uncertainty::stage`]).
    pub fn step(&mut self, u: f64) {
        let dt = self.period / self.substeps as f64;
        let t0 = self.time();
        let order = self.order;
        let ClassOnePlant { basis, theta, uncertainty, x, rk4, substeps, .. } = self;
        for j in 0..*substeps {
            let ts = t0 + j as f64 * dt;
            let stage = uncertainty.stage(x, ts);
            let deriv = |t: f64, x: &[f64], dx: &mut [f64]| {
                dx[..order - 1].copy_from_slice(&x[1..order]);
                dx[order - 1] = accel(basis, theta, stage.delta(x, t), x, u);
            };
            rk4.step(&deriv, ts, dt, x);
        }
        self.steps += 1;
    }

    /// x̄ now.
    pub fn state(&self) -> &[f64] {
        &self.x
    }
    /// Time of the current state: (number of periods stepped)·h (not accumulated).
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.period
    }
    pub fn steps(&self) -> u64 {
        self.steps
    }
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }
    pub fn order(&self) -> usize {
        self.order
    }
}

/// The paper's linear motor (51) as a model of class (1): structure and plant.
/// `sigma` is σ of S_f (docs/paper-notes.md: 1000).
pub fn linear_motor_structure(sigma: f64, delta: f64) -> ModelStructure {
    ModelStructure {
        order: 2,
        sign_theta_xn: 1.0,
        delta,
        basis: vec![Basis::NegState { index: 1 }, Basis::NegFriction { index: 1, sigma }, Basis::NegConstant],
        parameter_names: vec!["M".into(), "B".into(), "A_f".into(), "d_bar".into()],
        parameter_units: vec![],
    }
}

/// The linear motor (51) with mass `m`, viscous friction `b`, Coulomb level `a_f`, nominal
/// force `d_bar`, at rest at x = 0.
pub fn linear_motor(
    m: f64,
    b: f64,
    a_f: f64,
    d_bar: f64,
    unc: Uncertainty,
    period: f64,
    substeps: u32,
) -> ClassOnePlant {
    let s = linear_motor_structure(1000.0, 0.05);
    ClassOnePlant::new(&s, &[m, b, a_f, d_bar], unc, &[0.0, 0.0], period, substeps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use smiarc_contract::model::friction_shape;

    #[test]
    fn linear_motor_matches_equation_51() {
        let unc = Uncertainty {
            cogging_amplitude: 0.03,
            cogging_pitch: 0.02,
            disturbance_amplitude: 0.01,
            disturbance_frequency_hz: 1.0,
        };
        let p = linear_motor(0.1, 0.1, 0.1, 0.0, unc, 1e-4, 4);
        let (x, v, t, u) = (0.013, 0.7, 0.3, 1.5);
        let sf = friction_shape(v, 1000.0);
        let fr = 0.03 * (TAU * x / 0.02).sin();
        let d = 0.01 * (TAU * t).sin();
        let acc = (u - 0.1 * v - 0.1 * sf - fr - d) / 0.1;
        let got = p.highest_derivative(&[x, v], t, u);
        assert!((got - acc).abs() < 1e-12, "{got} vs {acc}");
    }

    #[test]
    fn the_stage_uncertainty_is_the_direct_one() {
        let unc = Uncertainty {
            cogging_amplitude: 0.03,
            cogging_pitch: 0.02,
            disturbance_amplitude: 0.01,
            disturbance_frequency_hz: 1.0,
        };
        let (x0, t0, dt) = ([0.4137, 6.2], 13.0, 1e-4);
        let st = unc.stage(&x0, t0);
        for (dx, dtt) in [(0.0, 0.0), (3.1e-4, 0.5 * dt), (-6.2e-4, 0.5 * dt), (6.2e-4, dt)] {
            let x = [x0[0] + dx, x0[1]];
            let (a, b) = (st.delta(&x, t0 + dtt), unc.delta(&x, t0 + dtt));
            // at x ≈ 0.41 the cogging's argument 2πx/pitch ≈ 130 rad is itself rounded to
            // its ulp, 2.8e−14: times a_r = 0.03, 1e−15 either way
            assert!((a - b).abs() <= 2e-15, "{a} vs {b} at dx = {dx}");
            assert!(a != 0.0);
        }
    }

    #[test]
    fn free_mass_under_constant_force_is_a_parabola() {
        // M ẍ = u: x = u t²/(2M) exactly (RK4 is exact for polynomials of degree ≤ 4).
        let s = ModelStructure {
            order: 2,
            sign_theta_xn: 1.0,
            delta: 0.1,
            basis: vec![Basis::NegConstant],
            parameter_names: vec!["M".into(), "d".into()],
            parameter_units: vec![],
        };
        let mut p = ClassOnePlant::new(&s, &[2.0, 0.0], Uncertainty::NONE, &[0.0, 0.0], 1e-3, 3);
        for _ in 0..1000 {
            p.step(4.0);
        }
        assert!((p.state()[0] - 1.0).abs() < 1e-12);
        assert!((p.state()[1] - 2.0).abs() < 1e-12);
        assert_eq!(p.time(), 1.0);
    }

    #[test]
    fn rk4_converges_at_fourth_order() {
        // Mass-spring-damper via basis −x, −ẋ: compare two sub-step counts to a fine solution.
        let s = ModelStructure {
            order: 2,
            sign_theta_xn: 1.0,
            delta: 0.1,
            basis: vec![Basis::NegState { index: 0 }, Basis::NegState { index: 1 }],
            parameter_names: vec!["M".into(), "K".into(), "B".into()],
            parameter_units: vec![],
        };
        let run = |sub: u32| {
            let mut p = ClassOnePlant::new(&s, &[1.0, 400.0, 2.0], Uncertainty::NONE, &[1.0, 0.0], 1e-2, sub);
            for _ in 0..100 {
                p.step(0.0);
            }
            p.state()[0]
        };
        let fine = run(256);
        let e1 = (run(2) - fine).abs();
        let e2 = (run(4) - fine).abs();
        let order = (e1 / e2).log2();
        assert!(order > 3.5 && order < 4.5, "observed order {order} ({e1}, {e2})");
    }
}
