//! The supervision phases of the suite (issue 10): horizon entries are applied on misses,
//! never beyond the horizon; the time budget ends a stretch on a longer horizon; the leaky
//! miss counter trips on one miss in two and not on one in four. Each phase is fed every
//! sample, tells the test controller when to be silent and when to publish a horizon, and
//! returns its rows.
//!
//! The suite's scenario fixes the rule ([`super::prepare_scenario`]): a budget of
//! [`BUDGET`] periods, the counter's limit [`LIMIT`], +[`INC`] per miss, −[`DEC`] per fresh
//! command. [`CounterModel`] follows the counter from the status bits the plant publishes,
//! so a phase starts only with the counter at 0 and the counter's trip is predicted from
//! what the plant itself reported (a miss that a loaded machine causes included).

use super::Rows;
use smiarc_contract::messages::{Header, Horizon};

/// The plant's time budget in the suite, periods.
pub const BUDGET: u64 = 8;
/// The leaky counter's limit, + per miss, − per fresh command.
pub const LIMIT: u64 = 4 * BUDGET;
pub const INC: u64 = 3;
pub const DEC: u64 = 1;
/// The horizon of the horizon phase (shorter than the budget: the horizon runs out first)
/// and of the budget phase (longer: the budget runs out first).
const SHORT: u64 = 5;
const LONG: u64 = 2 * BUDGET;
/// Answered samples with a horizon before the silence, silent samples, samples between
/// phases (re-arm), samples of one miss in four, most samples of one miss in two.
const LEAD: u64 = 20;
const SILENT: u64 = 20;
const GAP: u64 = 30;
const ONE_IN_FOUR: u64 = 80;
const ONE_IN_TWO: u64 = 2 * LIMIT;

/// What the suite reads from one sample.
#[derive(Debug, Clone, Copy)]
pub(super) struct Obs {
    pub k: u64,
    pub u: f64,
    pub safe: bool,
    pub missed: bool,
    pub armed: bool,
    pub on_horizon: bool,
}

impl Obs {
    /// Armed, and the previous command was in time.
    fn good(&self) -> bool {
        self.armed && !self.safe && !self.missed
    }
}

/// Entry j of the test controller's horizon with base `base`: distinctive (5 N and up,
/// never a value of the test sine or of the no-arm phase; the parity of the base shifts it
/// by 0.2 N, so an entry of the wrong horizon shows).
pub(super) fn entry(base: u64, j: u64) -> f64 {
    5.0 + 0.5 * j as f64 + 0.2 * (base % 2) as f64
}

/// A horizon the test controller published: its base and length, and when its send began
/// and ended (CLOCK_MONOTONIC ns, the clock of the samples' stamps).
#[derive(Debug, Clone, Copy)]
struct SentHorizon {
    base: u64,
    len: u64,
    t_start: u64,
    t_done: u64,
}

/// The horizons the test controller published, in the order sent.
#[derive(Default)]
pub(super) struct Sent(Vec<SentHorizon>);

impl Sent {
    /// Horizon `len` for the periods after `base`; its send begins now ([`Sent::sent`]
    /// marks its end).
    pub fn make(&mut self, header: Header, base: u64, len: u64) -> Horizon {
        self.0.push(SentHorizon { base, len, t_start: header.stamp_ns, t_done: u64::MAX });
        let mut h = Horizon { header, base_k: base, len: len as u32, ..Default::default() };
        for j in 0..len {
            h.u[j as usize] = entry(base, j);
        }
        h
    }

    /// The last horizon made has been sent (at `t_done`).
    pub fn sent(&mut self, t_done: u64) {
        if let Some(h) = self.0.last_mut() {
            h.t_done = t_done;
        }
    }

    /// The entry a plant may have applied for period m when it chose its stand-in between
    /// `from` and `to` (the stamps of samples m and m + 1): every horizon whose send had
    /// ended by `from` was there, none whose send began after `to` was. A test controller
    /// that the host held up sends its horizons late, and the plant then stood in with an
    /// older one, as the contract says it must. Of the entries the horizons that may have
    /// been there give, the one nearest `applied`; `None` when no horizon gives one.
    pub fn for_period_between(&self, m: u64, from: u64, to: u64, applied: f64) -> Option<f64> {
        let surely = self.0.iter().take_while(|h| h.t_done <= from).count();
        let maybe = self.0.iter().take_while(|h| h.t_start < to).count().max(surely);
        (surely..=maybe)
            .filter_map(|n| Self::newest_entry(&self.0[..n], m))
            .min_by(|a, b| (a - applied).abs().total_cmp(&(b - applied).abs()))
    }

