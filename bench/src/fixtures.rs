//! The inputs of the step-cost benchmarks (`benches/steps.rs`): the paper's linear motor
//! (p = 4) widened to p = 8, 16, 32 parameters with more basis functions of
//! `smiarc_contract::model::Basis`, and realistic data for each step.
//!
//! Extra basis terms, in order: −x (a spring), then alternately −sin(2πx/pitch) and
//! −S_f(ẋ) with distinct pitches and σ, so that no two regressor columns are equal.

use nalgebra::DVector;
use smiarc_contract::model::Basis;
use smiarc_contract::{load_scenario, Scenario};
use smiarc_controller::{ControllerCore, ControllerKind};
use smiarc_identifier::ellipsoid_bounds::coordinate_bounds;
use smiarc_identifier::filters::FilterBank;
use smiarc_identifier::obe::{Obe, ObeOutcome};
use smiarc_plant::ClassOnePlant;

/// The parameter counts benchmarked.
pub const PS: [usize; 4] = [4, 8, 16, 32];

/// OBE updates per benchmark iteration: the identifier's full positive-definiteness test
/// runs every 16 updates (`Obe::with_pd_check_every` default), so one iteration of 16
/// updates carries exactly one, as the identifier does.
pub const OBE_BATCH: usize = 16;

/// Length of the cyclic input tables (states, inputs) of the other steps.
pub const TABLE: usize = 1024;

