//! The set-membership identifier as one unit: the filter bank (4) on every sample, and
//! every T (a whole number `ratio` of samples) one normalised (6) OBE update (8)–(17)
//! followed by the coordinate bounds β (docs/paper-notes.md item 6).
//!
//! SMI step k happens at the sample with index k·ratio; the first update is k = 1
//! (δ_f(0) = 0: (6) is undefined at k = 0, docs/paper-notes.md, traps).

use crate::ellipsoid_bounds::coordinate_bounds;
use crate::filters::FilterBank;
use crate::normalise::normalise;
use crate::obe::{DivergenceReason, Obe, ObeOutcome};
use nalgebra::DVector;
use smiarc_contract::scenario::{is_smi_instant, DivergencePolicy, Scenario};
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
    /// The identifier's evidence is consistent at this step: the update was committed or
    /// skipped, and no divergence, reset, missing datum or measurement-gate outlier
    /// happened within `identifier.evidence_holdoff_s` before it (the filters still
    /// remember a spike for a few 1/w). Only such β may move ρ̂ beyond the paper's rule
    /// (`controller.bounds_rule = follow_smi`, docs/unknown-bounds.md).
    pub consistent: bool,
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
    next_index: u64,
    max_rate: Vec<f64>,
    last_good: Vec<f64>,
    last_good_t: f64,
    have_good: bool,
    outliers: u64,
    restarts: u64,
    /// SMI steps after an inconsistency during which β is not flagged consistent.
    holdoff_steps: u64,
    /// The SMI step of the last inconsistency (divergence, reset, no data, outlier).
    last_bad_k: Option<u64>,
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
            next_index: 0,
            max_rate: id.max_rate.clone(),
            last_good: vec![0.0; sc.model.order],
            last_good_t: 0.0,
            have_good: false,
            outliers: 0,
            restarts: 0,
            holdoff_steps: (id.evidence_holdoff_s / sc.rates.smi_period_s).ceil() as u64,
            last_bad_k: None,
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

    /// Feeds the next sample (index = the number of samples fed so far): state x̄ and the
    /// input held over the interval ending at it. Returns `Some` at every SMI instant.
    /// See [`SmiCore::push_sample_at`] for streams that may have gaps.
    pub fn push_sample(&mut self, xbar: &[f64], u_held: f64, t: f64) -> Option<SmiStep> {
        let k = self.samples;
        self.push_sample_at(k, xbar, u_held, t)
    }

    /// Feeds the sample with index `index` (t = index·h). Samples must come in increasing
    /// order; after a gap (`index` > last + 1) the filters restart from this sample (their
    /// discretisation assumes consecutive samples; a restart keeps (4) exact, as at t = 0).
    /// Returns `Some` at every SMI instant index = k·ratio, k ≥ 1, for which the filters
    /// have data (otherwise the step reports `NoData`).
    pub fn push_sample_at(&mut self, index: u64, xbar: &[f64], u_held: f64, t: f64) -> Option<SmiStep> {
        if self.is_outlier(xbar, t) {
            // not filtered; the next good sample is a gap for the filters (they restart).
            // An SMI instant still reports (β unchanged), so a lock-step controller that
            // waits for this instant's bounds gets them.
            self.outliers += 1;
            self.last_bad_k = Some(index.div_ceil(self.ratio));
            if is_smi_instant(index, self.ratio) {
                self.counters.no_data += 1;
                return Some(SmiStep { k: index / self.ratio, status: SmiStatus::NoData, consistent: false });
            }
            return None;
        }
        for (o, b) in self.neg_phi.iter_mut().zip(self.model.basis.iter()) {
            *o = -b.eval(xbar);
        }
        let delta = self.model.delta_bound(xbar, t) * self.delta_scale;
        if self.samples > 0 && index != self.next_index {
            self.filters.restart();
            self.restarts += 1;
        }
        self.samples += 1;
        self.next_index = index + 1;
        let reg = self.filters.push(xbar, &self.neg_phi, delta, u_held);
        if !is_smi_instant(index, self.ratio) {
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
        let committed = matches!(status, SmiStatus::Updated | SmiStatus::Skipped);
        if !committed {
            self.last_bad_k = Some(k);
        }
        let consistent = committed && self.last_bad_k.is_none_or(|b| k > b + self.holdoff_steps);
        Some(SmiStep { k, status, consistent })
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
    /// The measurement gate (`identifier.max_rate`); remembers the sample if it passes.
    fn is_outlier(&mut self, xbar: &[f64], t: f64) -> bool {
        if self.max_rate.is_empty() {
            return false;
        }
        if self.have_good {
            let dt = t - self.last_good_t;
            if dt > 0.0 {
                for i in 0..self.max_rate.len() {
                    if (xbar[i] - self.last_good[i]).abs() > self.max_rate[i] * dt {
                        return true;
                    }
                }
            }
        }
        let n = self.last_good.len();
        self.last_good.copy_from_slice(&xbar[..n]);
        self.last_good_t = t;
        self.have_good = true;
        false
    }

    /// Samples the measurement gate rejected.
    pub fn outliers(&self) -> u64 {
        self.outliers
    }

    /// |u'_f − φ'_fᵀθ| of the last SMI datum for a given θ (e.g. the true one: ≤ 1 when the
    /// noise model holds).
    pub fn residual(&self, theta: &[f64]) -> f64 {
        (self.y_n - self.phi_n.iter().zip(theta).map(|(a, b)| a * b).sum::<f64>()).abs()
    }
    /// Filter restarts after sample gaps.
    pub fn filter_restarts(&self) -> u64 {
        self.restarts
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
