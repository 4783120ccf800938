//! The controller's loop: its state in one struct, its phases as short functions, in the
//! order they run for each sample (the critical section is the first three):
//!
//! 1. [`ControlLoop::take_sample`]: the newest valid sample (older ones waiting are
//!    superseded and counted: after a stall the controller answers the newest and never
//!    spends a period catching up);
//! 2. [`ControlLoop::step`]: u_k from [`ControllerCore`];
//! 3. [`ControlLoop::publish_command`];
//! 4. [`ControlLoop::publish_horizon`]: the predicted inputs of the next periods;
//! 5. [`ControlLoop::take_bounds`]: SMI β (realtime: after the command; lock-step: before
//!    the step at SMI instants, as `simulate` does, in [`ControlLoop::wait_bounds`]);
//! 6. [`ControlLoop::publish_telemetry`];
//! 7. [`ControlLoop::pace`]: sleep until shortly before the next sample (`--wait paced`).
//!
//! Nothing here allocates, locks or logs.

use crate::bounds_latency::SmiInstants;
use crate::process::{ControllerArgs, ControllerReport};
use crate::{ControlOutput, ControllerCore, HorizonPlanner};
use smiarc_contract::messages::{
    bounds_evidence, command_status, horizon_predictor, sample_status, telemetry_flags, Bounds, Command, Header,
    Horizon, PlantSample, Telemetry, MAX_PARAMS,
};
use smiarc_contract::scenario::{is_smi_instant, HorizonPredictor};
use smiarc_contract::validate::{check_bounds, check_sample, Limits, Reject, RejectCounts, SeqCheck};
use smiarc_ipc::clock::now_ns;
use smiarc_ipc::latency::Latency;
use smiarc_ipc::lifecycle::Lifecycle;
use smiarc_ipc::ports::{
    loan_ahead, publisher, publisher_lossless, recv, send, send_in, subscriber, Listener, Loan, Pub, Sub,
};
use smiarc_ipc::shell::{Context, ShellError};
use smiarc_ipc::{Mode, WaitMode};
use std::time::Duration;

/// Why the loop ended early (its exit code).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopEnd {
    /// STOP, a signal, or the plant's FINAL sample.
    Done,
    /// The plant went stale (exit 4).
    PlantStale,
    /// Lock-step: no bounds for an SMI instant (exit 3).
    NoBounds,
}

/// Fixed settings of the loop, from the scenario and the arguments.
struct Settings {
    n: usize,
    p: usize,
    ratio: u64,
    lim: Limits,
    run_id: u64,
    h_ns: u64,
    stale_ns: u64,
    dead_ns: u64,
    bounds_stale_ns: u64,
    peer_ns: u64,
    lockstep: bool,
    paced: bool,
    pace_margin_ns: u64,
    wait_for_identifier: bool,
    rearm_after: u64,
}

/// The controller's ports.
struct Ports {
    sample: Sub<PlantSample>,
    bounds: Sub<Bounds>,
    command: Pub<Command>,
    horizon: Pub<Horizon>,
    telemetry: Pub<Telemetry>,
    listener: Option<Listener>,
}

/// Everything the loop keeps between samples.
pub struct ControlLoop {
    cfg: Settings,
    ports: Ports,
    pub core: ControllerCore,
    planner: HorizonPlanner,
    pub rep: ControllerReport,
    pub rejects: RejectCounts,
    sample_check: SeqCheck,
    bounds_check: SeqCheck,
    pub compute: Latency,
    pub s2c: Latency,
    pub predict: Latency,
    /// SMI instant (the β's sample published) → β received ([`SmiInstants`]).
    pub bounds_latency: Latency,
    smi_instants: SmiInstants,
    /// `--wait paced`: how late the controller woke from its sleep before a sample.
    pub wake_late: Latency,
    cmd_seq: u64,
    tel_seq: u64,
    horizon_seq: u64,
    expected_k: u64,
    last_sample_ns: u64,
    got_any: bool,
    last_bounds_ns: u64,
    bounds_ever: bool,
    bounds_lost: bool,
    fresh: u64,
    spins: u32,
    pending_bounds: Option<Bounds>,
    /// The next command's buffer, loaned after the last command went out, so that the
    /// loan is off the path from sample to command (as the plant's sample, issue 11).
    cmd_loan: Option<Loan<Command>>,
}

/// One answered sample: what the later phases need.
pub struct Answered {
    pub sample: PlantSample,
    pub out: ControlOutput,
    pub flags: u32,
    pub t_recv: u64,
    pub t_cmd: u64,
}

