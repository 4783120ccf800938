//! The bound-shrinking algorithm (28)–(29): ρ̂(t) from the discrete SMI bounds β(kT).
//!
//! ρ̂ only ever tightens: when a new β arrives at time t_k, each bound's *target* becomes
//! min(target_u, β_u) and max(target_l, β_l), and ρ̂ moves from its current value to the
//! target along f((t − t_k)/T) over one SMI period T, then stays. With f(x) = x (the paper's
//! digital choice) ρ̂̇ is the slope of the current segment; `Smooth` uses f = 3x² − 2x³.
//!
//! Robustness rules (docs/paper-notes.md): a non-finite β entry (or β_l > β_u) is ignored and counted;
//! if a parameter's lower and upper targets would cross, that parameter's bounds freeze
//! where they are, for good (the paper: "simply stop the changing of that bound").
//!
//! Targets are compared with the previous *targets* (not the current ramp value), so a
//! β that arrives late, before the previous ramp ended, still cannot widen anything.

use smiarc_contract::scenario::ShrinkProfile;

/// Counters of the shrink rule.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ShrinkCounters {
    /// β vectors received.
    pub received: u64,
    /// β entries ignored (non-finite, or β_l > β_u).
    pub ignored_entries: u64,
    /// Parameters whose bounds froze (targets would cross).
    pub frozen: u64,
    /// β entries looser than the current bounds on both sides (they change nothing: ρ̂
    /// never widens). A diverged or restarted identifier, or a bad publisher, shows here.
    pub looser_entries: u64,
}

#[derive(Debug, Clone)]
pub struct BoundShrink {
    profile: ShrinkProfile,
    period: f64,
    start_l: Vec<f64>,
    start_u: Vec<f64>,
    target_l: Vec<f64>,
    target_u: Vec<f64>,
    frozen: Vec<bool>,
    t0: f64,
    counters: ShrinkCounters,
}

impl BoundShrink {
    /// ρ̂(0) = [`lower`, `upper`]; `period` = T.
    pub fn new(lower: &[f64], upper: &[f64], period: f64, profile: ShrinkProfile) -> Self {
        BoundShrink {
            profile,
            period,
            start_l: lower.to_vec(),
            start_u: upper.to_vec(),
            target_l: lower.to_vec(),
            target_u: upper.to_vec(),
            frozen: vec![false; lower.len()],
            t0: f64::NEG_INFINITY,
            counters: ShrinkCounters::default(),
        }
    }