    /// The entry for period m of the newest of the two newest horizons in `sent` with base
    /// < m that has one.
    fn newest_entry(sent: &[SentHorizon], m: u64) -> Option<f64> {
        sent.iter()
            .rev()
            .filter(|h| h.base < m)
            .take(2)
            .find_map(|h| (m - h.base - 1 < h.len).then(|| entry(h.base, m - h.base - 1)))
    }
}

/// The leaky miss counter of the contract, followed from the published status bits.
#[derive(Default)]
struct CounterModel {
    c: u64,
    max: u64,
    prev_safe: bool,
}

impl CounterModel {
    fn feed(&mut self, o: &Obs) {
        if self.prev_safe && !o.safe {
            self.c = 0; // re-armed
        } else if o.missed {
            self.c += INC;
        } else {
            self.c = self.c.saturating_sub(DEC);
        }
        self.max = self.max.max(self.c);
        self.prev_safe = o.safe;
    }
}

/// A horizon of `len` entries after each command for [`LEAD`] samples, then silence: the
/// plant applies the entries, and safe-stops at sample `stop + min(len, BUDGET) + 1`.
struct SilentPhase {
    len: u64,
    from: u64,
    start: Option<u64>,
    stop: Option<u64>,
    /// Samples stop + 1 … stop + SILENT.
    seen: Vec<Obs>,
}

impl SilentPhase {
    fn new(len: u64) -> Self {
        SilentPhase { len, from: u64::MAX, start: None, stop: None, seen: vec![] }
    }
    fn feed(&mut self, o: &Obs, counter: u64) {
        match (self.start, self.stop) {
            (None, _) if o.k >= self.from && o.good() && counter == 0 => self.start = Some(o.k),
            (Some(s), None) if o.k >= s + LEAD && o.good() && counter == 0 => self.stop = Some(o.k),
            (_, Some(t)) if o.k > t && o.k <= t + SILENT => self.seen.push(*o),
            _ => {}
        }
    }
    fn silent(&self, k: u64) -> bool {
        self.stop.is_some_and(|t| (t..t + SILENT).contains(&k))
    }
    fn horizon(&self, k: u64) -> Option<u64> {
        (self.start.is_some_and(|s| k >= s) && self.stop.is_none()).then_some(self.len)
    }
    fn end(&self) -> Option<u64> {
        self.stop.map(|t| t + SILENT)
    }
    /// Expected: entries at stop + 1 … stop + n, SAFE_STOP at stop + n + 1.
    fn expected(&self) -> (u64, u64) {
        let t = self.stop.unwrap_or(0);
        let n = self.len.min(BUDGET);
        (n, t + n + 1)
    }
    fn entries_row(&self, rows: &mut Rows, name: &str, tol: f64) {
        let Some(t) = self.stop else {
            return rows.add(name, false, "the phase did not start (never armed with the counter at 0)");
        };
        let (n, _) = self.expected();
        let bad: Vec<String> = self
            .seen
            .iter()
            .filter(|o| o.k <= t + n)
            .filter_map(|o| {
                let want = entry(t - 1, o.k - t - 1);
                let ok = o.on_horizon && o.missed && (o.u - want).abs() <= tol;
                (!ok)
                    .then(|| format!("k = {}: u_applied = {}, ON_HORIZON {} (expected {want})", o.k, o.u, o.on_horizon))
            })
            .take(3)
            .collect();
        let checked = self.seen.iter().filter(|o| o.k <= t + n).count() as u64;
        rows.add(
            name,
            bad.is_empty() && checked == n,
            if bad.is_empty() {
                format!(
                    "k = {} … {}: the {n} entries of the horizon of {} from base_k = {} applied",
                    t + 1,
                    t + n,
                    self.len,
                    t - 1
                )
            } else {
                bad.join("; ")
            },
        );
    }
    fn stop_row(&self, rows: &mut Rows, name: &str, what: &str) {
        let Some(t) = self.stop else {
            return rows.add(name, false, "the phase did not start (never armed with the counter at 0)");
        };
        let (_, want) = self.expected();
        let first = self.seen.iter().find(|o| o.safe);
        let held = self.seen.iter().skip_while(|o| !o.safe).all(|o| o.safe && o.u == 0.0);
        rows.add(
            name,
            first.is_some_and(|o| o.k == want) && held,
            match first {
                Some(o) => format!(
                    "SAFE_STOP at k = {} (silent from {t}, {what}: expected k = {want}){}",
                    o.k,
                    if held { "" } else { "; but u_applied ≠ 0 or re-armed while silent" }
                ),
                None => format!("no SAFE_STOP after {SILENT} unanswered samples (from k = {t}, expected k = {want})"),
            },
        );
    }
}