fn pad(v: &[f64]) -> [f64; MAX_PARAMS] {
    let mut a = [0.0; MAX_PARAMS];
    a[..v.len()].copy_from_slice(v);
    a
}

impl ControlLoop {
    pub fn new(
        args: &ControllerArgs,
        ctx: &Context,
        core: ControllerCore,
        rep: ControllerReport,
    ) -> Result<Self, ShellError> {
        let (sa, sc, ports) = (ctx.args, &ctx.sc, &ctx.ports);
        let h_ns = (sc.rates.control_period_s * 1e9).round() as u64;
        let lockstep = sa.mode == Mode::Lockstep;
        let stale_ns = ((args.stale_ms * 1e6) as u64).max(h_ns);
        let cfg = Settings {
            n: sc.model.order,
            p: sc.n_params(),
            ratio: sc.smi_ratio(),
            lim: Limits { state: 1e6, input: sc.controller.u_max * (1.0 + 1e-9), bound: 1e9 },
            run_id: ctx.run_id,
            h_ns,
            stale_ns,
            dead_ns: ((args.dead_s * 1e9) as u64).max(stale_ns),
            bounds_stale_ns: (args.bounds_stale_s * 1e9) as u64,
            peer_ns: (sa.peer_timeout * 1e9) as u64,
            lockstep,
            paced: args.wait == WaitMode::Paced && !lockstep,
            pace_margin_ns: args.pace_margin_us * 1000,
            wait_for_identifier: lockstep && !args.no_identifier,
            rearm_after: args.rearm_after,
        };
        let listener = if args.wait == WaitMode::Event { Some(ports.sample_listener()?) } else { None };
        let ports = Ports {
            sample: subscriber(&ports.sample, ports.sizing.stream)?,
            bounds: subscriber(&ports.bounds, ports.sizing.bounds)?,
            command: publisher(&ports.command)?,
            horizon: publisher(&ports.horizon)?,
            telemetry: if cfg.lockstep { publisher_lossless(&ports.telemetry) } else { publisher(&ports.telemetry) }?,
            listener,
        };
        // lock-step never misses a deadline: no horizon there
        let planner = HorizonPlanner::from_scenario(sc, core.kind());
        let run_id = cfg.run_id;
        let seq = smiarc_ipc::clock::seq_base();
        Ok(ControlLoop {
            cfg,
            ports,
            core,
            planner,
            rep,
            rejects: RejectCounts::default(),
            sample_check: SeqCheck::new(run_id),
            bounds_check: SeqCheck::new(run_id),
            compute: Latency::new("controller_compute"),
            s2c: Latency::new("sample_to_command"),
            predict: Latency::new("controller_predict"),
            bounds_latency: Latency::new("bounds_latency"),
            smi_instants: SmiInstants::new(sc.smi_ratio()),
            wake_late: Latency::new("controller_wake_late"),
            cmd_seq: seq,
            tel_seq: seq,
            horizon_seq: seq,
            expected_k: 0,
            last_sample_ns: now_ns(),
            got_any: false,
            last_bounds_ns: now_ns(),
            bounds_ever: false,
            bounds_lost: false,
            fresh: 0,
            spins: 0,
            pending_bounds: None,
            cmd_loan: None,
        })
    }

    /// Marks the start of the run (the stale clocks count from here).
    pub fn started_now(&mut self) {
        self.last_sample_ns = now_ns();
        self.last_bounds_ns = now_ns();
    }

    /// One pass: answers the newest sample if there is one, else waits a little.
    /// `Err` ends the loop.
    pub fn run_once(&mut self, life: &mut Lifecycle) -> Result<(), LoopEnd> {
        let Some((s, t_recv)) = self.take_sample() else {
            return self.idle(life);
        };
        let mut flags = 0;
        if self.cfg.wait_for_identifier && is_smi_instant(s.k, self.cfg.ratio) {
            flags |= self.wait_bounds(&s, life)?;
        }
        let out = self.step(&s);
        let t_cmd = self.publish_command(&s, &out, flags, t_recv);
        (self.rep.last_period_k, self.rep.last_period_s) = (Some(s.k), Some(s.t));
        self.publish_horizon(&s, &out);
        if !self.cfg.lockstep {
            flags |= self.take_bounds(&s, t_recv);
        }
        let a = Answered { sample: s, out, flags, t_recv, t_cmd };
        self.publish_telemetry(&a);
        if self.cmd_loan.is_none() {
            self.cmd_loan = loan_ahead(&self.ports.command);
        }
        self.pace(&s);
        if s.status & sample_status::FINAL != 0 {
            self.rep.completed = true;
            return Err(LoopEnd::Done);
        }
        if life.should_stop() {
            return Err(LoopEnd::Done);
        }
        Ok(())
    }

