//! The set-membership identifier as one unit: the filter bank (4) on every sample, and
//! every T (a whole number `ratio` of samples) one normalised (6) OBE update (8)–(17)
//! followed by the coordinate bounds β (NOTES.md item 6).
//!
//! SMI step k happens at the sample with index k·ratio; the first update is k = 1
//! (δ_f(0) = 0: (6) is undefined at k = 0, NOTES.md trap).

use crate::ellipsoid_bounds::coordinate_bounds;
use crate::filters::FilterBank;
use crate::normalise::normalise;
use crate::obe::{DivergenceReason, Obe, ObeOutcome};
use nalgebra::DVector;
use smiarc_contract::scenario::{DivergencePolicy, Scenario};
use smiarc_contract::ModelStructure;

/// What the identifier reports with each β.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SmiStatus {
    Updated,
    /// ω = 0: the datum did not tighten the ellipsoid.
    Skipped,
    /// The update was refused and the ellipsoid frozen.
    Diverged(DivergenceReason),
    /// The update was refused and the ellipsoid restarted from P(0).
    Reset(DivergenceReason),
    /// δ_f was not positive (no normalisation possible).
    NoData,
}

/// The result of one SMI step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmiStep {
    /// SMI step index k (time kT).
    pub k: u64,
    pub status: SmiStatus,
}

/// Counters of what the identifier did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SmiCounters {
    pub updates: u64,
    pub skipped: u64,
    pub divergences: u64,
    pub resets: u64,
    pub no_data: u64,
}

/// Filters + OBE + bounds. Allocates nothing after construction.
#[derive(Debug, Clone)]
pub struct SmiCore {
    model: ModelStructure,
    filters: FilterBank,
    obe: Obe,
    policy: DivergencePolicy,
    ratio: u64,
    delta_scale: f64,
    samples: u64,
    neg_phi: Vec<f64>,
    phi_n: DVector<f64>,
    y_n: f64,
    beta_l: Vec<f64>,
    beta_u: Vec<f64>,
    counters: SmiCounters,
}

impl SmiCore {
    pub fn from_scenario(sc: &Scenario) -> Self {
        let id = &sc.identifier;
        let p = sc.n_params();
        let obe = Obe::new(DVector::from_column_slice(&id.theta_c0), id.p0, id.divergence_policy, id.min_gain);
        let mut s = SmiCore {
            model: sc.model.clone(),
            filters: FilterBank::new(id.w, sc.rates.control_period_s, sc.model.order, p - 1),
            obe,
            policy: id.divergence_policy,
            ratio: sc.smi_ratio(),
            delta_scale: 1.0 + id.delta_inflation,
            samples: 0,
            neg_phi: vec![0.0; p - 1],
            phi_n: DVector::zeros(p),
            y_n: 0.0,
            beta_l: vec![0.0; p],
            beta_u: vec![0.0; p],
            counters: SmiCounters::default(),
        };
        s.refresh_bounds();
        s
    }

    fn refresh_bounds(&mut self) {
        coordinate_bounds(self.obe.center(), self.obe.shape(), &mut self.beta_l, &mut self.beta_u);
    }

    /// Feeds the sample with index `k` (k = 0, 1, … at h-spaced instants): state x̄ and the
    /// input held over the interval ending at it. Returns `Some` at every SMI instant k·ratio
    /// with k ≥ 1. The caller guarantees consecutive samples (a gap restarts nothing here;
    /// the shell counts gaps).
    pub fn push_sample(&mut self, xbar: &[f64], u_held: f64, t: f64) -> Option<SmiStep> {
        for (o, b) in self.neg_phi.iter_mut().zip(self.model.basis.iter()) {
            *o = -b.eval(xbar);
        }
        let delta = self.model.delta_bound(xbar, t) * self.delta_scale;
        let index = self.samples;
        self.samples += 1;
        let reg = self.filters.push(xbar, &self.neg_phi, delta, u_held);
        if index == 0 || index % self.ratio != 0 {
            return None;
        }
        let k = index / self.ratio;
        let status = match normalise(&reg.phi_f, reg.u_f, reg.delta_f, &mut self.phi_n) {
            None => {
                self.counters.no_data += 1;
                SmiStatus::NoData
            }
            Some(y) => {
                self.y_n = y;
                match self.obe.update(&self.phi_n, y) {
                    ObeOutcome::Updated { .. } => {
                        self.counters.updates += 1;
                        SmiStatus::Updated
                    }
                    ObeOutcome::Skipped => {
                        self.counters.skipped += 1;
                        SmiStatus::Skipped
                    }
                    ObeOutcome::Diverged(why) => {
                        self.counters.divergences += 1;
                        if self.policy == DivergencePolicy::Reset {
                            self.counters.resets += 1;
                            SmiStatus::Reset(why)
                        } else {
                            SmiStatus::Diverged(why)
                        }
                    }
                }
            }
        };
        self.refresh_bounds();
        Some(SmiStep { k, status })
    }

    /// β_l, β_u of the current ellipsoid.
    pub fn bounds(&self) -> (&[f64], &[f64]) {
        (&self.beta_l, &self.beta_u)
    }
    pub fn obe(&self) -> &Obe {
        &self.obe
    }
    /// The normalised datum (φ', y') of the last SMI step.
    pub fn last_datum(&self) -> (&DVector<f64>, f64) {
        (&self.phi_n, self.y_n)
    }
    pub fn counters(&self) -> SmiCounters {
        self.counters
    }
    pub fn ratio(&self) -> u64 {
        self.ratio
    }
    pub fn samples_seen(&self) -> u64 {
        self.samples
    }
}
