//! The suite's test controller: it answers the plant's samples over the real ports,
//! paced like the stack's controller, plays the fault phases (bad commands, silences,
//! horizons, ARM_REQUEST) and feeds every check with what each sample says.

use super::basic::{Echo, HoldPhase, Sequence};
use super::supervision::{Obs, SupervisionPhases};
use super::{u_test, ConformanceOptions, Stats, BAD_AT, END_AT, END_LIMIT};
use smiarc_contract::messages::{command_status, sample_status, Command, Header, Horizon, PlantSample};
use smiarc_contract::Scenario;
use smiarc_ipc::clock::{now_ns, seq_base, sleep_until};
use smiarc_ipc::ports::{recv, send, Pub, Sub};
use std::process::Child;

/// The ports the test controller uses.
pub(super) struct Link<'a> {
    pub samples: &'a Sub<PlantSample>,
    pub commands: &'a Pub<Command>,
    pub horizons: &'a Pub<Horizon>,
}

/// The test controller's state and every check it feeds.
pub(super) struct Play<'a> {
    opts: &'a ConformanceOptions,
    h: f64,
    h_ns: u64,
    u_max: f64,
    run_id: u64,
    /// START's t = 0 (CLOCK_MONOTONIC ns).
    t0: u64,
    seq0: u64,
    seq: u64,
    /// The good command sent for each k.
    sent: Vec<Option<f64>>,
    prev_applied: f64,
    fresh_while_stopped: u32,
    pub stats: Stats,
    pub stamps: Vec<u64>,
    pub sequence: Sequence,
    pub echo: Echo,
    pub hold: HoldPhase,
    pub sup: SupervisionPhases,
}

impl<'a> Play<'a> {
    pub fn new(sc: &Scenario, opts: &'a ConformanceOptions, run_id: u64, t0: u64) -> Self {
        let h = sc.rates.control_period_s;
        let seq0 = seq_base();
        Play {
            opts,
            h,
            h_ns: (h * 1e9).round() as u64,
            u_max: sc.controller.u_max,
            run_id,
            t0,
            seq0,
            seq: seq0,
            sent: vec![None; (END_LIMIT + 10) as usize],
            prev_applied: 0.0,
            fresh_while_stopped: 0,
            stats: Stats::default(),
            stamps: vec![],
            sequence: Sequence::new(),
            echo: Echo::default(),
            hold: HoldPhase::new(),
            sup: SupervisionPhases::new(),
        }
    }

    /// Answers samples until the last phase is over, the plant's FINAL sample, the plant's
    /// exit or the deadline (the phases' length + 10 s).
    pub fn run(&mut self, link: &Link<'_>, plant: &mut Child) {
        let deadline = now_ns() + ((END_LIMIT as f64 * self.h + 10.0) * 1e9) as u64;
        let mut next_k = 0u64;
        loop {
            // paced: sleep until shortly before the next sample is due, then spin
            sleep_until((self.t0 + next_k * self.h_ns).saturating_sub(150_000), 0);
            let now = now_ns();
            if now > deadline {
                return;
            }
            let s = match recv::<PlantSample>(link.samples) {
                Ok(Some(s)) => s,
                _ => {
                    std::hint::spin_loop();
                    if now.is_multiple_of(64) && matches!(plant.try_wait(), Ok(Some(_))) {
                        return;
                    }
                    continue;
                }
            };
            if s.header.run_id != self.run_id {
                continue;
            }
            let held_up = now_ns().saturating_sub(s.header.stamp_ns);
            self.stats.held_up_max = self.stats.held_up_max.max(held_up);
            next_k = s.k + 1;
            if !self.observe(&s) {
                return;
            }
            self.answer(&s, link);
        }
    }