    /// Phase 1: the newest valid sample (lock-step: the next one, in order) and when it was
    /// taken (CLOCK_MONOTONIC ns).
    ///
    /// Real time drains the subscriber to the newest sample only when a newer one can be
    /// there: a sample published less than half a period ago is the newest (the plant
    /// publishes once per period), so the usual case takes one `receive()` and one clock
    /// read, and the empty poll that would confirm it is skipped (issue 11).
    fn take_sample(&mut self) -> Option<(PlantSample, u64)> {
        let mut sample: Option<PlantSample> = None;
        let mut superseded = 0u64;
        let mut now = 0;
        loop {
            match recv(&self.ports.sample) {
                Ok(Some(s)) => match check_sample(&s, &self.sample_check, self.cfg.n, &self.cfg.lim) {
                    Ok(()) => {
                        self.sample_check.accept(&s.header);
                        superseded += sample.is_some() as u64;
                        sample = Some(s);
                        now = now_ns();
                        if self.cfg.lockstep || now.saturating_sub(s.header.stamp_ns) < self.cfg.h_ns / 2 {
                            break;
                        }
                    }
                    Err(r) => self.rejects.add(r),
                },
                Ok(None) => break,
                Err(_) => {
                    self.rejects.add(Reject::BadShape);
                    break;
                }
            }
        }
        let s = sample?;
        self.count_sample(&s, superseded, now);
        self.smi_instants.sample(s.k, s.header.stamp_ns);
        Some((s, now))
    }

    /// Received, superseded (a newer one was waiting) and lost (never received) samples.
    fn count_sample(&mut self, s: &PlantSample, superseded: u64, now: u64) {
        if self.got_any {
            self.note_silence(now);
        }
        self.last_sample_ns = now;
        self.rep.samples_received += 1;
        self.rep.samples_superseded += superseded;
        if !self.got_any {
            // a controller that joins a running plant starts counting at its first sample
            self.expected_k = s.k - superseded;
        }
        if s.k > self.expected_k + superseded {
            self.rep.samples_lost += s.k - self.expected_k - superseded;
        }
        self.expected_k = s.k + 1;
        self.got_any = true;
    }

    /// No sample: spin (or wait on the event), and now and then check STOP and staleness.
    fn idle(&mut self, life: &mut Lifecycle) -> Result<(), LoopEnd> {
        self.spins = self.spins.wrapping_add(1);
        if let Some(l) = &self.ports.listener {
            let _ = l.timed_wait(|_| {}, Duration::from_millis(1));
        } else {
            std::hint::spin_loop();
        }
        if !(self.spins.is_multiple_of(1024) || self.ports.listener.is_some()) {
            return Ok(());
        }
        if life.should_stop() {
            return Err(LoopEnd::Done);
        }
        let now = now_ns();
        let silent = now.saturating_sub(self.last_sample_ns);
        let limit = if self.got_any { self.cfg.dead_ns } else { self.cfg.peer_ns };
        let lockstep_grace = self.cfg.lockstep && self.got_any && silent < self.cfg.peer_ns;
        if silent > limit && !lockstep_grace {
            self.note_silence(now);
            self.rep.plant_stale = true;
            self.rep.failure = Some(format!(
                "plant stale: no sample for {:.1} ms (limit {:.1} ms); commands stopped",
                silent as f64 / 1e6,
                limit as f64 / 1e6
            ));
            return Err(LoopEnd::PlantStale);
        }
        if self.spins.is_multiple_of(1 << 20) {
            life.poll();
        }
        Ok(())
    }

    /// The silence since the last sample, ending at `now`: in real time, one longer than
    /// `--stale-ms` is a plant outage (counted, and the longest kept).
    fn note_silence(&mut self, now: u64) {
        let silent = now.saturating_sub(self.last_sample_ns);
        if !self.cfg.lockstep && silent > self.cfg.stale_ns {
            self.rep.plant_outages += 1;
            self.rep.longest_plant_silence_ms = self.rep.longest_plant_silence_ms.max(silent as f64 / 1e6);
        }
    }

    /// Phase 2: the control step.
    fn step(&mut self, s: &PlantSample) -> ControlOutput {
        self.core.step(s.t, &s.xbar[..self.cfg.n])
    }

