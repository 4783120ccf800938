//! The plant side of the contract (docs/plant-contract.md), shared by every plant-side
//! process (plant-sim, drive-bridge, the conformance suite's broken plant): how the
//! command answering a sample is taken, and the deadline / safe-stop / re-arm rule; the
//! plant side's arguments and report ([`PlantSideArgs`], [`PlantReport`]) and its part of
//! the role runtime ([`PlantSide`]: publish sample k, take its command or its stand-in).
//! One implementation, so a simulator and a drive bridge cannot drift apart.

use crate::clock::{nap, now_ns};
use crate::ports::{recv, Sub};
use serde::{Deserialize, Serialize};
use smiarc_contract::messages::{command_status, sample_status, Command, Horizon, MAX_HORIZON};
use smiarc_contract::validate::{check_command, check_horizon, Limits, Reject, RejectCounts, SeqCheck};

mod args;
mod fault;
mod runtime;
pub use args::{PlantReport, PlantSideArgs};
pub use fault::{cia402_error_text, travel_text, FaultKind, PlantFault, TRAVEL_ERROR_CODE};
pub use runtime::{Answer, PlantSide};

/// A nap is only taken when the deadline is further away than this (waking a halted
/// virtual CPU can take tens of µs; a nap must not make the plant miss its own schedule).
pub const NAP_MARGIN_NS: u64 = 150_000;

/// Takes the commands of one plant: validation, and which sample they answer.
pub struct CommandIntake {
    check: SeqCheck,
    lim: Limits,
    /// Rejected commands by reason.
    pub rejects: RejectCounts,
    /// Valid commands that answered an earlier sample (too late to be applied).
    pub late: u64,
    /// Rejected horizons by reason.
    pub horizon_rejects: RejectCounts,
    horizon_check: SeqCheck,
    spin_ns: u64,
    nap_ns: u64,
}

impl CommandIntake {
    /// While waiting, busy-poll for `spin_ns` after the sample's publication, then nap
    /// `nap_ns` between polls where the deadline leaves room (0 = never nap).
    pub fn new(run_id: u64, lim: Limits, spin_ns: u64, nap_ns: u64) -> Self {
        CommandIntake {
            check: SeqCheck::new(run_id),
            lim,
            rejects: RejectCounts::default(),
            late: 0,
            horizon_rejects: RejectCounts::default(),
            horizon_check: SeqCheck::new(run_id),
            spin_ns,
            nap_ns,
        }
    }

    /// Takes every horizon that arrived (validated, read in place: nothing is copied but
    /// the used entries) into `rule`. Off the critical path: after the period's input was
    /// applied, and on a miss.
    pub fn take_horizons(&mut self, sub: &Sub<Horizon>, rule: &mut SafeStopRule) {
        loop {
            match sub.receive() {
                Ok(Some(smp)) => {
                    let h = smp.payload();
                    match check_horizon(h, &self.horizon_check, &self.lim) {
                        Ok(()) => {
                            self.horizon_check.accept(&h.header);
                            rule.take_horizon(h);
                        }
                        Err(r) => self.horizon_rejects.add(r),
                    }
                }
                Ok(None) => return,
                Err(_) => {
                    self.horizon_rejects.add(Reject::BadShape);
                    return;
                }
            }
        }
    }

    /// Rejected commands and horizons.
    pub fn rejected_total(&self) -> u64 {
        self.rejects.total() + self.horizon_rejects.total()
    }

    /// Rejected commands and horizons by reason.
    pub fn rejected_by_reason(&self) -> std::collections::BTreeMap<String, u64> {
        crate::shell::by_reason(&[&self.rejects, &self.horizon_rejects])
    }