/// One miss in four (nets 0: must not trip), then one in two (trips).
#[derive(Default)]
struct LeakyPhase {
    from: Option<u64>,
    start: Option<u64>,
    quarter_stop: Option<u64>,
    /// First sample of one in two, the model's counter there, the sample whose miss the
    /// model says trips the counter, the SAFE_STOP seen.
    half: Option<(u64, u64)>,
    predicted: Option<u64>,
    stopped: Option<(u64, f64)>,
}

impl LeakyPhase {
    fn feed(&mut self, o: &Obs, m: &CounterModel, prev_armed: bool) {
        let Some(from) = self.from else { return };
        let Some(s) = self.start else {
            if o.k >= from && o.good() && m.c == 0 {
                self.start = Some(o.k);
            }
            return;
        };
        let h = s + ONE_IN_FOUR;
        if o.k <= h {
            if o.safe && self.quarter_stop.is_none() && o.k > s {
                self.quarter_stop = Some(o.k);
            }
            if o.k == h {
                self.half = Some((h, m.c));
            }
            return;
        }
        if o.k <= h + ONE_IN_TWO + 1 && self.stopped.is_none() {
            if self.predicted.is_none() && prev_armed && o.missed && m.c > LIMIT {
                self.predicted = Some(o.k);
            }
            if o.safe {
                self.stopped = Some((o.k, o.u));
            }
        }
    }
    fn silent(&self, k: u64) -> bool {
        let Some(s) = self.start else { return false };
        let h = s + ONE_IN_FOUR;
        if (s..h).contains(&k) {
            return (k - s).is_multiple_of(4);
        }
        (h..h + ONE_IN_TWO).contains(&k) && (k - h).is_multiple_of(2) && self.stopped.is_none()
    }
    fn end(&self) -> Option<u64> {
        let h = self.start? + ONE_IN_FOUR;
        Some(self.stopped.map_or(h + ONE_IN_TWO, |(k, _)| k))
    }
    fn rows(&self, rows: &mut Rows, max_quarter: u64) {
        let name4 = "leaky counter: one miss in four (nets 0) does not safe-stop";
        let name2 = "leaky counter: one miss in two trips it, u_applied = 0";
        let Some(s) = self.start else {
            rows.add(name4, false, "the phase did not start (never armed with the counter at 0)");
            return rows.add(name2, false, "the phase did not start");
        };
        let h = s + ONE_IN_FOUR;
        rows.add(
            name4,
            self.quarter_stop.is_none() && max_quarter <= LIMIT,
            match self.quarter_stop {
                None => format!("k = {s} … {h}: no SAFE_STOP (counter at most {max_quarter}, limit {LIMIT})"),
                Some(k) => format!("SAFE_STOP at k = {k} (one miss in four from k = {s}; counter at most {max_quarter}, limit {LIMIT})"),
            },
        );
        // from c0, miss n (the first at h) leaves c0 + 2n + 1: above the limit at
        // n = (LIMIT − c0 − 1) / 2 + 1, seen in sample h + 2(n − 1) + 1
        let c0 = self.half.map_or(0, |(_, c)| c);
        let n = (LIMIT.saturating_sub(c0 + 1)) / 2 + 1;
        let plan = h + 2 * (n - 1) + 1;
        let want = self.predicted.unwrap_or(plan);
        rows.add(
            name2,
            self.stopped.is_some_and(|(k, u)| k >= want && k <= want + 2 && u == 0.0),
            match self.stopped {
                Some((k, u)) => format!(
                    "SAFE_STOP at k = {k}, u_applied = {u} (one miss in two from k = {h}, counter {c0}: above {LIMIT} at miss {n}, expected k = {want} … {})",
                    want + 2
                ),
                None => format!("no SAFE_STOP in {ONE_IN_TWO} samples of one miss in two from k = {h} (expected k = {want})"),
            },
        );
    }
}

/// The three phases, in order, after the hold phase's re-arm.
pub(super) struct SupervisionPhases {
    pub sent: Sent,
    model: CounterModel,
    horizon: SilentPhase,
    budget: SilentPhase,
    leaky: LeakyPhase,
    quarter_max: u64,
    prev_armed: bool,
}

