//! The link between the two bridges, watched from both ends: each sends a heartbeat
//! ([`Heartbeat`], JSON, every [`HEARTBEAT_MS`]) with its counters, and each reports the
//! other side silent after [`LinkWatch::timeout_ns`] without any message from it (a link
//! down, a peer killed), and back when a message comes again. Zenoh's own session lease
//! (10 s) is far longer than the outages a control stack must report: the bridges do not
//! wait for it.

use serde::{Deserialize, Serialize};

/// Heartbeat period, ms.
pub const HEARTBEAT_MS: u64 = 50;

/// What a bridge tells the other side about itself.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Heartbeat {
    /// `stack` or `identifier`.
    pub side: String,
    /// The run this bridge serves.
    pub run_id: u64,
    /// Per sender, +1 per heartbeat.
    pub seq: u64,
    /// The bridge's counters so far.
    pub counters: Counters,
    /// The bridge's events so far (the far side's reach the run's summary this way).
    pub events: Vec<String>,
}

/// A bridge's counters (both sides use the ones that apply to them).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct Counters {
    /// Samples taken from iceoryx2 (stack side) or from Zenoh (identifier side).
    pub samples_in: u64,
    /// Samples put on Zenoh (stack side) or published into iceoryx2 (identifier side).
    pub samples_out: u64,
    /// Sample envelopes sent / received.
    pub batches: u64,
    /// Gaps in the envelopes' sequence numbers (identifier side): envelopes lost.
    pub batches_lost: u64,
    /// Gaps in k: samples that never reached this bridge (the stack side's own iceoryx2
    /// input overflowing, or lost envelopes).
    pub samples_lost: u64,
    pub bounds_in: u64,
    pub bounds_out: u64,
    /// Gaps in the bounds' sequence numbers (stack side).
    pub bounds_lost: u64,
    /// The sample index of the last bounds forwarded (stack side).
    pub last_bounds_k: u64,
    pub status_forwarded: u64,
    pub control_forwarded: u64,
    pub health_forwarded: u64,
    /// Envelopes or heartbeats that failed to decode (wrong magic, size, kind).
    pub rejected: u64,
    /// Messages of another run id, ignored.
    pub foreign_run: u64,
    /// Puts Zenoh refused.
    pub put_failures: u64,
    /// Times the other side fell silent.
    pub link_outages: u64,
    /// Longest silence of the other side, ms.
    pub longest_outage_ms: f64,
    /// Identifier (re)starts by the identifier side's bridge.
    pub identifier_starts: u64,
    /// Sample envelopes, and their samples, dropped because the sender's queue was full
    /// (Zenoh held every put back for seconds; [`crate::outbox`]): gaps for the far side.
    pub batches_dropped: u64,
    pub samples_dropped: u64,
    /// Most messages waiting for the Zenoh sender thread at once.
    pub max_backlog: u64,
    /// Longest single Zenoh put, ms (on the sender thread: it waits while Zenoh's queue
    /// is full).
    pub longest_put_ms: f64,
    /// Longest pass of the thread that drains iceoryx2, ms (what a stall of the bridge
    /// itself would show).
    pub longest_pass_ms: f64,
    /// Passes over 50 ms, and in them how often the thread was preempted (waited for a
    /// core: the host's load) or blocked (waited in a call), from getrusage(2).
    pub slow_passes: u64,
    pub slow_pass_preempted: u64,
    pub slow_pass_blocked: u64,
}

/// This thread's context switches so far: (voluntary, involuntary) (getrusage(2)).
pub fn thread_switches() -> (u64, u64) {
    // SAFETY: getrusage fills the struct it is given; RUSAGE_THREAD is this thread.
    let mut r: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut r) };
    (r.ru_nvcsw as u64, r.ru_nivcsw as u64)
}

/// A pass over 50 ms is slow.
const SLOW_PASS_NS: u64 = 50_000_000;

impl Counters {
    /// Counts a change of the link: an outage when it goes down, its length when it is
    /// back.
    pub fn link_change(&mut self, ch: LinkChange) {
        match ch {
            LinkChange::Joined => {}
            LinkChange::Down { .. } => self.link_outages += 1,
            LinkChange::Up { outage_ms } => self.longest_outage_ms = self.longest_outage_ms.max(outage_ms),
        }
    }

    /// A pass of the draining loop that began at `started` (with `at_start` switches)
    /// ended: its length, and for a slow one how its thread lost the time.
    pub fn pass_done(&mut self, started: u64, at_start: (u64, u64)) {
        let ns = smiarc_ipc::clock::now_ns().saturating_sub(started);
        self.longest_pass_ms = self.longest_pass_ms.max(ns as f64 / 1e6);
        if ns < SLOW_PASS_NS {
            return;
        }
        let now = thread_switches();
        self.slow_passes += 1;
        self.slow_pass_blocked += now.0.saturating_sub(at_start.0);
        self.slow_pass_preempted += now.1.saturating_sub(at_start.1);
    }
}

/// Watches the other side: silent or heard from.
#[derive(Debug, Clone)]
pub struct LinkWatch {
    pub timeout_ns: u64,
    last_heard_ns: Option<u64>,
    down_since_ns: Option<u64>,
}

/// A change of the link's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkChange {
    /// First message from the other side.
    Joined,
    /// Nothing for longer than the timeout (since `silent_ms` before now).
    Down { silent_ms: f64 },
    /// Heard again after `outage_ms` of silence.
    Up { outage_ms: f64 },
}

impl LinkWatch {
    pub fn new(timeout_ns: u64) -> Self {
        LinkWatch { timeout_ns, last_heard_ns: None, down_since_ns: None }
    }

    /// A message from the other side arrived at `now`.
    pub fn heard(&mut self, now: u64) -> Option<LinkChange> {
        let first = self.last_heard_ns.is_none();
        let change = match self.down_since_ns.take() {
            Some(since) => Some(LinkChange::Up { outage_ms: now.saturating_sub(since) as f64 / 1e6 }),
            None if first => Some(LinkChange::Joined),
            None => None,
        };
        self.last_heard_ns = Some(now);
        change
    }

    /// The time check: reports the other side down once it was silent too long.
    pub fn tick(&mut self, now: u64) -> Option<LinkChange> {
        let last = self.last_heard_ns?;
        if self.down_since_ns.is_none() && now.saturating_sub(last) > self.timeout_ns {
            self.down_since_ns = Some(last);
            return Some(LinkChange::Down { silent_ms: now.saturating_sub(last) as f64 / 1e6 });
        }
        None
    }

    pub fn is_down(&self) -> bool {
        self.down_since_ns.is_some()
    }

    pub fn ever_heard(&self) -> bool {
        self.last_heard_ns.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_outage_is_reported_down_then_up_with_its_length() {
        let ms = 1_000_000u64;
        let mut w = LinkWatch::new(300 * ms);
        assert_eq!(w.tick(10 * ms), None, "nothing heard yet: no outage");
        assert_eq!(w.heard(100 * ms), Some(LinkChange::Joined));
        assert_eq!(w.heard(150 * ms), None);
        assert_eq!(w.tick(400 * ms), None);
        assert_eq!(w.tick(451 * ms), Some(LinkChange::Down { silent_ms: 301.0 }));
        assert!(w.is_down());
        assert_eq!(w.tick(900 * ms), None, "reported once");
        assert_eq!(w.heard(1150 * ms), Some(LinkChange::Up { outage_ms: 1000.0 }));
        assert!(!w.is_down());
    }
}
