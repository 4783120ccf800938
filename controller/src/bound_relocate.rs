//! The `follow_smi` bounds rule: the paper's shrinking (28)–(29) for as long as the
//! identifier's evidence is consistent with ρ̂, and one relocation of ρ̂ when it is not
//! (docs/unknown-bounds.md has the argument).
//!
//! * **Evidence.** E = ∩ β(jT) over the SMI steps j whose β the identifier flagged
//!   *consistent* (committed or skipped update, no divergence/reset/outlier within its
//!   hold-off). Under |Δ| ≤ δ and θ in the initial ball, every β(jT) contains θ (and the
//!   whole set of θ consistent with the data up to jT), so E does too.
//! * **Refutation.** ρ̂(0) claims θ ∈ [ρ̂_l(0), ρ̂_u(0)]. When, at a consistent step, E is
//!   disjoint from the current shrink targets on some coordinate i (E_il > ρ̂_iu or
//!   E_iu < ρ̂_il: θ_i lies outside ρ̂_i, because θ_i ∈ E_i), the claim is refuted.
//! * **Relocation** (at most once): *every* coordinate of ρ̂ moves to E at once (a refuted
//!   box tells nothing about its other coordinates either; a ramp from a box that misses
//!   θ would miss it for one more T), θ̂ is clamped into it at the next step (P1), and
//!   from then on the targets are E, reached by the usual ramp; E only tightens (ρ̂ never
//!   widens after the move, and never beyond the evidence: ρ̂ ⊆ E ⊆ every consistent β).
//! * **Outliers.** Only consistent β's enter E or trigger anything; other β's are ignored
//!   after the move (ρ̂ is held) and, before it, go through the paper's rule as with
//!   `shrink`. A consistent β that contradicts E on a coordinate (disjoint: the noise
//!   bound was violated undetected) is counted and leaves that coordinate of E alone.
//!
//! While no relocation has happened the rule calls [`BoundShrink::apply_beta`] exactly as
//! `shrink` does: with θ inside ρ̂(0) the run is the same, bit for bit.

use crate::bound_shrink::BoundShrink;

/// What the relocation rule did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RelocationCounters {
    /// β's flagged consistent.
    pub consistent_beta: u64,
    /// Relocations of ρ̂ (0 or 1).
    pub relocations: u64,
    /// When the relocation happened, s.
    pub first_relocation_t: Option<f64>,
    /// Consistent β entries disjoint from the evidence E (|Δ| ≤ δ violated undetected).
    pub evidence_conflicts: u64,
}

/// The `follow_smi` state: the evidence E and whether ρ̂ has moved to it.
#[derive(Debug, Clone)]
pub struct FollowSmi {
    ev_l: Vec<f64>,
    ev_u: Vec<f64>,
    following: bool,
    counters: RelocationCounters,
}

impl FollowSmi {
    pub fn new(p: usize) -> Self {
        FollowSmi {
            ev_l: vec![f64::NEG_INFINITY; p],
            ev_u: vec![f64::INFINITY; p],
            following: false,
            counters: RelocationCounters::default(),
        }
    }

    /// E ← E ∩ β for a consistent β (entries that are not finite or have β_l > β_u are
    /// skipped; a disjoint entry is a conflict, counted, E kept).
    fn absorb(&mut self, beta_l: &[f64], beta_u: &[f64]) {
        self.counters.consistent_beta += 1;
        for i in 0..self.ev_l.len() {
            let (bl, bu) = (beta_l[i], beta_u[i]);
            if !(bl.is_finite() && bu.is_finite()) || bl > bu {
                continue;
            }
            let (l, u) = (self.ev_l[i].max(bl), self.ev_u[i].min(bu));
            if l > u {
                self.counters.evidence_conflicts += 1;
                continue;
            }
            self.ev_l[i] = l;
            self.ev_u[i] = u;
        }
    }

    /// Whether E shows that θ is outside the targets on some coordinate.
    fn refutes(&self, target_l: &[f64], target_u: &[f64]) -> bool {
        (0..self.ev_l.len()).any(|i| self.ev_l[i] > target_u[i] || self.ev_u[i] < target_l[i])
    }

