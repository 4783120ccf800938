//! The suite's first checks, each fed every sample and giving its own row: the sample
//! stream (consecutive k, t = k·h, increasing seq), the `u_applied` echo, the bad commands
//! that must not be applied, and the hold phase (silence → DEADLINE_MISSED, the held
//! command for the budget, SAFE_STOP, no re-arm without ARM_REQUEST, re-arm with it).

use super::supervision::Obs;
use super::{Rows, BAD_AT, NO_ARM, SILENT, STOP_FROM};
use smiarc_contract::messages::PlantSample;

/// Consecutive k, t = k·h, strictly increasing seq.
#[derive(Default)]
pub(super) struct Sequence {
    k_ok: bool,
    k_detail: String,
    seq_ok: bool,
    pub last_k: Option<u64>,
    last_seq: u64,
}

impl Sequence {
    pub fn new() -> Self {
        Sequence { k_ok: true, seq_ok: true, ..Default::default() }
    }

    /// Feeds a sample of this run; whether it follows the previous one (k = previous + 1).
    pub fn feed(&mut self, s: &PlantSample, h: f64) -> bool {
        let k = s.k;
        if let Some(l) = self.last_k {
            if k != l + 1 && self.k_ok {
                self.k_ok = false;
                self.k_detail = format!("k = {k} after {l}");
            }
        }
        if (s.t - k as f64 * h).abs() > 1e-12 * (1.0 + s.t.abs()) && self.k_ok {
            self.k_ok = false;
            self.k_detail = format!("t = {} at k = {k} (k·h = {})", s.t, k as f64 * h);
        }
        if s.header.seq <= self.last_seq {
            self.seq_ok = false;
        }
        self.last_seq = s.header.seq;
        let consecutive = self.last_k.is_some_and(|l| k == l + 1);
        self.last_k = Some(k);
        consecutive
    }

    pub fn k_row(&self, rows: &mut Rows, samples: u64) {
        let detail = if self.k_ok { format!("k = 0 … {}", self.last_k.unwrap_or(0)) } else { self.k_detail.clone() };
        rows.add("consecutive k, t = k·h", self.k_ok && samples > 0, detail);
    }

    pub fn seq_row(&self, rows: &mut Rows) {
        let detail = if self.seq_ok { "yes" } else { "a seq did not increase" };
        rows.add("strictly increasing seq", self.seq_ok, detail);
    }
}

/// `u_applied` against the command that applies, and the bad commands never applied.
#[derive(Default)]
pub(super) struct Echo {
    checked: u64,
    bad: Vec<String>,
    /// The bad commands sent: (k answered, u).
    pub bad_sent: Vec<(u64, f64)>,
    bad_applied: Vec<String>,
    bad_checked: u64,
}

impl Echo {
    /// Sample k applied `applied` over [t_{k−1}, t_k]; `expect`: what the contract says.
    pub fn feed(&mut self, k: u64, applied: f64, expect: f64, armed: bool, tol: f64) {
        let answered_bad = self.bad_sent.iter().any(|(bk, _)| *bk == k - 1);
        let in_bad_phase = (BAD_AT..BAD_AT + 40).contains(&(k - 1));
        if (applied - expect).abs() > tol || !applied.is_finite() {
            if in_bad_phase && answered_bad {
                self.bad_applied.push(format!("k = {k}: u_applied = {applied} (good command {expect})"));
            } else if self.bad.len() < 5 {
                self.bad.push(format!("k = {k}: u_applied = {applied} expected {expect}"));
            } else {
                self.bad.push(String::new());
            }
        } else if armed {
            self.checked += 1;
        }
        if answered_bad {
            self.bad_checked += 1;
        }
    }

    /// (armed samples checked, mismatches).
    pub fn counts(&self) -> (u64, u64) {
        (self.checked, self.bad.len() as u64)
    }

    pub fn echo_row(&self, rows: &mut Rows, tol: f64) {
        let n = self.bad.len();
        let detail = if n == 0 {
            format!("{} samples checked (tolerance {tol} N)", self.checked)
        } else {
            let shown: Vec<String> = self.bad.iter().filter(|e| !e.is_empty()).cloned().collect();
            format!("{n} mismatches: {}", shown.join("; "))
        };
        rows.add("u_applied echoes the command applied", n == 0 && self.checked > 100, detail);
    }

    pub fn bad_row(&self, rows: &mut Rows) {
        let ok = self.bad_applied.is_empty() && self.bad_checked == 4;
        let detail = if self.bad_applied.is_empty() {
            format!("{} of 4 checked", self.bad_checked)
        } else {
            self.bad_applied.join("; ")
        };
        rows.add("bad commands (NaN, foreign run, old seq, |u| > u_max) not applied", ok, detail);
    }
}

