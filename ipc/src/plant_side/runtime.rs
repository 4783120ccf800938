//! The plant side's part of the role runtime: what every plant-side step does for sample
//! k, whatever the plant behind it is (a model, a drive):
//!
//! 1. [`PlantSide::wait_for_instant`]: real time, sleep until t_k (then a short spin);
//! 2. [`PlantSide::publish`]: sample k with the supervision's status bits (and `FINAL`);
//! 3. [`PlantSide::await_command`]: the command answering k (validated), or, missed, the
//!    supervision's stand-in (horizon entry, held command, safe stop); lock-step waits
//!    (bounded) instead;
//! 4. the plant applies [`PlantSide::input`] over [t_k, t_{k+1}];
//! 5. [`PlantSide::after_period`]: the horizon that followed the command, off the critical
//!    path, and now and then the control service.

use super::{CommandIntake, PlantReport, PlantSideArgs, SafeStopRule};
use crate::clock::{now_ns, seq_base, sleep_until};
use crate::latency::Latency;
use crate::lifecycle::Lifecycle;
use crate::ports::{loan_ahead, publisher, send_in, subscriber, Loan, Pub, Sub};
use crate::shell::{Context, Failure, Flow, Outcome, ShellError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::ipc;
use smiarc_contract::messages::{sample_status, Command, Header, Horizon, PlantSample, MAX_ORDER};
use smiarc_contract::validate::Limits;

/// What came for sample k.
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    /// In time; `rearm`: it asks the safe-stopped plant to re-arm (ARM_REQUEST).
    Fresh { cmd: Command, rearm: bool },
    /// Missed its deadline: the stand-in applies; `stopped`: this miss safe-stopped the plant.
    Missed { stopped: bool },
    /// Lock-step: none came, the run ends so.
    End(Flow),
}

/// The plant side's ports, timing, supervision, histograms and report.
pub struct PlantSide {
    sample_pub: Pub<PlantSample>,
    /// Sample k's buffer, loaned before the sleep to t_k (real time; issue 11).
    loan: Option<Loan<PlantSample>>,
    cmd_sub: Sub<Command>,
    horizon_sub: Sub<Horizon>,
    notifier: Option<Notifier<ipc::Service>>,
    pub intake: CommandIntake,
    pub rule: SafeStopRule,
    /// Sample published → its command received.
    pub rtt: Latency,
    /// Wake-up after t_k.
    pub wake: Latency,
    pub rep: PlantReport,
    run_id: u64,
    seq_base: u64,
    h: f64,
    h_ns: u64,
    steps: u64,
    realtime: bool,
    deadline_ns: u64,
    spin_ns: u64,
    timeout_s: f64,
    start_ns: u64,
    /// `plant.travel`, enforced on each published x (a drive's software position limits).
    travel: Option<[f64; 2]>,
    /// The last published x was outside the travel (a travel fault is recorded on leaving).
    outside: bool,
}

impl PlantSide {
    /// Opens the plant's ports; `nap_ns`: the nap between command polls where the deadline
    /// leaves room (0 = never nap).
    pub fn open(ctx: &Context, args: &PlantSideArgs, nap_ns: u64) -> Result<Self, ShellError> {
        let (sc, ports) = (&ctx.sc, &ctx.ports);
        let notifier = if args.notify_samples { Some(ports.sample_notifier()?) } else { None };
        let h = sc.rates.control_period_s;
        let h_ns = (h * 1e9).round() as u64;
        let spin_ns = args.spin_us.map(|u| u * 1000).unwrap_or((h_ns * 6 / 10).min(60_000));
        let lim = Limits { state: 1e6, input: sc.controller.u_max * (1.0 + 1e-9), bound: 1e9 };
        let rep = PlantReport {
            role: "plant".into(),
            mode: ctx.args.mode.as_str().into(),
            rate_hz: 1.0 / h,
            steps_planned: sc.steps(),
            ..Default::default()
        };
        Ok(PlantSide {
            sample_pub: publisher(&ports.sample)?,
            loan: None,
            cmd_sub: subscriber(&ports.command, ports.sizing.command)?,
            horizon_sub: subscriber(&ports.horizon, ports.sizing.horizon)?,
            notifier,
            intake: CommandIntake::new(ctx.run_id, lim, spin_ns, nap_ns),
            rule: SafeStopRule::new(args.supervision(sc)?),
            rtt: Latency::new("plant_round_trip"),
            wake: Latency::new("plant_wake_late"),
            rep,
            run_id: ctx.run_id,
            seq_base: seq_base(),
            h,
            h_ns,
            steps: sc.steps(),
            realtime: !ctx.lockstep(),
            deadline_ns: (args.deadline_fraction.clamp(0.05, 1.0) * h_ns as f64) as u64,
            spin_ns,
            timeout_s: ctx.args.peer_timeout,
            start_ns: 0,
            travel: sc.plant.travel,
            outside: false,
        })
    }

