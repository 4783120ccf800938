//! Validation on receipt: every message is checked before anything uses it — this run's
//! id, finite values, plausible magnitudes, strictly increasing sequence numbers, sane
//! shape. A rejected message is counted by reason and never applied.

use crate::messages::{
    bounds_evidence, bounds_status, Bounds, Command, Header, Horizon, PlantSample, MAX_HORIZON, MAX_ORDER, MAX_PARAMS,
};

/// Why a message was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// Another run's message (another stack, or a stale process).
    ForeignRun,
    /// seq not greater than the last accepted one (old or duplicate).
    OldSeq,
    /// A NaN or infinite value.
    NonFinite,
    /// A value beyond the configured magnitude limit.
    Absurd,
    /// order / p / indices that do not match this run.
    BadShape,
}

impl Reject {
    pub const ALL: [Reject; 5] =
        [Reject::ForeignRun, Reject::OldSeq, Reject::NonFinite, Reject::Absurd, Reject::BadShape];
    pub fn as_str(&self) -> &'static str {
        match self {
            Reject::ForeignRun => "foreign_run",
            Reject::OldSeq => "old_seq",
            Reject::NonFinite => "non_finite",
            Reject::Absurd => "absurd_magnitude",
            Reject::BadShape => "bad_shape",
        }
    }
    fn index(&self) -> usize {
        *self as usize
    }
}

/// Rejections by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RejectCounts(pub [u64; 5]);

impl RejectCounts {
    pub fn add(&mut self, r: Reject) {
        self.0[r.index()] += 1;
    }
    pub fn total(&self) -> u64 {
        self.0.iter().sum()
    }
    pub fn get(&self, r: Reject) -> u64 {
        self.0[r.index()]
    }
}

/// Checks run id and sequence of one stream; `last_seq` advances only on acceptance
/// (call [`SeqCheck::accept`] after all other checks passed).
#[derive(Debug, Clone, Copy)]
pub struct SeqCheck {
    run_id: u64,
    last_seq: u64,
}

impl SeqCheck {
    pub fn new(run_id: u64) -> Self {
        SeqCheck { run_id, last_seq: 0 }
    }
    #[inline]
    pub fn check(&self, h: &Header) -> Result<(), Reject> {
        if h.run_id != self.run_id {
            return Err(Reject::ForeignRun);
        }
        if h.seq <= self.last_seq {
            return Err(Reject::OldSeq);
        }
        Ok(())
    }
    #[inline]
    pub fn accept(&mut self, h: &Header) {
        self.last_seq = h.seq;
    }
    pub fn last_seq(&self) -> u64 {
        self.last_seq
    }
    /// Sequence numbers skipped before `h` (messages never received: lost, or overwritten
    /// in a receive buffer by newer ones); 0 before the first accepted message.
    #[inline]
    pub fn gap(&self, h: &Header) -> u64 {
        if self.last_seq == 0 {
            0
        } else {
            h.seq.saturating_sub(self.last_seq + 1)
        }
    }
}

#[inline]
fn finite_all(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

#[inline]
fn within(v: &[f64], limit: f64) -> bool {
    v.iter().all(|x| x.abs() <= limit)
}

/// Magnitude limits (physical plausibility), from the scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// |x̄_i| above this is absurd.
    pub state: f64,
    /// |u| above this is absurd (a command beyond saturation is *not* applied).
    pub input: f64,
    /// |β| above this is absurd.
    pub bound: f64,
}

/// Validates a plant sample (shape, finiteness, magnitude; seq/run via `seq`).
#[inline]
pub fn check_sample(s: &PlantSample, seq: &SeqCheck, order: usize, lim: &Limits) -> Result<(), Reject> {
    seq.check(&s.header)?;
    if s.order as usize != order || order > MAX_ORDER {
        return Err(Reject::BadShape);
    }
    let x = &s.xbar[..order];
    if !finite_all(x) || !s.t.is_finite() || !s.u_applied.is_finite() {
        return Err(Reject::NonFinite);
    }
    if !within(x, lim.state) || s.u_applied.abs() > lim.input {
        return Err(Reject::Absurd);
    }
    Ok(())
}

/// Validates a command. A command beyond ±u_max (with a little slack) is absurd: a
/// correct controller saturates.
#[inline]
pub fn check_command(c: &Command, seq: &SeqCheck, lim: &Limits) -> Result<(), Reject> {
    seq.check(&c.header)?;
    if !c.u.is_finite() {
        return Err(Reject::NonFinite);
    }
    if c.u.abs() > lim.input {
        return Err(Reject::Absurd);
    }
    Ok(())
}

/// Validates a command horizon: shape (`len` ≤ [`MAX_HORIZON`]), finiteness and
/// |u| ≤ u_max of the used entries. A horizon with one bad entry is rejected whole.
#[inline]
pub fn check_horizon(h: &Horizon, seq: &SeqCheck, lim: &Limits) -> Result<(), Reject> {
    seq.check(&h.header)?;
    let len = h.len as usize;
    if len > MAX_HORIZON {
        return Err(Reject::BadShape);
    }
    let u = &h.u[..len];
    if !finite_all(u) {
        return Err(Reject::NonFinite);
    }
    if !within(u, lim.input) {
        return Err(Reject::Absurd);
    }
    Ok(())
}