    /// Waits for the valid command answering sample `k` (published at `t_pub`) until `due`
    /// (CLOCK_MONOTONIC ns). Rejected commands are counted, late ones
    /// (answering an earlier sample) counted and ignored, future ones rejected. `stop` is
    /// polled while waiting; it returns true to give up.
    pub fn wait_for(
        &mut self,
        sub: &Sub<Command>,
        k: u64,
        t_pub: u64,
        due: u64,
        mut stop: impl FnMut() -> bool,
    ) -> Option<Command> {
        loop {
            match recv(sub) {
                Ok(Some(c)) => {
                    if let Err(r) = check_command(&c, &self.check, &self.lim) {
                        self.rejects.add(r);
                        continue;
                    }
                    if c.sample_k < k {
                        self.check.accept(&c.header);
                        self.late += 1;
                        continue;
                    }
                    if c.sample_k > k {
                        self.rejects.add(Reject::BadShape);
                        continue;
                    }
                    self.check.accept(&c.header);
                    return Some(c);
                }
                Ok(None) => {}
                Err(_) => self.rejects.add(Reject::BadShape),
            }
            let now = now_ns();
            if now >= due || stop() {
                return None;
            }
            if self.nap_ns > 0 && now > t_pub + self.spin_ns && due.saturating_sub(now) > NAP_MARGIN_NS {
                nap(self.nap_ns);
            }
        }
    }
}

/// Counters of the supervision rule (part of each plant-side report).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct SafeStopCounters {
    pub deadline_misses: u64,
    /// The longest run of consecutive misses (= the longest open-loop stretch, periods).
    pub max_consecutive_misses: u64,
    pub safe_stops: u64,
    /// Missed periods (from the first of the streak) until u = 0 was applied, per safe
    /// stop (0: a fault stopped it at once).
    pub periods_to_safe_stop: Vec<u64>,
    pub rearms: u64,
    pub periods_in_safe_stop: u64,
    /// Missed periods that applied a horizon entry.
    pub periods_on_horizon: u64,
    /// Missed periods that held the last command (no horizon).
    pub periods_held: u64,
    /// The longest run of stand-in periods (horizon entries or the held command) while
    /// armed: the longest open-loop stretch, periods (never more than the budget).
    pub longest_open_loop: u64,
    /// Safe stops because the horizon had no entry for the period.
    pub horizon_exhaustions: u64,
    /// Safe stops because the open-loop stretch exceeded the time budget.
    pub budget_exhaustions: u64,
    /// Safe stops because the leaky miss counter exceeded its limit.
    pub counter_trips: u64,
    /// The highest value the leaky miss counter reached.
    pub miss_counter_max: u64,
    /// Horizons received (valid) and rejected.
    pub horizons_received: u64,
    /// Safe stops forced at once by a fault of the plant side (a drive, encoder or device
    /// fault: `PlantReport::faults` says which), not by the supervision.
    #[serde(default)]
    pub fault_stops: u64,
}

/// The supervision parameters in periods (from the scenario's `[supervision]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SupervisionRule {
    /// Longest open-loop stretch (periods since the last fresh command).
    pub budget_periods: u64,
    /// Leaky miss counter: + `increment` per miss, − `decrement` per fresh command; a
    /// value above `limit` is a safe stop.
    pub limit: u64,
    pub increment: u64,
    pub decrement: u64,
}

impl SupervisionRule {
    pub fn from_scenario(sc: &smiarc_contract::Scenario) -> Self {
        let h = sc.rates.control_period_s;
        let sv = &sc.supervision;
        SupervisionRule {
            budget_periods: sv.budget_periods(h),
            limit: sv.limit(h),
            increment: sv.miss_increment,
            decrement: sv.miss_decrement,
        }
    }
}

/// Why the supervision safe-stopped the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopCause {
    Budget,
    Horizon,
    Counter,
}

/// A valid horizon: inputs for periods `base_k + 1 …`.
#[derive(Debug, Clone)]
struct HorizonBuf {
    base_k: u64,
    len: usize,
    u: [f64; MAX_HORIZON],
}

impl HorizonBuf {
    const EMPTY: HorizonBuf = HorizonBuf { base_k: 0, len: 0, u: [0.0; MAX_HORIZON] };

    /// The entry for period k, if this horizon has one.
    fn entry(&self, k: u64) -> Option<f64> {
        let j = k.checked_sub(self.base_k + 1)? as usize;
        (j < self.len).then(|| self.u[j])
    }
}