    #[inline]
    fn progress(&self, t: f64) -> (f64, f64) {
        // (f, df/dt)
        // A segment ends at t0 + T; times are products k·h, so allow for their rounding.
        let x = ((t - self.t0) / self.period).max(0.0);
        if x >= 1.0 - 1e-9 || x.is_nan() {
            return (1.0, 0.0);
        }
        match self.profile {
            ShrinkProfile::Linear => (x, 1.0 / self.period),
            ShrinkProfile::Smooth => (x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x) / self.period),
        }
    }

    /// A new β at time `t` (28)–(29).
    pub fn apply_beta(&mut self, t: f64, beta_l: &[f64], beta_u: &[f64]) {
        self.counters.received += 1;
        self.restart_ramp(t);
        for i in 0..self.start_l.len() {
            if self.frozen[i] {
                // a frozen parameter stays where it froze
                self.target_l[i] = self.start_l[i];
                self.target_u[i] = self.start_u[i];
                continue;
            }
            let (bl, bu) = (beta_l[i], beta_u[i]);
            if !(bl.is_finite() && bu.is_finite()) || bl > bu {
                self.counters.ignored_entries += 1;
                continue;
            }
            if bl < self.target_l[i] && bu > self.target_u[i] {
                self.counters.looser_entries += 1;
            }
            let tl = self.target_l[i].max(bl);
            let tu = self.target_u[i].min(bu);
            if tl > tu {
                // the bounds would cross: stop changing this parameter, where it is now
                self.frozen[i] = true;
                self.counters.frozen += 1;
                self.target_l[i] = self.start_l[i];
                self.target_u[i] = self.start_u[i];
                continue;
            }
            self.target_l[i] = tl;
            self.target_u[i] = tu;
        }
        self.t0 = t;
    }

    /// The ramp restarts from where ρ̂ is at `t`.
    fn restart_ramp(&mut self, t: f64) {
        let (f, _) = self.progress(t);
        for i in 0..self.start_l.len() {
            self.start_l[i] += f * (self.target_l[i] - self.start_l[i]);
            self.start_u[i] += f * (self.target_u[i] - self.start_u[i]);
            if f >= 1.0 {
                self.start_l[i] = self.target_l[i];
                self.start_u[i] = self.target_u[i];
            }
        }
    }

    /// Moves every parameter's target to [`lower`, `upper`] at time `t`, whatever the
    /// targets were, ramping there from where ρ̂ is now along f over one period T, as after
    /// a β (this is *not* (28)–(29): the `follow_smi` rule uses it once ρ̂ follows the
    /// identifier's evidence, which only tightens; docs/unknown-bounds.md). Frozen
    /// parameters thaw. Entries with lower > upper or non-finite ones keep their target.
    pub fn retarget(&mut self, t: f64, lower: &[f64], upper: &[f64]) {
        self.restart_ramp(t);
        for i in 0..self.start_l.len() {
            let (l, u) = (lower[i], upper[i]);
            if l.is_finite() && u.is_finite() && l <= u {
                self.target_l[i] = l;
                self.target_u[i] = u;
                self.frozen[i] = false;
            }
        }
        self.t0 = t;
    }

    /// Puts ρ̂ at [`lower`, `upper`] from time `t` on, at once (no ramp: the relocation of
    /// `follow_smi` moves ρ̂ onto the evidence in one step, so that θ is inside ρ̂ from the
    /// relocation on; the controller clamps θ̂ into the new ρ̂ at its next step, P1).
    /// Entries with lower > upper or non-finite ones stay where they are.
    pub fn relocate(&mut self, t: f64, lower: &[f64], upper: &[f64]) {
        self.retarget(t, lower, upper);
        self.start_l.copy_from_slice(&self.target_l);
        self.start_u.copy_from_slice(&self.target_u);
    }

    /// ρ̂_l(t), ρ̂_u(t) and their rates ρ̂̇_l, ρ̂̇_u (the slope of the current segment).
    #[inline]
    pub fn evaluate(&self, t: f64, lower: &mut [f64], upper: &mut [f64], dlower: &mut [f64], dupper: &mut [f64]) {
        let (f, df) = self.progress(t);
        for i in 0..self.start_l.len() {
            let span_l = self.target_l[i] - self.start_l[i];
            let span_u = self.target_u[i] - self.start_u[i];
            if f >= 1.0 {
                lower[i] = self.target_l[i];
                upper[i] = self.target_u[i];
            } else {
                lower[i] = self.start_l[i] + f * span_l;
                upper[i] = self.start_u[i] + f * span_u;
            }
            dlower[i] = df * span_l;
            dupper[i] = df * span_u;
        }
    }

    /// The tightest bounds committed so far (where ρ̂ will be at the end of the ramp).
    pub fn targets(&self) -> (&[f64], &[f64]) {
        (&self.target_l, &self.target_u)
    }
    pub fn frozen(&self) -> &[bool] {
        &self.frozen
    }
    pub fn counters(&self) -> ShrinkCounters {
        self.counters
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(b: &BoundShrink, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = b.targets().0.len();
        let (mut l, mut u, mut dl, mut du) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        b.evaluate(t, &mut l, &mut u, &mut dl, &mut du);
        (l, u, dl, du)
    }

    #[test]
    fn linear_ramp_reaches_beta_after_one_period() {
        let mut b = BoundShrink::new(&[0.0], &[1.0], 0.02, ShrinkProfile::Linear);
        b.apply_beta(0.02, &[0.2], &[0.6]);
        let (l, u, dl, du) = eval(&b, 0.03);
        assert!((l[0] - 0.1).abs() < 1e-12 && (u[0] - 0.8).abs() < 1e-12);
        assert!((dl[0] - 10.0).abs() < 1e-9 && (du[0] + 20.0).abs() < 1e-9);
        let (l, u, dl, _) = eval(&b, 0.04);
        assert_eq!((l[0], u[0], dl[0]), (0.2, 0.6, 0.0));
    }

    #[test]
    fn looser_beta_changes_nothing_and_nan_is_ignored() {
        let mut b = BoundShrink::new(&[0.0], &[1.0], 0.02, ShrinkProfile::Linear);
        b.apply_beta(0.02, &[-5.0], &[5.0]);
        assert_eq!(eval(&b, 0.05).0, vec![0.0]);
        assert_eq!(eval(&b, 0.05).1, vec![1.0]);
        b.apply_beta(0.04, &[f64::NAN], &[0.5]);
        assert_eq!(b.counters().ignored_entries, 1);
        assert_eq!(eval(&b, 0.1).1, vec![1.0]);
    }

    #[test]
    fn crossing_bounds_freeze() {
        let mut b = BoundShrink::new(&[0.0], &[1.0], 0.02, ShrinkProfile::Linear);
        b.apply_beta(0.02, &[0.4], &[0.5]);
        b.apply_beta(0.04, &[0.7], &[0.9]); // target_l 0.7 > target_u 0.5
        assert!(b.frozen()[0]);
        let (l, u, _, _) = eval(&b, 1.0);
        assert_eq!((l[0], u[0]), (0.4, 0.5));
        b.apply_beta(0.06, &[0.45], &[0.46]);
        let (l, u, _, _) = eval(&b, 1.0);
        assert_eq!((l[0], u[0]), (0.4, 0.5));
    }

    #[test]
    fn relocate_jumps_retarget_ramps_and_both_thaw() {
        let mut b = BoundShrink::new(&[0.0], &[0.2], 0.02, ShrinkProfile::Linear);
        b.apply_beta(0.02, &[0.15], &[0.3]);
        b.apply_beta(0.04, &[0.21], &[0.23]); // crosses: frozen at [0.15, 0.2]
        assert!(b.frozen()[0]);
        b.relocate(0.06, &[0.21], &[0.23]);
        assert!(!b.frozen()[0]);
        assert_eq!(eval(&b, 0.06), (vec![0.21], vec![0.23], vec![0.0], vec![0.0]), "at once");
        b.retarget(0.08, &[0.215], &[0.22]);
        let (l, u, dl, du) = eval(&b, 0.09);
        assert!((l[0] - 0.2125).abs() < 1e-12 && (u[0] - 0.225).abs() < 1e-12, "{l:?} {u:?}");
        assert!((dl[0] - 0.25).abs() < 1e-9 && (du[0] + 0.5).abs() < 1e-9);
        let (l, u, _, _) = eval(&b, 0.1);
        assert_eq!((l[0], u[0]), (0.215, 0.22));
    }

    #[test]
    fn late_beta_restarts_ramp_from_current_value() {
        let mut b = BoundShrink::new(&[0.0], &[1.0], 0.02, ShrinkProfile::Linear);
        b.apply_beta(0.0, &[0.0], &[0.0]);
        b.apply_beta(0.01, &[0.0], &[0.8]); // looser than the target 0.0: target stays 0
        let (_, u, _, _) = eval(&b, 0.01);
        assert!((u[0] - 0.5).abs() < 1e-12);
        let (_, u, _, _) = eval(&b, 0.03);
        assert_eq!(u[0], 0.0);
    }
}