/// A small deterministic generator (xorshift64*), uniform in [−1, 1).
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.max(1))
    }
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (r >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// The paper scenario with p parameters (p ≥ 4; the first four are the paper's).
pub fn scenario_with_params(p: usize) -> Scenario {
    assert!((4..=smiarc_contract::scenario::MAX_PARAMS).contains(&p), "p = {p} out of 4..=32");
    let mut sc = load_scenario("paper", &[]).expect("the embedded paper scenario is valid");
    for j in 0..p - 4 {
        let b = if j == 0 {
            Basis::NegState { index: 0 }
        } else if j % 2 == 1 {
            Basis::NegSinPosition { pitch: 0.013 * (1.0 + j as f64 * 0.37) }
        } else {
            Basis::NegFriction { index: 1, sigma: 100.0 * (1.0 + j as f64) }
        };
        sc.model.basis.push(b);
        sc.model.parameter_names.push(format!("theta{}", j + 4));
        sc.model.parameter_units.push(if j == 0 { "N/m" } else { "N" }.to_string());
        sc.plant.theta.push(0.001);
        sc.controller.gamma.push(100.0);
        sc.controller.theta_hat0.push(0.0);
        sc.controller.rho_lower0.push(-0.1);
        sc.controller.rho_upper0.push(0.1);
        sc.identifier.theta_c0.push(0.0);
    }
    sc.validate().unwrap_or_else(|e| panic!("benchmark scenario with p = {p}: {e}"));
    sc
}

/// States x̄ = [x, ẋ] near the paper's trajectory (0.5 sin(4πt), small error) at t = k·h, h = 0.1 ms.
fn states(n: usize) -> Vec<[f64; 2]> {
    let w = std::f64::consts::TAU * 2.0;
    (0..n)
        .map(|k| {
            let t = k as f64 * 1e-4;
            [0.5 * (w * t).sin() + 1e-5 * (7.0 * t).cos(), 0.5 * w * (w * t).cos() + 1e-4 * (3.0 * t).sin()]
        })
        .collect()
}

/// OBE update + coordinate bounds: a warmed-up ellipsoid and [`OBE_BATCH`] normalised data
/// that each update it (ω > 0), replayed from the same state every iteration.
#[derive(Debug, Clone)]
pub struct ObeFixture {
    pub start: Obe,
    pub data: Vec<(DVector<f64>, f64)>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl ObeFixture {
    pub fn new(p: usize) -> Self {
        let sc = scenario_with_params(p);
        let id = &sc.identifier;
        let theta = DVector::from_column_slice(&sc.plant.theta);
        let mut obe = Obe::new(DVector::from_column_slice(&id.theta_c0), id.p0, id.divergence_policy, id.min_gain);
        let mut rng = Rng::new(0x5eed + p as u64);
        // data consistent with the true θ: y' = φ'ᵀθ + Δ', |Δ'| ≤ 1
        let datum = |rng: &mut Rng| {
            let phi = DVector::from_fn(p, |_, _| rng.uniform() * 2.0);
            let y = phi.dot(&theta) + 0.999 * rng.uniform();
            (phi, y)
        };
        for _ in 0..4 * p {
            let (phi, y) = datum(&mut rng);
            obe.update(&phi, y);
        }
        let start = obe.clone();
        let mut data = Vec::with_capacity(OBE_BATCH);
        let mut tries = 0;
        while data.len() < OBE_BATCH {
            tries += 1;
            assert!(tries < 100_000, "no informative data found for p = {p}");
            let (phi, y) = datum(&mut rng);
            let mut trial = obe.clone();
            if let ObeOutcome::Updated { .. } = trial.update(&phi, y) {
                obe = trial;
                data.push((phi, y));
            }
        }
        ObeFixture { start, data, lower: vec![0.0; p], upper: vec![0.0; p] }
    }

    /// [`OBE_BATCH`] updates, each followed by the bounds β, on `obe` (a copy of `start`).
    /// Returns the number of updates that committed (all of them).
    #[inline]
    pub fn run(&mut self, obe: &mut Obe) -> usize {
        let mut n = 0;
        for (phi, y) in &self.data {
            if let ObeOutcome::Updated { .. } = obe.update(phi, *y) {
                n += 1;
            }
            coordinate_bounds(obe.center(), obe.shape(), &mut self.lower, &mut self.upper);
        }
        n
    }
}

/// One controller step (smi-arc) per call, on states near the trajectory, t advancing by h.
#[derive(Debug, Clone)]
pub struct ControllerFixture {
    pub core: ControllerCore,
    states: Vec<[f64; 2]>,
    k: usize,
    h: f64,
}

impl ControllerFixture {
    pub fn new(p: usize) -> Self {
        let sc = scenario_with_params(p);
        ControllerFixture {
            core: ControllerCore::from_scenario(&sc, ControllerKind::SmiArc),
            states: states(TABLE),
            k: 0,
            h: sc.rates.control_period_s,
        }
    }

    #[inline]
    pub fn step(&mut self) -> f64 {
        let x = &self.states[self.k % TABLE];
        let t = self.k as f64 * self.h;
        self.k += 1;
        self.core.step(t, x).u
    }
}

/// One filter-bank step (4) per call: x̄, −φ(x̄) (precomputed), δ and the held u.
#[derive(Debug, Clone)]
pub struct FilterFixture {
    pub bank: FilterBank,
    states: Vec<[f64; 2]>,
    neg_phi: Vec<Vec<f64>>,
    delta: f64,
    k: usize,
}

impl FilterFixture {
    pub fn new(p: usize) -> Self {
        let sc = scenario_with_params(p);
        let states = states(TABLE);
        let neg_phi = states.iter().map(|x| sc.model.basis.iter().map(|b| -b.eval(x)).collect::<Vec<f64>>()).collect();
        FilterFixture {
            bank: FilterBank::new(sc.identifier.w, sc.rates.control_period_s, sc.model.order, p - 1),
            states,
            neg_phi,
            delta: sc.model.delta,
            k: 0,
        }
    }

    #[inline]
    pub fn step(&mut self) -> f64 {
        let i = self.k % TABLE;
        self.k += 1;
        let u = 5.0 * self.states[i][1];
        self.bank.push(&self.states[i], &self.neg_phi[i], self.delta, u).u_f
    }
}

/// One plant period (RK4, the scenario's 4 sub-steps) per call, with a sine input.
#[derive(Debug, Clone)]
pub struct PlantFixture {
    pub plant: ClassOnePlant,
    inputs: Vec<f64>,
    k: usize,
}

impl PlantFixture {
    pub fn new(p: usize) -> Self {
        let sc = scenario_with_params(p);
        let inputs = (0..TABLE).map(|k| 5.0 * (std::f64::consts::TAU * k as f64 / TABLE as f64).sin()).collect();
        PlantFixture { plant: ClassOnePlant::from_scenario(&sc), inputs, k: 0 }
    }

    #[inline]
    pub fn step(&mut self) -> f64 {
        let u = self.inputs[self.k % TABLE];
        self.k += 1;
        self.plant.step(u);
        self.plant.state()[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_fixture_runs_for_every_p() {
        for p in PS {
            let sc = scenario_with_params(p);
            assert_eq!(sc.n_params(), p);
            let mut f = ObeFixture::new(p);
            let mut o = f.start.clone();
            assert_eq!(f.run(&mut o), OBE_BATCH, "p = {p}: every datum updates");
            assert!(f.lower.iter().zip(&f.upper).all(|(l, u)| l.is_finite() && u.is_finite() && l < u));
            let mut c = ControllerFixture::new(p);
            let mut fl = FilterFixture::new(p);
            let mut pl = PlantFixture::new(p);
            for _ in 0..3 * TABLE {
                assert!(c.step().is_finite());
                assert!(fl.step().is_finite());
                assert!(pl.step().is_finite());
            }
        }
    }
}