    /// Phase 3: the command answering `s`. Returns when it was published.
    fn publish_command(&mut self, s: &PlantSample, out: &ControlOutput, flags: u32, t_recv: u64) -> u64 {
        let mut status = if out.saturated { command_status::SATURATED } else { 0 };
        if flags & telemetry_flags::BOUNDS_STALE != 0 || self.bounds_lost {
            status |= command_status::BOUNDS_STALE;
        }
        if s.status & sample_status::SAFE_STOP != 0 {
            self.fresh += 1;
            if self.fresh >= self.cfg.rearm_after {
                status |= command_status::ARM_REQUEST;
                self.rep.arm_requests += 1;
            }
        } else {
            self.fresh = 0;
        }
        self.cmd_seq += 1;
        let cmd = Command {
            header: Header { seq: self.cmd_seq, stamp_ns: now_ns(), run_id: self.cfg.run_id },
            sample_k: s.k,
            u: out.u,
            status,
            _reserved: 0,
        };
        if send_in(&self.ports.command, self.cmd_loan.take(), cmd).is_some() {
            self.rep.commands_published += 1;
        } else {
            self.rep.publish_failures += 1;
        }
        let t_cmd = now_ns();
        self.compute.record(t_cmd - t_recv);
        self.s2c.record(t_cmd.saturating_sub(s.header.stamp_ns));
        t_cmd
    }

    /// Phase 4: the horizon that follows the command: predicted in place, in the loaned
    /// message (nothing is copied), after the command went out.
    fn publish_horizon(&mut self, s: &PlantSample, out: &ControlOutput) {
        if self.cfg.lockstep || self.planner.is_empty() {
            return;
        }
        let t0 = now_ns();
        let Ok(mut msg) = self.ports.horizon.loan() else {
            self.rep.publish_failures += 1;
            return;
        };
        let h = msg.payload_mut();
        let len = self.planner.plan(&self.core, s.k, &s.xbar[..self.cfg.n], out.u, &mut h.u);
        self.horizon_seq += 1;
        h.header = Header { seq: self.horizon_seq, stamp_ns: now_ns(), run_id: self.cfg.run_id };
        h.base_k = s.k;
        h.len = len as u32;
        h.predictor = match self.planner.predictor() {
            HorizonPredictor::Desired => horizon_predictor::DESIRED,
            HorizonPredictor::Model => horizon_predictor::MODEL,
        };
        if msg.send().is_ok() {
            self.rep.horizons_published += 1;
        } else {
            self.rep.publish_failures += 1;
        }
        self.predict.record(now_ns() - t0);
    }

    /// Phase 5 (realtime): every β that arrived, applied for the next step; the identifier
    /// is lost after `--bounds-stale-s` without one (ρ̂ is then held: it only shrinks).
    fn take_bounds(&mut self, s: &PlantSample, t_recv: u64) -> u32 {
        let mut flags = 0;
        while let Ok(Some(b)) = recv(&self.ports.bounds) {
            match check_bounds(&b, &self.bounds_check, self.cfg.p, &self.cfg.lim) {
                Ok(()) => {
                    self.accept_bounds(&b);
                    self.apply(s.t, &b);
                    flags |= telemetry_flags::BOUNDS_APPLIED;
                    self.last_bounds_ns = t_recv;
                    self.bounds_ever = true;
                    self.bounds_lost = false;
                }
                Err(r) => self.rejects.add(r),
            }
        }
        if self.bounds_ever && t_recv.saturating_sub(self.last_bounds_ns) > self.cfg.bounds_stale_ns {
            if !self.bounds_lost {
                self.rep.identifier_lost_events += 1;
                self.bounds_lost = true;
            }
            flags |= telemetry_flags::BOUNDS_STALE;
        }
        flags
    }

    /// β not timed (their SMI instant was no longer in the ring).
    pub fn bounds_untimed(&self) -> u64 {
        self.smi_instants.untimed
    }

    /// A valid β: the gap in the sequence numbers before it counted (β this controller
    /// never got), accepted, timed.
    fn accept_bounds(&mut self, b: &Bounds) {
        self.rep.bounds_seq_gaps += self.bounds_check.gap(&b.header);
        self.bounds_check.accept(&b.header);
        self.time_bounds(b);
    }

    /// The β's latency from its SMI instant ([`SmiInstants`]).
    fn time_bounds(&mut self, b: &Bounds) {
        if let Some(ns) = self.smi_instants.age(b.sample_k, now_ns()) {
            self.bounds_latency.record(ns);
        }
    }