/// The plant side's supervision of the command stream, as a drive's (docs/plant-contract.md):
///
/// * a fresh command is applied over the next period;
/// * a missed period m applies the entry for m of the newest horizon (`base_k < m`); where
///   there is no horizon at all, the last command is held; no entry beyond a horizon is
///   ever applied: a horizon without an entry for m is exhausted;
/// * a time budget: more than `budget_periods` consecutive misses;
/// * a leaky miss counter: + increment per miss, − decrement per fresh command, above
///   `limit`;
///
/// and when the horizon, the budget or the counter runs out: the safe stop, u = 0 until a
/// command with ARM_REQUEST re-arms the plant (which clears the counter and the horizon).
#[derive(Debug, Clone)]
pub struct SafeStopRule {
    rule: SupervisionRule,
    armed: bool,
    consecutive: u64,
    missed_last: bool,
    on_horizon_last: bool,
    u_next: f64,
    u_cmd: f64,
    counter: u64,
    /// The two newest horizons (`newest` indexes them): a command that came late, after
    /// its period's stand-in was chosen, is followed by a horizon whose first entry is for
    /// the period after it; the period itself takes its entry from the horizon before.
    horizons: [HorizonBuf; 2],
    newest: usize,
    /// Horizons with a base below this are stale (from before the last safe stop).
    min_base: u64,
    pub counters: SafeStopCounters,
}

impl SafeStopRule {
    /// Armed at start (START arms the plant).
    pub fn new(rule: SupervisionRule) -> Self {
        SafeStopRule {
            rule,
            armed: true,
            consecutive: 0,
            missed_last: false,
            on_horizon_last: false,
            u_next: 0.0,
            u_cmd: 0.0,
            counter: 0,
            horizons: [HorizonBuf::EMPTY, HorizonBuf::EMPTY],
            newest: 0,
            min_base: 0,
            counters: SafeStopCounters::default(),
        }
    }

    pub fn armed(&self) -> bool {
        self.armed
    }

    /// The leaky miss counter now.
    pub fn miss_counter(&self) -> u64 {
        self.counter
    }

    /// `ARMED` or `SAFE_STOP`; `DEADLINE_MISSED` if the last command was missed and
    /// `ON_HORIZON` if a horizon entry stood in for it.
    pub fn status_bits(&self) -> u32 {
        let mut s = if self.armed { sample_status::ARMED } else { sample_status::SAFE_STOP };
        if self.missed_last {
            s |= sample_status::DEADLINE_MISSED;
        }
        if self.on_horizon_last {
            s |= sample_status::ON_HORIZON;
        }
        s
    }

    /// Takes a valid horizon (validated by [`CommandIntake::take_horizons`]); an older
    /// one than held, or one from before the last safe stop, is ignored.
    pub fn take_horizon(&mut self, h: &Horizon) {
        let cur = &self.horizons[self.newest];
        if h.base_k < self.min_base || (cur.len > 0 && h.base_k <= cur.base_k) {
            return;
        }
        let len = (h.len as usize).min(MAX_HORIZON);
        self.newest ^= 1;
        let b = &mut self.horizons[self.newest];
        b.base_k = h.base_k;
        b.len = len;
        b.u[..len].copy_from_slice(&h.u[..len]);
        self.counters.horizons_received += 1;
    }

    /// A command arrived in time. Returns whether it asks a safe-stopped plant to re-arm.
    pub fn on_command(&mut self, c: &Command) -> bool {
        self.consecutive = 0;
        self.missed_last = false;
        self.on_horizon_last = false;
        self.counter = self.counter.saturating_sub(self.rule.decrement);
        self.u_cmd = c.u;
        self.u_next = c.u;
        !self.armed && c.status & command_status::ARM_REQUEST != 0
    }

    /// The command answering sample `k` missed its deadline.
    pub fn on_miss(&mut self, k: u64) {
        let c = &mut self.counters;
        c.deadline_misses += 1;
        self.consecutive += 1;
        self.missed_last = true;
        self.on_horizon_last = false;
        c.max_consecutive_misses = c.max_consecutive_misses.max(self.consecutive);
        self.counter += self.rule.increment;
        c.miss_counter_max = c.miss_counter_max.max(self.counter);
        if !self.armed {
            return;
        }
        let cause = if self.consecutive > self.rule.budget_periods {
            Some(StopCause::Budget)
        } else if self.counter > self.rule.limit {
            Some(StopCause::Counter)
        } else {
            self.stand_in(k)
        };
        if let Some(cause) = cause {
            self.stop(cause, k);
        }
    }

