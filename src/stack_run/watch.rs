//! The launcher's second phase: while the run goes, drain the controller's telemetry (into
//! the recording, the same format and code as `simulate`), the identifier's bounds and the
//! processes' status; watch the children; decide when the run has ended and why.

use super::start::Stack;
use super::StackOptions;
use crate::simulate::{Recorder, StepRecord};
use crate::verdict::{Event, EventKind};
use iceoryx2::port::update_connections::UpdateConnections;
use smiarc_contract::messages::{fail_reason, telemetry_flags, Bounds, ProcessState, ProcessStatus, Role, Telemetry};
use smiarc_contract::validate::SeqCheck;
use smiarc_contract::Scenario;
use smiarc_controller::ControlOutput;
use smiarc_ipc::clock::{nap, now_ns};
use smiarc_ipc::ports::recv;
use smiarc_ipc::{signals, Mode};

/// What the run saw, for the summary.
pub struct Watch<'a> {
    sc: &'a Scenario,
    opts: &'a StackOptions,
    pub rec: Recorder,
    tel_check: SeqCheck,
    bounds_check: SeqCheck,
    pub last_tel: Option<Telemetry>,
    pub last_bounds: Option<Bounds>,
    /// The next sample index the telemetry should have.
    expected_k: u64,
    pub telemetry_lost: u64,
    pub telemetry_rejected: u64,
    pub interrupted: bool,
    /// Why the launcher ends the run early (a failure it saw).
    pub failure: Option<String>,
    /// What happened while the run went on (typed; the losses are in `losses`).
    pub events: Vec<Event>,
    /// Processes that exited before the run's end.
    pub losses: Vec<Loss>,
    /// When telemetry and bounds were last received (wall clock, ns): a lost controller or
    /// identifier heard from after its loss rejoined.
    last_tel_ns: u64,
    last_bounds_ns: u64,
    done_at: Option<u64>,
    plant_done_at: Option<u64>,
    started: u64,
    /// Plant time 0 (START), the origin of the events' times and of the recording's.
    t0_ns: u64,
    last_progress: u64,
    last_connections_update: u64,
}

impl<'a> Watch<'a> {
    pub fn new(sc: &'a Scenario, opts: &'a StackOptions, stack: &Stack, rec: Recorder) -> Self {
        let now = now_ns();
        Watch {
            sc,
            opts,
            rec,
            tel_check: SeqCheck::new(stack.run_id),
            bounds_check: SeqCheck::new(stack.run_id),
            last_tel: None,
            last_bounds: None,
            expected_k: 0,
            telemetry_lost: 0,
            telemetry_rejected: 0,
            interrupted: false,
            failure: None,
            events: vec![],
            losses: vec![],
            last_tel_ns: 0,
            last_bounds_ns: 0,
            done_at: None,
            plant_done_at: None,
            started: now,
            t0_ns: stack.start_ns,
            last_progress: now,
            last_connections_update: now,
        }
    }

    /// Runs until the run has ended (see [`Watch::ended`]); `progress(periods recorded,
    /// periods in the run)` about a thousand times.
    pub fn run(&mut self, stack: &mut Stack, progress: &mut dyn FnMut(u64, u64)) -> Result<(), crate::Error> {
        let steps = self.sc.steps();
        let mut next_progress = 0u64;
        loop {
            let mut any = self.drain_telemetry(stack)?;
            any |= self.drain_bounds(stack);
            self.drain_status(stack);
            let now = now_ns();
            stack.health.tick(now);
            if any {
                self.last_progress = now;
                if self.expected_k >= next_progress {
                    progress(self.expected_k, steps);
                    next_progress = self.expected_k + (steps / 1000).clamp(1, 1000);
                }
            }
            if self.last_tel.is_some_and(|t| t.sample_k + 1 >= steps) {
                self.done_at.get_or_insert(now);
            }
            self.watch_children(stack, now);
            if self.ended(now) {
                return Ok(());
            }
            // a process that (re)joins late gets START from the control service's history,
            // which iceoryx2 delivers when the publisher updates its connections
            if now.saturating_sub(self.last_connections_update) > 50_000_000 {
                let _ = stack.controls.publisher().update_connections();
                self.last_connections_update = now;
            }
            if !any {
                nap(200_000);
            }
        }
    }