/// Validates SMI bounds: shape, finiteness of the used entries, β_l ≤ β_u, magnitude, and
/// the evidence bits (only defined ones; `CONSISTENT` only with status UPDATED or SKIPPED).
/// (Bounds that would *widen* ρ̂ are valid messages; the shrink rule ignores them.)
#[inline]
pub fn check_bounds(b: &Bounds, seq: &SeqCheck, p: usize, lim: &Limits) -> Result<(), Reject> {
    seq.check(&b.header)?;
    if b.p as usize != p || p > MAX_PARAMS {
        return Err(Reject::BadShape);
    }
    let (l, u) = (&b.beta_l[..p], &b.beta_u[..p]);
    if !finite_all(l) || !finite_all(u) {
        return Err(Reject::NonFinite);
    }
    if !within(l, lim.bound) || !within(u, lim.bound) {
        return Err(Reject::Absurd);
    }
    if l.iter().zip(u).any(|(a, b)| a > b) {
        return Err(Reject::BadShape);
    }
    if b.evidence & !bounds_evidence::ALL != 0 {
        return Err(Reject::BadShape);
    }
    let committed = b.status == bounds_status::UPDATED || b.status == bounds_status::SKIPPED;
    if b.evidence & bounds_evidence::CONSISTENT != 0 && !committed {
        return Err(Reject::BadShape);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lim() -> Limits {
        Limits { state: 1e3, input: 20.0 * 1.000_001, bound: 1e6 }
    }

    #[test]
    fn gaps_count_the_sequence_numbers_skipped() {
        let mut seq = SeqCheck::new(7);
        let h = |n| Header { seq: n, stamp_ns: 0, run_id: 7 };
        assert_eq!(seq.gap(&h(5)), 0, "nothing accepted yet: no gap");
        seq.accept(&h(5));
        assert_eq!(seq.gap(&h(6)), 0);
        assert_eq!(seq.gap(&h(9)), 3);
        assert_eq!(seq.gap(&h(5)), 0, "an old one is rejected, not a gap");
        seq.accept(&h(9));
        assert_eq!(seq.gap(&h(100)), 90);
    }

    #[test]
    fn sample_checks() {
        let mut seq = SeqCheck::new(7);
        let mut s = PlantSample { header: Header { seq: 1, stamp_ns: 0, run_id: 7 }, order: 2, ..Default::default() };
        assert_eq!(check_sample(&s, &seq, 2, &lim()), Ok(()));
        seq.accept(&s.header);
        assert_eq!(check_sample(&s, &seq, 2, &lim()), Err(Reject::OldSeq));
        s.header.seq = 2;
        s.xbar[1] = f64::NAN;
        assert_eq!(check_sample(&s, &seq, 2, &lim()), Err(Reject::NonFinite));
        s.xbar[1] = 1e9;
        assert_eq!(check_sample(&s, &seq, 2, &lim()), Err(Reject::Absurd));
        s.xbar[1] = 0.0;
        s.header.run_id = 8;
        assert_eq!(check_sample(&s, &seq, 2, &lim()), Err(Reject::ForeignRun));
        s.header.run_id = 7;
        s.order = 3;
        assert_eq!(check_sample(&s, &seq, 2, &lim()), Err(Reject::BadShape));
    }

    #[test]
    fn command_and_bounds_checks() {
        let seq = SeqCheck::new(1);
        let mut c =
            Command { header: Header { seq: 1, stamp_ns: 0, run_id: 1 }, u: f64::INFINITY, ..Default::default() };
        assert_eq!(check_command(&c, &seq, &lim()), Err(Reject::NonFinite));
        c.u = 25.0;
        assert_eq!(check_command(&c, &seq, &lim()), Err(Reject::Absurd));
        c.u = 20.0;
        assert_eq!(check_command(&c, &seq, &lim()), Ok(()));
        let mut b = Bounds { header: c.header, p: 4, ..Default::default() };
        b.beta_l[0] = 1.0;
        assert_eq!(check_bounds(&b, &seq, 4, &lim()), Err(Reject::BadShape));
        b.beta_u[0] = 2.0;
        assert_eq!(check_bounds(&b, &seq, 4, &lim()), Ok(()));
        b.evidence = bounds_evidence::CONSISTENT;
        assert_eq!(check_bounds(&b, &seq, 4, &lim()), Ok(()), "UPDATED and consistent");
        b.status = bounds_status::DIVERGED;
        assert_eq!(check_bounds(&b, &seq, 4, &lim()), Err(Reject::BadShape), "consistent needs a committed step");
        b.evidence = 0;
        assert_eq!(check_bounds(&b, &seq, 4, &lim()), Ok(()));
        b.evidence = 1 << 5;
        assert_eq!(check_bounds(&b, &seq, 4, &lim()), Err(Reject::BadShape), "undefined evidence bit");
        b.evidence = 0;
        b.beta_u[3] = f64::NAN;
        assert_eq!(check_bounds(&b, &seq, 4, &lim()), Err(Reject::NonFinite));
    }

    #[test]
    fn horizon_checks() {
        let seq = SeqCheck::new(1);
        let mut h = Horizon { header: Header { seq: 1, stamp_ns: 0, run_id: 1 }, len: 3, ..Default::default() };
        assert_eq!(check_horizon(&h, &seq, &lim()), Ok(()));
        h.u[2] = f64::NAN;
        assert_eq!(check_horizon(&h, &seq, &lim()), Err(Reject::NonFinite));
        h.u[2] = -21.0;
        assert_eq!(check_horizon(&h, &seq, &lim()), Err(Reject::Absurd));
        h.len = 2; // the bad entry is no longer used
        assert_eq!(check_horizon(&h, &seq, &lim()), Ok(()));
        h.len = MAX_HORIZON as u32 + 1;
        assert_eq!(check_horizon(&h, &seq, &lim()), Err(Reject::BadShape));
    }
}