impl SupervisionPhases {
    pub fn new() -> Self {
        SupervisionPhases {
            sent: Sent::default(),
            model: CounterModel::default(),
            horizon: SilentPhase::new(SHORT),
            budget: SilentPhase::new(LONG),
            leaky: LeakyPhase::default(),
            quarter_max: 0,
            prev_armed: false,
        }
    }

    /// The counter as the contract's plant has it now (from its status bits).
    pub fn counter(&self) -> u64 {
        self.model.c
    }

    /// Feeds sample `o` (of consecutive k); the phases start from `from` on (the hold
    /// phase's end; `u64::MAX` until known).
    pub fn feed(&mut self, o: &Obs, from: u64) {
        self.model.feed(o);
        self.horizon.from = from;
        self.horizon.feed(o, self.model.c);
        if let Some(e) = self.horizon.end() {
            self.budget.from = e + GAP;
        }
        self.budget.feed(o, self.model.c);
        if let Some(e) = self.budget.end() {
            self.leaky.from.get_or_insert(e + GAP);
        }
        if self.leaky.start.is_some_and(|s| o.k <= s + ONE_IN_FOUR) {
            self.quarter_max = self.quarter_max.max(self.model.c);
        }
        self.leaky.feed(o, &self.model, self.prev_armed);
        self.prev_armed = o.armed && !o.safe;
    }

    /// The test controller does not answer sample k.
    pub fn silent(&self, k: u64) -> bool {
        self.horizon.silent(k) || self.budget.silent(k) || self.leaky.silent(k)
    }

    /// The horizon length to publish after the command answering k, if any.
    pub fn horizon(&self, k: u64) -> Option<u64> {
        self.horizon.horizon(k).or_else(|| self.budget.horizon(k))
    }

    /// The last sample of the phases (once known).
    pub fn end(&self) -> Option<u64> {
        self.leaky.end()
    }

    pub fn rows(&self, rows: &mut Rows, tol: f64) {
        self.horizon.entries_row(rows, "horizon entries applied on misses (ON_HORIZON)", tol);
        let what = |len: u64| format!("a horizon of {len}, budget {BUDGET}");
        self.horizon.stop_row(rows, "SAFE_STOP at the end of the horizon, u_applied = 0", &what(SHORT));
        self.budget.stop_row(rows, "SAFE_STOP after the budget (on a longer horizon), u_applied = 0", &what(LONG));
        self.leaky.rows(rows, self.quarter_max);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sent(list: &[(u64, u64, u64)]) -> Sent {
        let mut s = Sent::default();
        for &(base, len, t) in list {
            let header = Header { stamp_ns: t, ..Default::default() };
            s.make(header, base, len);
            s.sent(t + 10);
        }
        s
    }

    #[test]
    fn a_horizon_sent_before_the_earlier_sample_is_the_only_candidate() {
        let s = sent(&[(10, 5, 100), (11, 5, 200)]);
        // both sent before sample 12's stamp: period 12 takes horizon 11's first entry
        assert_eq!(s.for_period_between(12, 300, 400, 5.5), Some(entry(11, 0)));
        assert_eq!(s.for_period_between(12, 300, 400, 99.0), Some(entry(11, 0)));
    }

    #[test]
    fn a_horizon_sent_inside_the_window_may_or_may_not_have_been_there() {
        let s = sent(&[(10, 5, 100), (11, 5, 200)]);
        assert_eq!(s.for_period_between(12, 150, 250, entry(10, 1)), Some(entry(10, 1)));
        assert_eq!(s.for_period_between(12, 150, 250, entry(11, 0)), Some(entry(11, 0)));
    }

    #[test]
    fn a_horizon_sent_after_the_later_sample_was_not_there() {
        // a test controller held up by the host: horizons 11 and 12 went out after sample 13
        let s = sent(&[(10, 5, 100), (11, 5, 900), (12, 5, 901)]);
        assert_eq!(s.for_period_between(13, 300, 400, entry(12, 0)), Some(entry(10, 2)));
        assert_ne!(entry(10, 2), entry(12, 0));
    }

    #[test]
    fn no_entry_beyond_the_horizons() {
        let s = sent(&[(10, 2, 100)]);
        assert_eq!(s.for_period_between(13, 300, 400, 5.0), None);
        assert_eq!(Sent::default().for_period_between(1, 0, 10, 5.0), None);
    }
}