    fn drain_telemetry(&mut self, stack: &mut Stack) -> Result<bool, crate::Error> {
        let (n, p) = (self.sc.model.order, self.sc.n_params());
        let mut any = false;
        while let Ok(Some(t)) = recv::<Telemetry>(&stack.telemetry) {
            if self.tel_check.check(&t.header).is_err() || t.order as usize != n || t.p as usize != p {
                self.telemetry_rejected += 1;
                continue;
            }
            self.tel_check.accept(&t.header);
            any = true;
            if t.sample_k > self.expected_k {
                self.telemetry_lost += t.sample_k - self.expected_k;
                if self.opts.mode == Mode::Lockstep && self.failure.is_none() {
                    // cannot happen (lock-step telemetry is lossless): say so if it does
                    let why = format!("lock-step lost telemetry before sample {}: the trace is incomplete", t.sample_k);
                    self.abort(why);
                }
            }
            self.expected_k = t.sample_k + 1;
            stack.health.telemetry(&t);
            if let Some(l) = stack.live.as_mut() {
                l.telemetry(&t);
            }
            self.rec.step(&step_record(&t, n, p)).map_err(crate::Error::io("cannot write the trace"))?;
            // its publication time (the controller's, on this host): a last sample of a dead
            // controller received after its exit was noticed is not a rejoin
            self.last_tel_ns = t.header.stamp_ns;
            self.last_tel = Some(t);
        }
        Ok(any)
    }

    fn drain_bounds(&mut self, stack: &mut Stack) -> bool {
        let mut any = false;
        while let Ok(Some(b)) = recv::<Bounds>(&stack.bounds) {
            if self.bounds_check.check(&b.header).is_err() || b.p as usize != self.sc.n_params() {
                continue;
            }
            self.bounds_check.accept(&b.header);
            self.rec.smi_residual(b.residual_true);
            stack.health.bounds(&b);
            if let Some(l) = stack.live.as_mut() {
                l.bounds(&b);
            }
            self.rec.bounds(&b);
            self.last_bounds = Some(b);
            self.last_bounds_ns = now_ns();
            any = true;
        }
        any
    }

    fn drain_status(&mut self, stack: &mut Stack) {
        while let Ok(Some(st)) = recv::<ProcessStatus>(&stack.status) {
            if st.header.run_id != stack.run_id {
                continue;
            }
            stack.health.status(&st, now_ns());
            if let Some(l) = stack.live.as_mut() {
                l.status(&st);
            }
            self.rec.status(&st);
            // a role or state that names none is recorded above, and counts for nothing here
            let (Ok(role), Ok(state)) = (st.role(), st.state()) else { continue };
            if role == Role::Plant && state == ProcessState::Finished {
                self.plant_done_at.get_or_insert(now_ns());
            }
            if state == ProcessState::Failed && self.failure.is_none() {
                let what =
                    if st.detail == fail_reason::PEER_STALE { "found its input stale" } else { "reported a failure" };
                let text = format!("{} {what} (see {}.log)", role.name(), role.name());
                let kind = EventKind::ProcessFailed { role: role.name().into(), reason: what.into() };
                self.events.push(Event::new(Some(self.run_time(now_ns())), kind, text.clone()));
                self.failure = Some(text);
            }
        }
    }

    /// Children that exited: an event each; the plant's end is the run's end; a lost
    /// identifier degrades (ρ̂ held), any other loss before the end fails the run (unless
    /// `keep_going`).
    fn watch_children(&mut self, stack: &mut Stack, now: u64) {
        let exited = stack.kids.newly_exited();
        // the plant's end (its FINISHED, or its exit 0) is the run's: what exits with or
        // after it has not been lost
        if exited.iter().any(|(r, st)| *r == Role::Plant && st.success()) {
            self.plant_done_at.get_or_insert(now);
        }
        for (r, st) in exited {
            // a controller's end is the last period it served (the launcher may notice later)
            let t_run = match (r, self.last_tel) {
                (Role::Controller, Some(t)) => t.t,
                _ => self.run_time(now),
            };
            let how = how_it_ended(&st);
            let early = self.done_at.is_none() && self.plant_done_at.is_none();
            let text = if early {
                format!("{} lost ({how}) {t_run:.3} s into the run", r.name())
            } else {
                format!("{} exited ({how}) {t_run:.3} s into the run", r.name())
            };
            self.rec.event(t_run, &text);
            if r == Role::Plant {
                self.plant_done_at.get_or_insert(now);
            }
            if !early {
                let kind = EventKind::ProcessExited { role: r.name().into(), how, ok: st.success() };
                self.events.push(Event::new(Some(t_run), kind, text));
                continue;
            }
            let ends_run = match r {
                Role::Plant => true,
                Role::Identifier | Role::Bridge => self.opts.stop_on_identifier_loss,
                _ => !self.opts.keep_going,
            };
            if ends_run && self.failure.is_none() {
                self.failure = Some(format!("{} exited early ({how}); see {}.log", r.name(), r.name()));
            }
            self.losses.push(Loss { role: r, how, at_ns: now, t_s: t_run, ends_run });
        }
    }