    /// The input for period k without its command: the horizon entry, or the held command
    /// where there is no horizon. `Some(Horizon)` when the horizon has no entry for k.
    fn stand_in(&mut self, k: u64) -> Option<StopCause> {
        let (a, b) = (&self.horizons[self.newest], &self.horizons[self.newest ^ 1]);
        let c = &mut self.counters;
        if a.len == 0 && b.len == 0 {
            self.u_next = self.u_cmd;
            c.periods_held += 1;
            c.longest_open_loop = c.longest_open_loop.max(self.consecutive);
            return None;
        }
        match a.entry(k).or_else(|| b.entry(k)) {
            None => Some(StopCause::Horizon),
            Some(u) => {
                self.u_next = u;
                self.on_horizon_last = true;
                c.periods_on_horizon += 1;
                c.longest_open_loop = c.longest_open_loop.max(self.consecutive);
                None
            }
        }
    }

    fn stop(&mut self, cause: StopCause, k: u64) {
        let c = &mut self.counters;
        match cause {
            StopCause::Budget => c.budget_exhaustions += 1,
            StopCause::Horizon => c.horizon_exhaustions += 1,
            StopCause::Counter => c.counter_trips += 1,
        }
        self.armed = false;
        self.on_horizon_last = false;
        c.safe_stops += 1;
        c.periods_to_safe_stop.push(self.consecutive);
        // what the controller predicted before the stop is not used after it
        self.clear_horizons();
        self.min_base = k;
    }

    /// A safe stop for another reason (e.g. a drive fault): at once.
    pub fn force_safe_stop(&mut self) {
        if self.armed {
            self.armed = false;
            self.counters.safe_stops += 1;
            self.counters.fault_stops += 1;
            self.counters.periods_to_safe_stop.push(0);
            self.clear_horizons();
        }
    }

    fn clear_horizons(&mut self) {
        for h in &mut self.horizons {
            h.len = 0;
        }
    }

    /// Re-arms (after the handshake): the counter and the open-loop stretch start afresh.
    pub fn rearm(&mut self) {
        if !self.armed {
            self.armed = true;
            self.counter = 0;
            self.consecutive = 0;
            self.counters.rearms += 1;
        }
    }