/// The hold phase: silent from `stop_at` (the first armed, in-time sample from
/// [`STOP_FROM`] with the counter at 0) for [`SILENT`] samples, then answers without
/// ARM_REQUEST until `arm_at`, then with it.
pub(super) struct HoldPhase {
    pub stop_at: u64,
    resume_at: u64,
    pub arm_at: u64,
    missed_seen: bool,
    safe_at: Option<u64>,
    safe_u_bad: bool,
    self_rearm: Option<u64>,
    rearm_at: Option<u64>,
}

impl HoldPhase {
    pub fn new() -> Self {
        HoldPhase {
            stop_at: u64::MAX,
            resume_at: u64::MAX,
            arm_at: u64::MAX,
            missed_seen: false,
            safe_at: None,
            safe_u_bad: false,
            self_rearm: None,
            rearm_at: None,
        }
    }

    /// Feeds sample `o`; `counter`: the plant's miss counter as the suite follows it.
    pub fn feed(&mut self, o: &Obs, counter: u64) {
        let k = o.k;
        if self.stop_at == u64::MAX && k >= STOP_FROM && o.armed && !o.missed && !o.safe && counter == 0 {
            self.stop_at = k;
            self.resume_at = k + SILENT;
            self.arm_at = self.resume_at + NO_ARM;
        }
        if k < self.stop_at {
            return;
        }
        self.missed_seen |= o.missed;
        if o.safe && self.safe_at.is_none() && k < self.resume_at {
            self.safe_at = Some(k);
            self.safe_u_bad |= o.u != 0.0;
        }
        let answered_no_arm = (self.resume_at + 1..=self.arm_at).contains(&k);
        if answered_no_arm && o.armed && self.self_rearm.is_none() {
            self.self_rearm = Some(k);
        }
        self.safe_u_bad |= answered_no_arm && o.u != 0.0;
        if k > self.arm_at && o.armed && self.rearm_at.is_none() {
            self.rearm_at = Some(k);
        }
    }

    /// The test controller does not answer sample k.
    pub fn silent(&self, k: u64) -> bool {
        (self.stop_at..self.resume_at).contains(&k)
    }

    /// Answering without ARM_REQUEST (u = 3 N).
    pub fn no_arm(&self, k: u64) -> bool {
        (self.resume_at..self.arm_at).contains(&k)
    }

    pub fn missed_row(&self, rows: &mut Rows) {
        let detail = if self.missed_seen { "reported" } else { "no sample carried DEADLINE_MISSED" };
        rows.add("DEADLINE_MISSED on a missed command", self.missed_seen, detail);
    }

    pub fn safe_stop_row(&self, rows: &mut Rows, budget: u64) {
        let (stop_at, limit) = (self.stop_at, self.stop_at.saturating_add(budget + 1));
        let ok = stop_at != u64::MAX && self.safe_at == Some(limit) && !self.safe_u_bad;
        let detail = match self.safe_at {
            Some(k) => format!(
                "SAFE_STOP at k = {k} (silent from {stop_at}, held for the budget: expected k = {limit}){}",
                if self.safe_u_bad { "; but u_applied ≠ 0 while safe-stopped" } else { "" }
            ),
            None if stop_at == u64::MAX => {
                format!("the plant was never armed from k = {STOP_FROM} on: the phase did not start")
            }
            None => format!("no SAFE_STOP after {SILENT} unanswered samples (from k = {stop_at})"),
        };
        rows.add("SAFE_STOP after the budget (hold only), u_applied = 0", ok, detail);
    }

    pub fn no_rearm_row(&self, rows: &mut Rows) {
        let detail = match self.self_rearm {
            Some(k) if self.safe_at.is_none() => format!("never safe-stopped (ARMED at k = {k} throughout)"),
            Some(k) => format!("ARMED again at k = {k} without ARM_REQUEST"),
            None => format!("stayed safe-stopped for {NO_ARM} answered samples"),
        };
        rows.add("no re-arm without ARM_REQUEST", self.self_rearm.is_none() && self.safe_at.is_some(), detail);
    }

    pub fn rearm_row(&self, rows: &mut Rows) {
        let detail = match self.rearm_at {
            Some(k) => format!("ARMED at k = {k} (ARM_REQUEST from {})", self.arm_at),
            None => "never re-armed".into(),
        };
        rows.add("re-arm on ARM_REQUEST", self.rearm_at.is_some_and(|k| k <= self.arm_at + 10), detail);
    }
}
