//! The errors of the process shell: one enum, [`IpcError`], whose variants name what
//! could not be opened (the prefix, the node, the service, the port) and keep iceoryx2's
//! own error as its `Debug` text (iceoryx2's error types differ per builder and are not
//! all `std::error::Error`). `Display` gives the line a user reads.

use crate::prefix_lock::LockError;
use smiarc_contract::services::PrefixError;

/// Which kind of port could not be made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PortKind {
    Publisher,
    Subscriber,
    Notifier,
    Listener,
}

impl std::fmt::Display for PortKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PortKind::Publisher => "publisher",
            PortKind::Subscriber => "subscriber",
            PortKind::Notifier => "notifier",
            PortKind::Listener => "listener",
        })
    }
}

/// Why the shell could not open a domain, a service or a port, or claim a prefix.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IpcError {
    /// The prefix is not a valid stack prefix.
    #[error(transparent)]
    Prefix(#[from] PrefixError),
    /// iceoryx2 refused a name (`what`: "prefix", "root path for", "node name", "service name").
    #[error("{what} `{name}`: {detail}")]
    Name { what: &'static str, name: String, detail: String },
    /// The node could not be created.
    #[error("cannot create iceoryx2 node `{node}` for prefix `{prefix}`: {detail}")]
    Node { node: String, prefix: String, detail: String },
    /// The domain's nodes could not be listed.
    #[error("cannot list nodes: {detail}")]
    ListNodes { detail: String },
    /// A publish/subscribe service could not be opened or created (after the retries).
    #[error("cannot open service `{service}`: {detail}")]
    Service { service: String, detail: String },
    /// An event service could not be opened or created (after the retries).
    #[error("cannot open event service `{service}`: {detail}")]
    EventService { service: String, detail: String },
    /// A port of a service could not be made.
    #[error("cannot create {port} on `{service}`: {detail}")]
    Port { port: PortKind, service: String, detail: String },
    /// Another launcher holds the prefix's lock, or its file could not be made.
    #[error("prefix `{prefix}` is {lock}")]
    PrefixLocked { prefix: String, lock: LockError },
    /// Processes of a stack started by hand use the prefix (their PIDs, from /proc).
    #[error("prefix `{prefix}` is in use by {}", in_use_by(pids))]
    PrefixInUse { prefix: String, pids: Vec<u32> },
}

fn in_use_by(pids: &[u32]) -> String {
    match pids.first() {
        Some(p) => format!("PID {p}"),
        None => "live processes".into(),
    }
}

impl IpcError {
    /// iceoryx2 refused `name` as a `what`.
    pub fn name(what: &'static str, name: &str, e: impl std::fmt::Debug) -> IpcError {
        IpcError::Name { what, name: name.into(), detail: format!("{e:?}") }
    }

    /// A `port` of `service` could not be made.
    pub fn port(port: PortKind, service: &impl std::fmt::Display, e: impl std::fmt::Debug) -> IpcError {
        IpcError::Port { port, service: service.to_string(), detail: format!("{e:?}") }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_what_failed() {
        let e = IpcError::port(PortKind::Subscriber, &"p/status", "ExceedsMaxSupportedSubscribers");
        assert_eq!(e.to_string(), "cannot create subscriber on `p/status`: \"ExceedsMaxSupportedSubscribers\"");
        let e = IpcError::PrefixInUse { prefix: "s".into(), pids: vec![42, 43] };
        assert_eq!(e.to_string(), "prefix `s` is in use by PID 42");
        let e = IpcError::PrefixLocked { prefix: "s".into(), lock: LockError::Held { pid: Some(7) } };
        assert_eq!(e.to_string(), "prefix `s` is in use by PID 7");
        let e = IpcError::from(smiarc_contract::services::check_prefix("a/b").unwrap_err());
        assert!(matches!(e, IpcError::Prefix(PrefixError::Character { found: '/', .. })), "{e:?}");
        assert_eq!(e.to_string(), "prefix `a/b` may only hold letters, digits, `_` and `-` (found `/`)");
    }
}