    /// The input to apply over the next period: the fresh command, its stand-in, or 0
    /// when safe-stopped.
    pub fn input(&mut self) -> f64 {
        if self.armed {
            self.u_next
        } else {
            self.counters.periods_in_safe_stop += 1;
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use smiarc_contract::messages::Header;

    fn cmd(u: f64, status: u32) -> Command {
        Command { header: Header::default(), sample_k: 0, u, status, _reserved: 0 }
    }

    fn rule(budget: u64, limit: u64) -> SafeStopRule {
        SafeStopRule::new(SupervisionRule { budget_periods: budget, limit, increment: 3, decrement: 1 })
    }

    fn horizon(base_k: u64, u: &[f64]) -> Horizon {
        let mut h = Horizon { base_k, len: u.len() as u32, ..Default::default() };
        h.u[..u.len()].copy_from_slice(u);
        h
    }

    #[test]
    fn without_a_horizon_a_miss_holds_until_the_budget() {
        let mut r = rule(3, 1000);
        r.on_command(&cmd(5.0, 0));
        assert_eq!(r.input(), 5.0);
        r.on_miss(1);
        r.on_miss(2);
        r.on_miss(3);
        assert_eq!(r.input(), 5.0, "held within the budget");
        assert_ne!(r.status_bits() & sample_status::DEADLINE_MISSED, 0);
        assert_eq!(r.status_bits() & sample_status::ON_HORIZON, 0);
        r.on_miss(4);
        assert!(!r.armed());
        assert_eq!(r.input(), 0.0);
        assert_eq!(r.counters.periods_to_safe_stop, vec![4]);
        assert_eq!(r.counters.budget_exhaustions, 1);
        assert_eq!(r.counters.periods_held, 3);
        assert!(!r.on_command(&cmd(7.0, 0)), "no re-arm without ARM_REQUEST");
        assert_eq!(r.input(), 0.0);
        assert!(r.on_command(&cmd(7.0, command_status::ARM_REQUEST)));
        r.rearm();
        assert_eq!(r.input(), 7.0);
        assert_eq!(r.counters.rearms, 1);
        assert_eq!(r.counters.periods_in_safe_stop, 2);
    }

    #[test]
    fn misses_apply_the_horizon_entry_of_their_period_and_nothing_beyond() {
        let mut r = rule(100, 1000);
        r.on_command(&cmd(1.0, 0)); // answers k = 10
        r.take_horizon(&horizon(10, &[2.0, 3.0, 4.0]));
        for (k, want) in [(11, 2.0), (12, 3.0), (13, 4.0)] {
            r.on_miss(k);
            assert_eq!(r.input(), want, "period {k}");
            assert_ne!(r.status_bits() & sample_status::ON_HORIZON, 0);
        }
        r.on_miss(14); // beyond the horizon: never held, never extrapolated
        assert!(!r.armed());
        assert_eq!(r.input(), 0.0);
        assert_eq!(r.counters.horizon_exhaustions, 1);
        assert_eq!(r.counters.periods_on_horizon, 3);
        assert_eq!(r.counters.longest_open_loop, 3);
        assert_eq!(r.counters.periods_to_safe_stop, vec![4]);
    }

    #[test]
    fn a_fresh_command_ends_the_stand_in_and_older_horizons_are_ignored() {
        let mut r = rule(100, 1000);
        r.take_horizon(&horizon(20, &[2.0, 3.0]));
        r.take_horizon(&horizon(19, &[9.0, 9.0])); // older: ignored
        r.on_miss(21);
        assert_eq!(r.input(), 2.0);
        r.on_command(&cmd(-1.0, 0));
        assert_eq!(r.input(), -1.0);
        assert_eq!(r.status_bits() & (sample_status::ON_HORIZON | sample_status::DEADLINE_MISSED), 0);
        // entries are counted from the horizon's base, not from the miss
        r.on_miss(22);
        assert_eq!(r.input(), 3.0);
    }

    #[test]
    fn a_late_command_and_its_horizon_leave_the_period_to_the_horizon_before() {
        let mut r = rule(100, 1000);
        r.on_command(&cmd(1.0, 0)); // answers k = 9
        r.take_horizon(&horizon(9, &[2.0, 3.0, 4.0]));
        // the command for k = 10 came after its deadline, and its horizon with it
        r.take_horizon(&horizon(10, &[6.0, 7.0]));
        r.on_miss(10);
        assert!(r.armed(), "not an exhausted horizon");
        assert_eq!(r.input(), 2.0, "period 10 from the horizon of k = 9");
        r.on_miss(11);
        assert_eq!(r.input(), 6.0, "period 11 from the newest");
    }

    #[test]
    fn the_leaky_counter_trips_on_a_sustained_miss_rate() {
        // one miss in two: +3 −1 per pair, limit 20 → trips in the 10th pair
        let mut r = rule(100, 20);
        let mut k = 0;
        while r.armed() && k < 100 {
            r.on_command(&cmd(1.0, 0));
            k += 1;
            r.on_miss(k);
            k += 1;
        }
        assert!(!r.armed());
        assert_eq!(r.counters.counter_trips, 1);
        assert_eq!(k, 20, "trips when the counter first exceeds 20 (3·n − (n−1) > 20 → n = 10)");
        // one miss in four nets zero: never trips
        let mut r = rule(100, 20);
        for k in 0..400 {
            if k % 4 == 0 {
                r.on_miss(k);
            } else {
                r.on_command(&cmd(1.0, 0));
            }
        }
        assert!(r.armed());
        assert!(r.miss_counter() <= 3);
    }

    #[test]
    fn a_stop_clears_the_horizon_and_a_rearm_clears_the_counter() {
        let mut r = rule(2, 1000);
        r.take_horizon(&horizon(0, &[1.0; 10]));
        r.on_miss(1);
        r.on_miss(2);
        r.on_miss(3); // budget of 2
        assert!(!r.armed());
        r.take_horizon(&horizon(2, &[5.0; 10])); // predicted before the stop: stale
        r.on_command(&cmd(0.5, command_status::ARM_REQUEST));
        r.rearm();
        assert_eq!(r.miss_counter(), 0);
        r.on_miss(4);
        assert_eq!(r.input(), 0.5, "no horizon after the stop: held");
    }

    #[test]
    fn forced_safe_stop_is_immediate() {
        let mut r = rule(3, 1000);
        r.force_safe_stop();
        assert_eq!(r.counters.periods_to_safe_stop, vec![0]);
        assert_eq!(r.status_bits() & sample_status::SAFE_STOP, sample_status::SAFE_STOP);
    }
}
