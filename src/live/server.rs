//! The Foxglove WebSocket server of `--live` (module docs: [`super`]).

use super::{Decimator, LiveError, MAX_RATE_HZ};
use crate::record::encode::Encoding;
use crate::record::mcap::Channel;
use crate::record::schema::Recorded;
use crate::record::stack::{command_of, sample_of};
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};
use smiarc_contract::messages::{Bounds, ProcessStatus, Telemetry};
use std::sync::Arc;

/// The channels served: those of a `run` recording but the launcher's events.
const CHANNELS: [Channel; 5] =
    [Channel::Sample, Channel::Command, Channel::Telemetry, Channel::Bounds, Channel::Status];

/// Stops serving when dropped (clients see the connection close).
pub struct Server {
    /// None once stopped.
    handle: Option<WebSocketServerHandle>,
    host: String,
    /// Kept alive: the channels belong to it.
    _ctx: Arc<Context>,
    channels: Vec<Arc<RawChannel>>,
    periods: Decimator,
    bounds: Decimator,
    /// Unix-epoch ns less CLOCK_MONOTONIC ns.
    epoch_offset_ns: u64,
    buf: Vec<u8>,
}

/// `HOST:PORT` → (host, port); the error names the flag.
fn parse_addr(addr: &str) -> Result<(String, u16), LiveError> {
    let bad = || LiveError::BadAddr { addr: addr.into() };
    let (host, port) = addr.rsplit_once(':').ok_or_else(bad)?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() {
        return Err(bad());
    }
    Ok((host.to_string(), port.parse().map_err(|_| bad())?))
}

fn epoch_offset_ns() -> u64 {
    let unix = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as u64);
    unix.unwrap_or(0).saturating_sub(smiarc_ipc::clock::now_ns())
}

impl Server {
    pub fn start(addr: &str, period_s: f64) -> Result<Self, LiveError> {
        let (host, port) = parse_addr(addr)?;
        let ctx = Context::new();
        let (_, schema_encoding) = Encoding::Protobuf.names();
        let mut channels = Vec::with_capacity(CHANNELS.len());
        for c in CHANNELS {
            let schema = Schema::new(c.schema_name(), schema_encoding, c.schema(Encoding::Protobuf));
            let ch = ctx
                .channel_builder(c.topic())
                .message_encoding("protobuf")
                .schema(schema)
                .build_raw()
                .map_err(|source| LiveError::Channel { topic: c.topic().into(), source })?;
            channels.push(ch);
        }
        let handle = WebSocketServer::new()
            .name("smiarc")
            .context(&ctx)
            .bind(host.clone(), port)
            .start_blocking()
            .map_err(|source| LiveError::Serve { addr: addr.into(), source })?;
        Ok(Server {
            handle: Some(handle),
            host,
            _ctx: ctx,
            channels,
            periods: Decimator::new(MAX_RATE_HZ, period_s),
            bounds: Decimator::new(MAX_RATE_HZ, period_s),
            epoch_offset_ns: epoch_offset_ns(),
            buf: Vec::with_capacity(1024),
        })
    }

    pub fn url(&self) -> String {
        let host = if self.host.contains(':') { format!("[{}]", self.host) } else { self.host.clone() };
        format!("ws://{host}:{}", self.handle.as_ref().map_or(0, |h| h.port()))
    }

    /// Encodes and sends `m` on `channels[i]` if a client is subscribed to it.
    fn send<T: Recorded>(&mut self, i: usize, m: &T, stamp_ns: u64) {
        let ch = &self.channels[i];
        if !ch.has_sinks() {
            return;
        }
        Encoding::Protobuf.encode(m, &mut self.buf);
        let log_time = stamp_ns.saturating_add(self.epoch_offset_ns);
        ch.log_with_meta(&self.buf, PartialMetadata { log_time: Some(log_time) });
    }

    pub fn telemetry(&mut self, t: &Telemetry) {
        if !self.periods.take(t.sample_k, t.header.stamp_ns) {
            return;
        }
        let stamp = t.header.stamp_ns;
        self.send(0, &sample_of(t), stamp);
        self.send(1, &command_of(t), stamp);
        self.send(2, t, stamp);
    }

    pub fn bounds(&mut self, b: &Bounds) {
        if self.bounds.take(b.sample_k, b.header.stamp_ns) {
            self.send(3, b, b.header.stamp_ns);
        }
    }

    pub fn status(&mut self, s: &ProcessStatus) {
        self.send(4, s, s.header.stamp_ns);
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if let Some(h) = self.handle.take() {
            h.stop().wait_blocking();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::parse_addr;

    #[test]
    fn addresses_are_host_and_port() {
        assert_eq!(parse_addr("127.0.0.1:8765").unwrap(), ("127.0.0.1".into(), 8765));
        assert_eq!(parse_addr("[::1]:0").unwrap(), ("::1".into(), 0));
        for bad in ["8765", ":8765", "localhost:http", "127.0.0.1:70000"] {
            assert!(parse_addr(bad).unwrap_err().to_string().starts_with("--live: `"), "{bad}");
        }
    }
}
