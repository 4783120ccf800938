//! `smiarc run --live [ADDR:PORT]`: the run's streams served live over the Foxglove
//! WebSocket protocol with the official `foxglove` crate (0.30 serves it as subprotocol
//! `foxglove.sdk.v1`, the name the Foxglove app offers; `foxglove.websocket.v1`, the
//! protocol's older name, is not accepted by this crate version), so the Foxglove app can plot a running stack (*Open connection* → *Foxglove
//! WebSocket* → `ws://ADDR:PORT`).
//!
//! The server is the launcher's: it sees what the launcher receives anyway (the
//! controller's telemetry, the identifier's bounds, the processes' status) and adds no
//! subscriber to any loop service. The launcher keeps off the controller's core, and so do
//! the server's threads (a tokio runtime started by the crate, which inherits the
//! launcher's CPU mask): no live-view code runs on the real-time loop's core or thread.
//!
//! Channels and schemas are those of `run.mcap` ([`crate::record::mcap::Channel`]):
//! `/plant/sample`, `/controller/command`, `/controller/telemetry` (the sample and command
//! rebuilt from the telemetry, as in the recording), `/identifier/bounds`,
//! `/process/status`, each protobuf with the recording's `FileDescriptorSet`. The
//! per-period channels and the bounds are **decimated to at most [`MAX_RATE_HZ`]**: a
//! period is sent when it is at least 1 ms after the last one sent, both in plant time
//! (sample index) and in the stack's clock (the telemetry's stamp). Status messages are
//! all sent. Messages are encoded only while a client is subscribed.
//!
//! Log times are the messages' own CLOCK_MONOTONIC stamps moved to the Unix epoch (the
//! offset between the two clocks is read once, when the server starts).
//!
//! Built only with the cargo feature `live` (see README); without it `--live` is an error
//! that says how to build it.

mod error;
#[cfg(feature = "live")]
mod server;

pub use error::LiveError;

use smiarc_contract::messages::{Bounds, ProcessStatus, Telemetry};

/// The highest rate of each per-period channel, Hz.
pub const MAX_RATE_HZ: f64 = 1000.0;

/// The default address of `--live` without a value.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Sends a message every `min_k` samples and `min_ns` of clock at most.
#[derive(Debug, Clone, Copy)]
pub struct Decimator {
    min_k: u64,
    min_ns: u64,
    next_k: u64,
    next_ns: u64,
}

impl Decimator {
    /// At most `rate_hz` for a stream of period `period_s` (plant time) and in the clock.
    pub fn new(rate_hz: f64, period_s: f64) -> Self {
        let min_s = 1.0 / rate_hz;
        let min_k = if period_s > 0.0 { (min_s / period_s - 1e-9).ceil().max(1.0) as u64 } else { 1 };
        Decimator { min_k, min_ns: (min_s * 1e9) as u64, next_k: 0, next_ns: 0 }
    }

    /// Whether the message of sample `k` stamped `stamp_ns` goes out (and if so, the
    /// next one is due `min_k` samples and `min_ns` later).
    pub fn take(&mut self, k: u64, stamp_ns: u64) -> bool {
        if k < self.next_k || stamp_ns < self.next_ns {
            return false;
        }
        self.next_k = k + self.min_k;
        self.next_ns = stamp_ns + self.min_ns;
        true
    }
}

/// The live server of a run; it stops serving when dropped (nothing but an error
/// without the `live` feature).
pub struct Live {
    #[cfg(feature = "live")]
    inner: server::Server,
}

impl Live {
    /// Serves on `addr` (`HOST:PORT`; port 0 picks a free one) for a stack of control
    /// period `period_s` (the bounds' `sample_k` counts the same periods).
    pub fn start(addr: &str, period_s: f64) -> Result<Self, LiveError> {
        #[cfg(feature = "live")]
        {
            Ok(Live { inner: server::Server::start(addr, period_s)? })
        }
        #[cfg(not(feature = "live"))]
        {
            let _ = (addr, period_s);
            Err(LiveError::NotBuilt)
        }
    }

    /// `ws://HOST:PORT` of the server (the port it bound).
    pub fn url(&self) -> String {
        #[cfg(feature = "live")]
        {
            self.inner.url()
        }
        #[cfg(not(feature = "live"))]
        {
            String::new()
        }
    }

    /// One telemetry message (already validated by the launcher).
    #[inline]
    pub fn telemetry(&mut self, t: &Telemetry) {
        #[cfg(feature = "live")]
        self.inner.telemetry(t);
        #[cfg(not(feature = "live"))]
        let _ = t;
    }

    pub fn bounds(&mut self, b: &Bounds) {
        #[cfg(feature = "live")]
        self.inner.bounds(b);
        #[cfg(not(feature = "live"))]
        let _ = b;
    }

    pub fn status(&mut self, s: &ProcessStatus) {
        #[cfg(feature = "live")]
        self.inner.status(s);
        #[cfg(not(feature = "live"))]
        let _ = s;
    }
}

#[cfg(test)]
mod tests {
    use super::Decimator;

    #[test]
    fn decimation_keeps_at_most_one_message_per_millisecond() {
        // 10 kHz stream, stamps 100 µs apart: every 10th sample
        let mut d = Decimator::new(1000.0, 1e-4);
        let kept: Vec<u64> = (0..100u64).filter(|&k| d.take(k, 1_000 + k * 100_000)).collect();
        assert_eq!(kept, (0..100).step_by(10).collect::<Vec<_>>());
        // a clock that runs faster than plant time (lock-step): the clock decides
        let mut d = Decimator::new(1000.0, 1e-4);
        let kept = (0..1000u64).filter(|&k| d.take(k, k * 10_000)).count();
        assert_eq!(kept, 10);
        // a stream slower than the limit: all of it
        let mut d = Decimator::new(1000.0, 2e-3);
        assert!((0..50u64).all(|k| d.take(k, k * 2_000_000)));
    }
}
