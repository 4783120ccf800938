//! The bridges' Zenoh sender: every put happens on a thread of its own, never on the
//! thread that drains iceoryx2. A reliable Zenoh put with congestion control *block* waits
//! while Zenoh's transmit queue is full (a slow or absent link, the peer's receive side
//! holding back); on the draining thread that wait let the stack's 0.5 s sample buffer
//! overflow (issue 13: 14-30 % of the samples lost in 10 s runs). Now the draining thread
//! hands each message to a bounded queue ([`QUEUE`] messages, seconds of batches) and goes
//! on; only a queue still full after that long drops a message, counted and reported, and
//! the envelope sequence numbers make it a gap the far side counts too.

use crate::zio::{self, ZPub};
use crossbeam_channel::{bounded, Receiver, Sender, TrySendError};
use smiarc_ipc::clock::now_ns;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Arc;
use std::thread::JoinHandle;

/// Messages the queue holds: at one sample envelope per 5 ms about 5 s of samples, beyond
/// a 1 s outage with room for heartbeats, control and health.
pub const QUEUE: usize = 1024;

/// What the sender thread did, read by the draining thread for its counters.
#[derive(Debug, Default)]
pub struct Sent {
    /// Messages put.
    pub puts: AtomicU64,
    /// Samples in the sample envelopes put.
    pub samples: AtomicU64,
    /// Sample envelopes put.
    pub batches: AtomicU64,
    /// Puts Zenoh refused.
    pub failures: AtomicU64,
    /// Longest single put, µs (a put waits while Zenoh's queue is full).
    pub longest_put_us: AtomicU64,
}

/// One message for a publisher of the outbox, by index ([`Outbox::new`]'s order), with the
/// samples it carries (0: not a sample envelope).
struct Msg {
    lane: usize,
    samples: u64,
    bytes: Vec<u8>,
}

/// The draining thread's end of the sender.
pub struct Outbox {
    tx: Option<Sender<Msg>>,
    pub sent: Arc<Sent>,
    thread: Option<JoinHandle<()>>,
}

/// Why a message did not go into the queue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    /// The queue is full (the sender thread has waited on Zenoh for seconds).
    Full,
    /// The sender thread is gone.
    Closed,
}

impl Outbox {
    /// Starts the sender thread with these publishers (a message names one by its index).
    pub fn new(publishers: Vec<ZPub>) -> Result<Outbox, crate::RemoteError> {
        let (tx, rx) = bounded::<Msg>(QUEUE);
        let sent = Arc::new(Sent::default());
        let s = sent.clone();
        let thread = std::thread::Builder::new()
            .name("zenoh-out".into())
            .spawn(move || send_all(&publishers, &rx, &s))
            .map_err(|e| crate::RemoteError::io("cannot start the zenoh sender thread", e))?;
        Ok(Outbox { tx: Some(tx), sent, thread: Some(thread) })
    }

    /// Queues `bytes` for publisher `lane`; never waits.
    pub fn put(&self, lane: usize, samples: u64, bytes: Vec<u8>) -> Result<(), Refused> {
        let Some(tx) = &self.tx else { return Err(Refused::Closed) };
        tx.try_send(Msg { lane, samples, bytes }).map_err(|e| match e {
            TrySendError::Full(_) => Refused::Full,
            TrySendError::Disconnected(_) => Refused::Closed,
        })
    }

    /// Messages waiting in the queue.
    pub fn backlog(&self) -> usize {
        self.tx.as_ref().map_or(0, |t| t.len())
    }

    /// Closes the queue and waits up to `timeout_ns` for what is queued to be put; true if
    /// everything went.
    pub fn close(&mut self, timeout_ns: u64) -> bool {
        self.tx = None;
        let until = now_ns() + timeout_ns;
        while self.thread.as_ref().is_some_and(|t| !t.is_finished()) && now_ns() < until {
            smiarc_ipc::clock::nap(2_000_000);
        }
        match self.thread.take() {
            Some(t) if t.is_finished() => t.join().is_ok(),
            // still waiting on Zenoh: left to end with the process
            Some(_) => false,
            None => true,
        }
    }
}

impl Drop for Outbox {
    fn drop(&mut self) {
        self.close(1_000_000_000);
    }
}

/// The sender thread: puts each message in order until the queue closes.
fn send_all(publishers: &[ZPub], rx: &Receiver<Msg>, s: &Sent) {
    for m in rx.iter() {
        let Some(p) = publishers.get(m.lane) else {
            s.failures.fetch_add(1, Relaxed);
            continue;
        };
        let t0 = now_ns();
        let ok = zio::put(p, m.bytes);
        s.longest_put_us.fetch_max(now_ns().saturating_sub(t0) / 1000, Relaxed);
        if !ok {
            s.failures.fetch_add(1, Relaxed);
            continue;
        }
        s.puts.fetch_add(1, Relaxed);
        if m.samples > 0 {
            s.batches.fetch_add(1, Relaxed);
            s.samples.fetch_add(m.samples, Relaxed);
        }
    }
}