    /// One β at time `t`, applied to `shrink`.
    pub fn apply(&mut self, shrink: &mut BoundShrink, t: f64, beta_l: &[f64], beta_u: &[f64], consistent: bool) {
        if consistent {
            self.absorb(beta_l, beta_u);
        }
        if self.following {
            if consistent {
                shrink.retarget(t, &self.ev_l, &self.ev_u);
            }
            return;
        }
        let (tl, tu) = shrink.targets();
        if consistent && self.refutes(tl, tu) {
            shrink.relocate(t, &self.ev_l, &self.ev_u);
            self.following = true;
            self.counters.relocations += 1;
            self.counters.first_relocation_t = Some(t);
            return;
        }
        shrink.apply_beta(t, beta_l, beta_u);
    }

    /// The evidence E = ∩ of the consistent β's (±∞ before the first).
    pub fn evidence(&self) -> (&[f64], &[f64]) {
        (&self.ev_l, &self.ev_u)
    }
    /// Whether ρ̂ has moved to the evidence.
    pub fn following(&self) -> bool {
        self.following
    }
    pub fn counters(&self) -> RelocationCounters {
        self.counters
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use smiarc_contract::scenario::ShrinkProfile;

    fn targets(b: &BoundShrink) -> (Vec<f64>, Vec<f64>) {
        let (l, u) = b.targets();
        (l.to_vec(), u.to_vec())
    }

    #[test]
    fn overlapping_evidence_only_shrinks_as_the_paper() {
        let mut a = BoundShrink::new(&[0.0, 0.0], &[0.2, 0.5], 0.02, ShrinkProfile::Linear);
        let mut b = a.clone();
        let mut f = FollowSmi::new(2);
        for (k, (bl, bu)) in [([0.05, -1.0], [0.3, 1.0]), ([0.1, 0.05], [0.25, 0.4])].iter().enumerate() {
            let t = 0.02 * (k + 1) as f64;
            a.apply_beta(t, bl, bu);
            f.apply(&mut b, t, bl, bu, true);
        }
        assert_eq!(targets(&a), targets(&b));
        assert_eq!(f.counters().relocations, 0);
    }

    #[test]
    fn disjoint_consistent_evidence_relocates_every_coordinate_once() {
        let mut b = BoundShrink::new(&[0.0, 0.0], &[0.2, 0.5], 0.02, ShrinkProfile::Linear);
        let mut f = FollowSmi::new(2);
        f.apply(&mut b, 0.02, &[0.1, -2.0], &[0.3, 2.0], true);
        f.apply(&mut b, 0.04, &[0.21, -1.0], &[0.35, 1.5], true); // E_0 = [0.21, 0.3] > 0.2
        assert!(f.following());
        assert_eq!(targets(&b), (vec![0.21, -1.0], vec![0.3, 1.5]));
        f.apply(&mut b, 0.06, &[0.2, -3.0], &[0.25, 0.3], true);
        assert_eq!(targets(&b), (vec![0.21, -1.0], vec![0.25, 0.3]), "E only tightens");
        f.apply(&mut b, 0.08, &[0.5, -3.0], &[0.6, 3.0], true); // conflicts on coordinate 0
        assert_eq!(targets(&b), (vec![0.21, -1.0], vec![0.25, 0.3]));
        assert_eq!(f.counters().evidence_conflicts, 1);
        assert_eq!(f.counters().relocations, 1);
        assert_eq!(f.counters().first_relocation_t, Some(0.04));
    }

    #[test]
    fn inconsistent_beta_never_relocates_nor_enters_the_evidence() {
        let mut a = BoundShrink::new(&[0.0], &[0.2], 0.02, ShrinkProfile::Linear);
        let mut b = a.clone();
        let mut f = FollowSmi::new(1);
        for (k, bl, bu) in [(1, 0.5, 0.6), (2, 0.55, 0.58)] {
            let t = 0.02 * k as f64;
            a.apply_beta(t, &[bl], &[bu]);
            f.apply(&mut b, t, &[bl], &[bu], false);
        }
        assert!(!f.following());
        assert_eq!(targets(&a), targets(&b), "the paper's rule (here: frozen)");
        assert_eq!(f.evidence().0, &[f64::NEG_INFINITY]);
    }
}
