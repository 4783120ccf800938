//! The plant side of the contract (docs/plant-contract.md), shared by every plant-side
//! process (plant-sim, drive-bridge): how the command answering a sample is taken, and
//! the deadline / safe-stop / re-arm rule. One implementation, so a simulator and a drive
//! bridge cannot drift apart.

use crate::clock::{nap, now_ns};
use crate::ports::{recv, Sub};
use serde::Serialize;
use smiarc_contract::messages::{command_status, sample_status, Command};
use smiarc_contract::validate::{check_command, Limits, Reject, RejectCounts, SeqCheck};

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
    spin_ns: u64,
    nap_ns: u64,
}

impl CommandIntake {
    /// While waiting, busy-poll for `spin_ns` after the sample's publication, then nap
    /// `nap_ns` between polls where the deadline leaves room (0 = never nap).
    pub fn new(run_id: u64, lim: Limits, spin_ns: u64, nap_ns: u64) -> Self {
        CommandIntake { check: SeqCheck::new(run_id), lim, rejects: RejectCounts::default(), late: 0, spin_ns, nap_ns }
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

/// Counters of the safe-stop rule (part of each plant-side report).
#[derive(Debug, Clone, Default, Serialize, PartialEq, Eq)]
pub struct SafeStopCounters {
    pub deadline_misses: u64,
    pub max_consecutive_misses: u64,
    pub safe_stops: u64,
    /// Missed periods (from the first of the streak) until u = 0 was applied, per safe
    /// stop (0: a fault stopped it at once).
    pub periods_to_safe_stop: Vec<u64>,
    pub rearms: u64,
    pub periods_in_safe_stop: u64,
}

/// The deadline and safe-stop rule: a missed command holds the last one; `max_misses`
/// consecutive misses apply u = 0 until a command with ARM_REQUEST re-arms the plant.
#[derive(Debug, Clone)]
pub struct SafeStopRule {
    max_misses: u64,
    armed: bool,
    consecutive: u64,
    missed_last: bool,
    u_cmd: f64,
    /// Disables the safe stop: a deliberately broken plant for the conformance suite's
    /// own test. Never for a real plant.
    pub never_safe_stop: bool,
    pub counters: SafeStopCounters,
}

impl SafeStopRule {
    /// Armed at start (START arms the plant).
    pub fn new(max_misses: u32) -> Self {
        SafeStopRule {
            max_misses: max_misses as u64,
            armed: true,
            consecutive: 0,
            missed_last: false,
            u_cmd: 0.0,
            never_safe_stop: false,
            counters: SafeStopCounters::default(),
        }
    }

    pub fn armed(&self) -> bool {
        self.armed
    }

    /// `ARMED` or `SAFE_STOP`, and `DEADLINE_MISSED` if the last command was missed.
    pub fn status_bits(&self) -> u32 {
        let mut s = if self.armed { sample_status::ARMED } else { sample_status::SAFE_STOP };
        if self.missed_last {
            s |= sample_status::DEADLINE_MISSED;
        }
        s
    }

    /// A command arrived in time. Returns whether it asks a safe-stopped plant to re-arm.
    pub fn on_command(&mut self, c: &Command) -> bool {
        self.consecutive = 0;
        self.missed_last = false;
        self.u_cmd = c.u;
        !self.armed && c.status & command_status::ARM_REQUEST != 0
    }

    /// The command missed its deadline.
    pub fn on_miss(&mut self) {
        let c = &mut self.counters;
        c.deadline_misses += 1;
        self.consecutive += 1;
        self.missed_last = true;
        c.max_consecutive_misses = c.max_consecutive_misses.max(self.consecutive);
        if self.armed && self.consecutive >= self.max_misses && !self.never_safe_stop {
            self.armed = false;
            c.safe_stops += 1;
            c.periods_to_safe_stop.push(self.consecutive);
        }
    }

    /// A safe stop for another reason (e.g. a drive fault): at once.
    pub fn force_safe_stop(&mut self) {
        if self.armed {
            self.armed = false;
            self.counters.safe_stops += 1;
            self.counters.periods_to_safe_stop.push(0);
        }
    }

    /// Re-arms (after the handshake).
    pub fn rearm(&mut self) {
        if !self.armed {
            self.armed = true;
            self.counters.rearms += 1;
        }
    }

    /// The input to apply over the next period: the last valid command, or 0 when
    /// safe-stopped.
    pub fn input(&mut self) -> f64 {
        if self.armed {
            self.u_cmd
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

    #[test]
    fn three_misses_give_u_zero_until_an_arm_request() {
        let mut r = SafeStopRule::new(3);
        r.on_command(&cmd(5.0, 0));
        assert_eq!(r.input(), 5.0);
        r.on_miss();
        r.on_miss();
        assert_eq!(r.input(), 5.0, "held while fewer than 3 misses");
        assert_ne!(r.status_bits() & sample_status::DEADLINE_MISSED, 0);
        r.on_miss();
        assert!(!r.armed());
        assert_eq!(r.input(), 0.0);
        assert_eq!(r.counters.periods_to_safe_stop, vec![3]);
        assert!(!r.on_command(&cmd(7.0, 0)), "no re-arm without ARM_REQUEST");
        assert_eq!(r.input(), 0.0);
        assert!(r.on_command(&cmd(7.0, command_status::ARM_REQUEST)));
        r.rearm();
        assert_eq!(r.input(), 7.0);
        assert_eq!(r.counters.rearms, 1);
        assert_eq!(r.counters.periods_in_safe_stop, 2);
    }

    #[test]
    fn forced_safe_stop_is_immediate() {
        let mut r = SafeStopRule::new(3);
        r.force_safe_stop();
        assert_eq!(r.counters.periods_to_safe_stop, vec![0]);
        assert_eq!(r.status_bits() & sample_status::SAFE_STOP, sample_status::SAFE_STOP);
    }
}