    fn apply(&mut self, t: f64, b: &Bounds) {
        let p = self.cfg.p;
        let consistent = b.evidence & bounds_evidence::CONSISTENT != 0;
        self.core.apply_bounds(t, &b.beta_l[..p], &b.beta_u[..p], consistent);
        self.rep.bounds_applied += 1;
    }

    /// Lock-step, at an SMI instant: waits (bounded) for the β computed at this very
    /// sample and applies it before the step, as `simulate` does.
    fn wait_bounds(&mut self, s: &PlantSample, life: &Lifecycle) -> Result<u32, LoopEnd> {
        let until = now_ns() + self.cfg.peer_ns;
        let mut flags = 0;
        loop {
            if let Some(b) = self.pending_bounds.take().or_else(|| self.next_bounds()) {
                if b.sample_k > s.k {
                    self.pending_bounds = Some(b);
                    return Ok(flags);
                }
                self.apply(s.t, &b);
                flags |= telemetry_flags::BOUNDS_APPLIED;
                if b.sample_k == s.k {
                    return Ok(flags);
                }
                continue;
            }
            if now_ns() > until || life.should_stop() {
                let secs = self.cfg.peer_ns as f64 / 1e9;
                self.rep.failure = Some(format!("lockstep: no bounds for sample {} within {secs} s", s.k));
                return Err(LoopEnd::NoBounds);
            }
            std::hint::spin_loop();
        }
    }

    /// The next valid β, if one is there.
    fn next_bounds(&mut self) -> Option<Bounds> {
        let b = recv(&self.ports.bounds).ok().flatten()?;
        match check_bounds(&b, &self.bounds_check, self.cfg.p, &self.cfg.lim) {
            Ok(()) => {
                self.accept_bounds(&b);
                Some(b)
            }
            Err(r) => {
                self.rejects.add(r);
                None
            }
        }
    }

    /// Phase 6: what the step did, for the recorder.
    fn publish_telemetry(&mut self, a: &Answered) {
        let mut flags = a.flags;
        if a.out.saturated {
            flags |= telemetry_flags::SATURATED;
        }
        if self.core.beta_consistent() {
            flags |= telemetry_flags::BOUNDS_CONSISTENT;
        }
        if self.bounds_lost {
            flags |= telemetry_flags::BOUNDS_STALE;
        }
        let (rl, ru) = self.core.rho();
        let (bl, bu) = self.core.beta();
        let (s, out) = (&a.sample, &a.out);
        self.tel_seq += 1;
        let tel = Telemetry {
            header: Header { seq: self.tel_seq, stamp_ns: a.t_cmd, run_id: self.cfg.run_id },
            sample_k: s.k,
            t: s.t,
            xbar: s.xbar,
            x_d: out.x_d,
            e: out.e,
            s: out.s,
            u: out.u,
            u_unsat: out.u_unsat,
            h: out.h,
            compute_ns: a.t_cmd - a.t_recv,
            sample_stamp_ns: s.header.stamp_ns,
            order: self.cfg.n as u32,
            p: self.cfg.p as u32,
            flags,
            u_applied: s.u_applied,
            plant_status: s.status,
            theta_hat: pad(self.core.theta_hat()),
            rho_l: pad(rl),
            rho_u: pad(ru),
            beta_l: pad(bl),
            beta_u: pad(bu),
            samples_lost: self.rep.samples_lost,
        };
        let _ = send(&self.ports.telemetry, tel);
    }

    /// Phase 7 (`--wait paced`): sleep until shortly before the next sample is due.
    ///
    /// The next sample is expected one period after this one's publication (not after its
    /// place in the plant's schedule: a controller that never sleeps while a late plant
    /// catches up spins at SCHED_FIFO long enough for the kernel's RT throttling to stop
    /// it for 50 ms, which was measured to leave the plant safe-stopped for seconds).
    /// How late it woke goes into `controller_wake_late` (beside the plant's round trip:
    /// where the paced controller's tail comes from).
    fn pace(&mut self, s: &PlantSample) {
        if !self.cfg.paced {
            return;
        }
        let wake = s.header.stamp_ns.saturating_add(self.cfg.h_ns).saturating_sub(self.cfg.pace_margin_ns);
        if wake > now_ns() + 5_000 {
            let late = smiarc_ipc::clock::sleep_until(wake, 0);
            self.wake_late.record(late);
        }
    }
}
