//! Why `smiarc run --live` could not serve.

/// What the live Foxglove server failed on (each message starts with the flag).
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("--live: `{addr}` is not HOST:PORT (e.g. {})", super::DEFAULT_ADDR)]
    BadAddr { addr: String },
    #[cfg(feature = "live")]
    #[error("--live: channel {topic}: {source}")]
    Channel { topic: String, source: foxglove::FoxgloveError },
    #[cfg(feature = "live")]
    #[error("--live: cannot serve on {addr}: {source}")]
    Serve { addr: String, source: foxglove::FoxgloveError },
    #[error(
        "--live: this smiarc was built without the Foxglove server; build it with `cargo build --release --features live`"
    )]
    NotBuilt,
}
