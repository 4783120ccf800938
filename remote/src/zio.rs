//! Zenoh publishers and subscribers as the bridges use them: reliable (TCP, congestion
//! control *block*: a full queue holds the sender back rather than dropping), express
//! (sent at once: the bridge batches samples itself), and subscribers polled without
//! blocking from the bridge's loop.

use zenoh::handlers::FifoChannelHandler;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

pub type ZPub = zenoh::pubsub::Publisher<'static>;
pub type ZSub = zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>;

/// Subscriber queue, messages: room for a 1 s outage's backlog of sample envelopes.
pub const SUB_QUEUE: usize = 4096;

/// A reliable, express publisher on `key` at `priority`.
pub fn publisher(s: &Session, key: &str, priority: Priority) -> Result<ZPub, crate::RemoteError> {
    s.declare_publisher(key.to_string())
        .congestion_control(CongestionControl::Block)
        .priority(priority)
        .express(true)
        .wait()
        .map_err(|e| crate::RemoteError::zenoh(format!("cannot declare the zenoh publisher `{key}`"), e))
}

/// A subscriber on `key` with a FIFO of [`SUB_QUEUE`] (when full, Zenoh holds the link
/// back: nothing is dropped).
pub fn subscriber(s: &Session, key: &str) -> Result<ZSub, crate::RemoteError> {
    s.declare_subscriber(key.to_string())
        .with(zenoh::handlers::FifoChannel::new(SUB_QUEUE))
        .wait()
        .map_err(|e| crate::RemoteError::zenoh(format!("cannot declare the zenoh subscriber `{key}`"), e))
}

/// Puts `bytes`; false if Zenoh refused.
pub fn put(p: &ZPub, bytes: Vec<u8>) -> bool {
    p.put(bytes).wait().is_ok()
}

/// The next message waiting, if any.
pub fn next(s: &ZSub) -> Option<Vec<u8>> {
    s.try_recv().ok().flatten().map(|m| m.payload().to_bytes().into_owned())
}

/// The next message waiting, with its key.
pub fn next_keyed(s: &ZSub) -> Option<(String, Vec<u8>)> {
    s.try_recv().ok().flatten().map(|m| (m.key_expr().as_str().to_string(), m.payload().to_bytes().into_owned()))
}