    /// A loss's event: whether the process rejoined (was heard from after it), and what
    /// the loss cost.
    pub fn loss_event(&self, l: &Loss, periods_in_safe_stop: u64) -> Event {
        let rejoined = self.rejoined(l);
        let name = l.role.name();
        let what = match l.role {
            Role::Plant => "the run ended without its plant".to_string(),
            Role::Controller if rejoined => "the plant safe-stopped until a restarted controller rejoined".into(),
            Role::Controller => format!(
                "it never came back: the run ended without its controller, the plant sat {periods_in_safe_stop} periods in safe stop"
            ),
            _ if rejoined => "ρ̂ held until a restarted identifier rejoined".into(),
            _ => "ρ̂ held from then on (it did not rejoin)".into(),
        };
        let text = format!("{name} lost ({}) {:.3} s into the run: {what}", l.how, l.t_s);
        let kind = EventKind::ProcessLost { role: name.into(), how: l.how.clone(), rejoined, ends_run: l.ends_run };
        Event::new(Some(l.t_s), kind, text)
    }

    /// Whether a lost process was heard from after its loss (a restarted one rejoined).
    pub fn rejoined(&self, l: &Loss) -> bool {
        match l.role {
            Role::Controller => self.last_tel_ns > l.at_ns,
            Role::Identifier | Role::Bridge => self.last_bounds_ns > l.at_ns,
            _ => false,
        }
    }

    /// Seconds since START (plant time 0, as in the recording); in lock-step, whose plant
    /// time is not the wall clock's, the last recorded period's time.
    fn run_time(&self, now: u64) -> f64 {
        match (self.opts.mode, self.last_tel) {
            (Mode::Lockstep, Some(t)) => t.t,
            _ => now.saturating_sub(self.t0_ns) as f64 / 1e9,
        }
    }

    /// The launcher ends the run: its event, and the failure.
    fn abort(&mut self, why: String) {
        let kind = EventKind::Aborted { reason: why.clone() };
        self.events.push(Event::new(Some(self.run_time(now_ns())), kind, why.clone()));
        self.failure = Some(why);
    }

    /// Whether the run has ended: every period recorded (`done_at`) (and the identifier's last bounds,
    /// or 0.5 s for them), a signal, the plant done for 0.3 s, a failure with nothing moving
    /// for 0.2 s, the wall-clock limit, or no progress in lock-step.
    fn ended(&mut self, now: u64) -> bool {
        let steps = self.sc.steps();
        if let Some(d) = self.done_at {
            let smi = self.sc.smi_ratio();
            let bounds_done = self.opts.no_identifier || self.last_bounds.is_some_and(|b| b.sample_k + smi >= steps);
            if bounds_done || now - d > 500_000_000 {
                return true;
            }
        }
        if signals::stop_requested() {
            self.interrupted = true;
            return true;
        }
        if self.plant_done_at.is_some_and(|t| now - t > 300_000_000) {
            return true;
        }
        if self.failure.is_some() && now - self.last_progress > 200_000_000 {
            return true;
        }
        let wall_limit_ns = match self.opts.mode {
            Mode::Realtime => ((self.sc.duration_s * 2.0 + 30.0) * 1e9) as u64,
            Mode::Lockstep => u64::MAX,
        };
        if now - self.started > wall_limit_ns {
            self.abort("the run exceeded its wall-clock limit".into());
            return true;
        }
        if self.opts.mode == Mode::Lockstep && now - self.last_progress > (self.opts.peer_timeout * 1e9) as u64 * 2 {
            self.abort("no progress in lock-step mode".into());
            return true;
        }
        false
    }
}

/// How a child ended, with what its exit code means by the plant contract's codes
/// (docs/plant-contract.md, "Exit codes").
fn how_it_ended(st: &std::process::ExitStatus) -> String {
    use smiarc_contract::ExitCode;
    let meaning = match st.code().and_then(ExitCode::from_code) {
        Some(ExitCode::PeerStale) => ": its input went stale",
        Some(ExitCode::NoPeer) => ": a peer never came",
        Some(ExitCode::Error) => ": bad input or set-up",
        Some(ExitCode::Ok) | None => "",
    };
    format!("{st}{meaning}")
}

/// A process that exited before the run's end.
#[derive(Debug, Clone)]
pub struct Loss {
    pub role: Role,
    /// How it ended (`exit status: 1`, `signal: 9 (SIGKILL)`).
    pub how: String,
    at_ns: u64,
    t_s: f64,
    /// The launcher ended the run for it.
    ends_run: bool,
}

/// A telemetry message as the recorder's row (the same as `simulate` writes).
fn step_record(t: &Telemetry, n: usize, p: usize) -> StepRecord<'_> {
    StepRecord {
        t: t.t,
        xbar: &t.xbar[..n],
        out: ControlOutput {
            u: t.u,
            u_unsat: t.u_unsat,
            e: t.e,
            s: t.s,
            x_d: t.x_d,
            h: t.h,
            saturated: t.flags & telemetry_flags::SATURATED != 0,
        },
        u_applied: t.u_applied,
        theta_hat: &t.theta_hat[..p],
        rho_l: &t.rho_l[..p],
        rho_u: &t.rho_u[..p],
        beta_l: &t.beta_l[..p],
        beta_u: &t.beta_u[..p],
        beta_consistent: t.flags & telemetry_flags::BOUNDS_CONSISTENT != 0,
        meta: crate::record::stack::telemetry_meta(t),
    }
}
