//! What can go wrong in a bridge or a remote watch, each failure with what it was doing.

use smiarc_contract::ConfigError;
use smiarc_ipc::IpcError;

/// A bridge's (or a remote monitor's) failure to start or to go on.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// A Zenoh call failed: opening the session, declaring a key expression, a query.
    #[error("{what}: {source}")]
    Zenoh { what: String, source: zenoh::Error },
    /// A Zenoh configuration key was refused.
    #[error("zenoh configuration `{key}` = {value}: {source}")]
    Config { key: String, value: String, source: zenoh::Error },
    /// The stack's own iceoryx2 services (this host's side of the bridge).
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The scenario the stack side sent does not load.
    #[error("the stack's scenario: {0}")]
    Scenario(#[from] ConfigError),
    /// A file, a thread or a process of the bridge's own.
    #[error("{what}: {source}")]
    Io { what: String, source: std::io::Error },
    /// The identifier could not be started.
    #[error(transparent)]
    Launch(#[from] smiarc_ipc::launch::LaunchError),
    /// No stack side answered the run query in time.
    #[error("no stack answered on `{key}` within {wait_s} s")]
    NoStack { key: String, wait_s: f64 },
    /// A message from the far side that does not decode.
    #[error("{what}: {detail}")]
    Message { what: &'static str, detail: String },
}

impl RemoteError {
    /// A failed Zenoh call, with what it was doing.
    pub fn zenoh(what: impl Into<String>, source: zenoh::Error) -> Self {
        RemoteError::Zenoh { what: what.into(), source }
    }

    /// A failed file, thread or process call, with what it was doing.
    pub fn io(what: impl Into<String>, source: std::io::Error) -> Self {
        RemoteError::Io { what: what.into(), source }
    }
}