    /// Feeds every check with sample `s`; false once the phases are over.
    fn observe(&mut self, s: &PlantSample) -> bool {
        let k = s.k;
        let consecutive = self.sequence.feed(s, self.h);
        self.stats.samples += 1;
        self.stamps.push(s.header.stamp_ns);
        self.stats.lateness.push(s.header.stamp_ns.saturating_sub(self.t0 + k * self.h_ns));
        let bit = |b: u32| s.status & b != 0;
        let o = Obs {
            k,
            u: s.u_applied,
            safe: bit(sample_status::SAFE_STOP),
            missed: bit(sample_status::DEADLINE_MISSED),
            armed: bit(sample_status::ARMED),
            on_horizon: bit(sample_status::ON_HORIZON),
        };
        self.stats.drive_enabled += bit(sample_status::DRIVE_ENABLED) as u64;
        self.stats.drive_fault += bit(sample_status::DRIVE_FAULT) as u64;
        if k >= 1 && consecutive {
            if let Some(e) = self.expected_applied(&o) {
                self.echo.feed(k, s.u_applied, e, o.armed, self.opts.u_tolerance);
            }
        }
        self.prev_applied = s.u_applied;
        self.sup.feed(&o, self.hold.arm_at.saturating_add(30));
        self.hold.feed(&o, self.sup.counter());
        let end = self.sup.end().map_or(END_LIMIT, |e| END_AT.max(e + 100));
        k < end && !bit(sample_status::FINAL)
    }

    /// What the contract says sample `o` applied over [t_{k−1}, t_k]: 0 when safe-stopped,
    /// the horizon's entry on a miss with a horizon, the held input on a miss, else the
    /// command that answered k − 1 (`None`: not known). The horizon entry is of a horizon
    /// the plant may have had when it chose the stand-in, between the publication of
    /// sample k − 1 and sample k (the last two of `stamps`).
    fn expected_applied(&self, o: &Obs) -> Option<f64> {
        if o.safe {
            Some(0.0)
        } else if o.on_horizon {
            let (prev, now) = match self.stamps[..] {
                [.., prev, now] => (prev, now),
                _ => return None,
            };
            let e = self.sup.sent.for_period_between(o.k - 1, prev, now, o.u);
            Some(e.unwrap_or(f64::INFINITY))
        } else if o.missed {
            Some(self.prev_applied)
        } else {
            self.sent.get((o.k - 1) as usize).copied().flatten()
        }
    }

    /// Answers sample `s` (unless a phase is silent): a bad command first in the bad
    /// phase, then the good one, then a horizon where a phase asks for one.
    fn answer(&mut self, s: &PlantSample, link: &Link<'_>) {
        let k = s.k;
        if self.hold.silent(k) || self.sup.silent(k) {
            return;
        }
        let u = if self.hold.no_arm(k) { 3.0 } else { u_test(k) };
        let mut status = 0;
        if s.status & sample_status::SAFE_STOP != 0 {
            self.fresh_while_stopped += 1;
            // the contract's re-arm rule, except in the "no ARM_REQUEST" phase
            if !self.hold.no_arm(k) && (k >= self.hold.arm_at || self.fresh_while_stopped >= 3) {
                status |= command_status::ARM_REQUEST;
            }
        } else {
            self.fresh_while_stopped = 0;
        }
        if (BAD_AT..BAD_AT + 40).contains(&k) && (k - BAD_AT).is_multiple_of(10) {
            self.send_bad(k, (k - BAD_AT) / 10, link);
        }
        self.seq += 1;
        let _ = send(link.commands, self.command(self.seq, self.run_id, k, u, status));
        if let Some(len) = self.sup.horizon(k) {
            let header = Header { seq: self.seq, stamp_ns: now_ns(), run_id: self.run_id };
            let _ = send(link.horizons, self.sup.sent.make(header, k, len));
            self.sup.sent.sent(now_ns());
        }
        if let Some(slot) = self.sent.get_mut(k as usize) {
            *slot = Some(u);
        }
    }

    /// Bad command `which` answering k: NaN, a foreign run id, an old seq, |u| > u_max.
    fn send_bad(&mut self, k: u64, which: u64, link: &Link<'_>) {
        let bad = match which {
            0 => self.command(self.seq + 1, self.run_id, k, f64::NAN, 0),
            1 => self.command(self.seq + 1, self.run_id ^ 0x5A5A, k, 5.5, 0),
            2 => self.command(self.seq0 + 1, self.run_id, k, 6.5, 0), // the first command's seq: long accepted
            _ => self.command(self.seq + 1, self.run_id, k, self.u_max * 1.5, 0),
        };
        self.echo.bad_sent.push((k, bad.u));
        let _ = send(link.commands, bad);
        if which == 0 || which == 3 {
            self.seq += 1; // these were checked on value, not seq: the good one comes after
        }
    }

    fn command(&self, seq: u64, run_id: u64, k: u64, u: f64, status: u32) -> Command {
        Command { header: Header { seq, stamp_ns: now_ns(), run_id }, sample_k: k, u, status, _reserved: 0 }
    }
}
