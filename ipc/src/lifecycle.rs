//! Start-up handshake and life-cycle: each process announces READY on `<prefix>/status`
//! once its ports exist, then waits for START on `<prefix>/control` (the launcher sends it
//! when every process is ready). STOP, SIGINT or SIGTERM end a run in order. Control
//! messages of another run id are rejected and counted.

use crate::clock::{nap, now_ns};
use crate::error::IpcError;
use crate::ports::{publisher, send, subscriber, Pub, StackPorts, Sub};
use crate::signals;
use smiarc_contract::messages::{control_command, Header, ProcessState, ProcessStatus, Role, RunControl};
use smiarc_contract::validate::SeqCheck;

/// A process's status publisher and control subscriber.
pub struct Lifecycle {
    role: Role,
    run_id: u64,
    seq: u64,
    status: Pub<ProcessStatus>,
    control: Sub<RunControl>,
    control_check: SeqCheck,
    /// Control messages rejected (foreign run, old seq).
    pub rejected: u64,
    stop: bool,
}

/// What waiting for START ended with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartOutcome {
    /// Start at this CLOCK_MONOTONIC time (ns).
    Start(u64),
    /// STOP or a signal before START.
    Stopped,
    /// Nothing within the timeout.
    TimedOut,
}

impl Lifecycle {
    pub fn new(ports: &StackPorts, role: Role, run_id: u64) -> Result<Self, IpcError> {
        Ok(Lifecycle {
            role,
            run_id,
            seq: crate::clock::seq_base(),
            status: publisher(&ports.status)?,
            control: subscriber(&ports.control, ports.sizing.control)?,
            control_check: SeqCheck::new(run_id),
            rejected: 0,
            stop: false,
        })
    }

    /// Publishes this process's state.
    pub fn announce(&mut self, state: ProcessState, detail: u64) {
        self.seq += 1;
        let header = Header { seq: self.seq, stamp_ns: now_ns(), run_id: self.run_id };
        let msg = ProcessStatus::new(header, self.role, state, detail, std::process::id() as u64);
        let _ = send(&self.status, msg);
    }

    /// Polls the control service; returns the newest valid command, if any. Remembers STOP.
    pub fn poll(&mut self) -> Option<RunControl> {
        let mut last = None;
        while let Ok(Some(c)) = crate::ports::recv(&self.control) {
            if self.control_check.check(&c.header).is_err() {
                self.rejected += 1;
                continue;
            }
            self.control_check.accept(&c.header);
            if c.command == control_command::STOP {
                self.stop = true;
            }
            last = Some(c);
        }
        last
    }

    /// Whether the run should end: STOP received or SIGINT/SIGTERM.
    #[inline]
    pub fn should_stop(&self) -> bool {
        self.stop || signals::stop_requested()
    }

    /// After a completed run: waits (bounded) for STOP, so that what this process published
    /// last stays readable until the launcher has taken it.
    pub fn wait_for_stop(&mut self, timeout_s: f64) {
        let until = now_ns() + (timeout_s * 1e9) as u64;
        while !self.should_stop() && now_ns() < until {
            self.poll();
            nap(1_000_000);
        }
    }

    /// Announces READY and waits for START (or STOP / a signal / the timeout), napping
    /// between polls.
    pub fn ready_and_wait_for_start(&mut self, timeout_s: f64) -> StartOutcome {
        self.ready_and_wait_for_start_with(timeout_s, || nap(200_000))
    }

    /// [`Self::ready_and_wait_for_start`] with `idle` called between polls (it paces the
    /// wait: a drive bridge sends its keep-alive cycle there).
    pub fn ready_and_wait_for_start_with(&mut self, timeout_s: f64, mut idle: impl FnMut()) -> StartOutcome {
        self.announce(ProcessState::Ready, 0);
        let until = now_ns() + (timeout_s * 1e9) as u64;
        let mut last_announce = now_ns();
        loop {
            if let Some(c) = self.poll() {
                if c.command == control_command::START {
                    return StartOutcome::Start(if c.arg == 0 { now_ns() } else { c.arg });
                }
            }
            if self.should_stop() {
                return StartOutcome::Stopped;
            }
            let now = now_ns();
            if now > until {
                return StartOutcome::TimedOut;
            }
            // re-announce now and then: a launcher that subscribed late still hears it
            if now - last_announce > 50_000_000 {
                self.announce(ProcessState::Ready, 0);
                last_announce = now;
            }
            idle();
        }
    }
}