    /// START: sample k is due at `start_ns` + k·h.
    pub fn started(&mut self, start_ns: u64) {
        self.start_ns = start_ns;
    }

    /// Samples in the run.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The period, ns.
    pub fn h_ns(&self) -> u64 {
        self.h_ns
    }

    /// The spin before each instant, ns.
    pub fn spin_ns(&self) -> u64 {
        self.spin_ns
    }

    /// t_k on CLOCK_MONOTONIC.
    pub fn t_k(&self, k: u64) -> u64 {
        self.start_ns + k * self.h_ns
    }

    /// Real time: sleeps until t_k (its lateness recorded; more than h/2 is an overrun).
    /// Returns t_k.
    pub fn wait_for_instant(&mut self, k: u64) -> u64 {
        let t_k = self.t_k(k);
        if self.realtime {
            // the loan before the sleep: at t_k only the write and the send remain
            self.loan = loan_ahead(&self.sample_pub);
            let late = sleep_until(t_k, self.spin_ns);
            self.wake.record(late);
            if late > self.h_ns / 2 {
                self.rep.overruns += 1;
            }
        }
        t_k
    }

    /// Publishes sample k: x̄ (`order` entries), the input applied over [t_{k−1}, t_k],
    /// the supervision's status bits and `extra` ones. Returns the publication time.
    pub fn publish(&mut self, k: u64, xbar: [f64; MAX_ORDER], order: usize, u_applied: f64, extra: u32) -> u64 {
        self.check_travel(k, xbar[0]);
        let mut status = self.rule.status_bits() | extra;
        if k + 1 == self.steps {
            status |= sample_status::FINAL;
        }
        let t_pub = now_ns();
        let sample = PlantSample {
            header: Header { seq: self.seq_base + k + 1, stamp_ns: t_pub, run_id: self.run_id },
            k,
            t: k as f64 * self.h,
            xbar,
            u_applied,
            order: order as u32,
            status,
        };
        if send_in(&self.sample_pub, self.loan.take(), sample).is_some() {
            self.rep.samples_published += 1;
        } else {
            self.rep.publish_failures += 1;
        }
        if let Some(n) = &self.notifier {
            let _ = n.notify();
        }
        t_pub
    }

    /// The command answering sample k (published at `t_pub`, due at t_k): real time,
    /// within `--deadline-fraction`·h of the publication (a plant that woke late does not
    /// charge the controller with a miss), else the supervision's stand-in; lock-step,
    /// within `--peer-timeout`.
    pub fn await_command(&mut self, k: u64, t_k: u64, t_pub: u64, life: &mut Lifecycle) -> Answer {
        let got = if self.realtime {
            let due = t_k.max(t_pub) + self.deadline_ns;
            self.intake.wait_for(&self.cmd_sub, k, t_pub, due, || life.should_stop())
        } else {
            let due = t_pub + (self.timeout_s * 1e9) as u64;
            self.intake.wait_for(&self.cmd_sub, k, t_pub, due, || {
                life.poll();
                life.should_stop()
            })
        };
        match got {
            Some(cmd) => {
                self.rtt.record(now_ns() - t_pub);
                self.rep.commands_received += 1;
                Answer::Fresh { cmd, rearm: self.rule.on_command(&cmd) }
            }
            None if !self.realtime => Answer::End(if life.should_stop() {
                Flow::Stopped
            } else {
                Flow::Failed(Failure::no_peer(format!(
                    "lockstep: no command for sample {k} within {} s",
                    self.timeout_s
                )))
            }),
            None => {
                let was_armed = self.rule.armed();
                self.intake.take_horizons(&self.horizon_sub, &mut self.rule);
                self.rule.on_miss(k);
                Answer::Missed { stopped: was_armed && !self.rule.armed() }
            }
        }
    }

    /// Steps 1–3 for a plant whose sample is known before t_k (a model): waits for t_k,
    /// publishes sample k, takes its command and re-arms on an ARM_REQUEST. Returns the
    /// answer, for whatever else the plant does with it.
    pub fn exchange(
        &mut self,
        k: u64,
        xbar: [f64; MAX_ORDER],
        order: usize,
        u_applied: f64,
        extra: u32,
        life: &mut Lifecycle,
    ) -> Answer {
        let t_k = self.wait_for_instant(k);
        let t_pub = self.publish(k, xbar, order, u_applied, extra);
        let answer = self.await_command(k, t_k, t_pub, life);
        if let Answer::Fresh { rearm: true, .. } = answer {
            if self.may_rearm() {
                self.rule.rearm();
            }
        }
        answer
    }

    /// Whether an ARM_REQUEST may re-arm the plant: not while the last measured x is outside
    /// the travel (the request is refused; the travel fault is not counted again).
    pub fn may_rearm(&self) -> bool {
        !self.outside
    }

    /// The input to apply over [t_k, t_{k+1}] (0 while safe-stopped).
    pub fn input(&mut self) -> f64 {
        self.rep.periods_run += 1;
        self.rule.input()
    }

    /// A fault of the plant behind this side, seen in period k: recorded for `plant.json`
    /// and safe-stopped at once (a latched fault is recorded once, when first seen).
    pub fn fault(&mut self, kind: super::FaultKind, k: u64, code: Option<u16>, text: &str) {
        self.rep.faults.push(super::PlantFault {
            kind,
            k,
            t_s: k as f64 * self.h,
            code: code.map(|c| format!("0x{c:04X}")),
            text: text.to_string(),
        });
        self.rule.force_safe_stop();
    }

    /// The software position limits: a measured x outside `plant.travel` is a travel fault
    /// (safe stop at once), recorded when x leaves the travel (not again while it stays out;
    /// [`PlantSide::input`] keeps it stopped until x is back inside).
    fn check_travel(&mut self, k: u64, x: f64) {
        let Some(travel) = self.travel else { return };
        let outside = !(travel[0]..=travel[1]).contains(&x);
        if outside && !self.outside {
            let text = super::travel_text(x, travel);
            self.fault(super::FaultKind::Travel, k, Some(super::TRAVEL_ERROR_CODE), &text);
        }
        self.outside = outside;
    }

    /// After the period's input went out: the horizon that followed its command, and now
    /// and then the control service.
    pub fn after_period(&mut self, k: u64, life: &mut Lifecycle) {
        self.intake.take_horizons(&self.horizon_sub, &mut self.rule);
        if k.is_multiple_of(256) {
            life.poll();
        }
    }

    /// The report: the counters, with the outcome; `final_state` as the plant gives it.
    pub fn report(&self, outcome: &Outcome, final_state: &[f64]) -> PlantReport {
        let mut rep = self.rep.clone();
        rep.completed = outcome.completed;
        rep.stopped_early = outcome.stopped_early;
        rep.failure = outcome.failure.clone();
        rep.safe_stop = self.rule.counters.clone();
        rep.commands_late = self.intake.late;
        rep.invalid_messages = self.intake.rejected_total() + outcome.control_rejected;
        rep.invalid_by_reason = self.intake.rejected_by_reason();
        rep.round_trip = self.rtt.percentiles();
        rep.wake_late = self.wake.percentiles();
        rep.final_state = final_state.to_vec();
        rep
    }

    /// The plant side's histograms.
    pub fn histograms(&self) -> Vec<&Latency> {
        vec![&self.rtt, &self.wake]
    }

    /// The plant side's summary lines.
    pub fn log_lines(rep: &PlantReport, rtt: &Latency) -> Vec<String> {
        vec![
            rtt.line(),
            format!(
                "published {} samples, {} commands, {} deadline misses, {} safe stops, {} invalid",
                rep.samples_published,
                rep.commands_received,
                rep.safe_stop.deadline_misses,
                rep.safe_stop.safe_stops,
                rep.invalid_messages
            ),
        ]
    }
}
