//! Why `smiarc top` could not watch a stack.

use smiarc_ipc::IpcError;

/// What `smiarc top` failed on.
#[derive(Debug, thiserror::Error)]
pub enum TopError {
    /// No `--prefix` and no stack running.
    #[error("no running stack found (start one with `smiarc run`, or pass --prefix)")]
    NoStack,
    /// No `--prefix` and more than one stack running.
    #[error("several stacks run: {}; pass --prefix NAME", .0.join(", "))]
    SeveralStacks(Vec<String>),
    /// The stack's domain or its health service could not be opened.
    #[error(transparent)]
    Attach(#[from] IpcError),
    /// `--once`: nothing arrived in time.
    #[error("no health message from stack `{prefix}` within {wait_s} s")]
    NoHealth { prefix: String, wait_s: f64 },
    /// The Zenoh session of `--zenoh-connect`, `--zenoh-listen` or `--zenoh-scout` failed.
    #[error(transparent)]
    Remote(#[from] smiarc_remote::RemoteError),
    /// Over Zenoh, no stack seen in time (no `--prefix`).
    #[error("no stack seen over zenoh within {wait_s} s (pass --prefix to wait for one)")]
    NoRemoteStack { wait_s: f64 },
    /// Over Zenoh, nothing from the stack `--prefix` names in time.
    #[error("no health message from stack `{prefix}` over zenoh within {wait_s} s")]
    NoRemoteHealth { prefix: String, wait_s: f64 },
    /// `--prefix` names a prefix on which no stack runs (`--once`: nothing to read).
    #[error("no stack runs on prefix `{0}` (`smiarc top` without --prefix lists the running ones)")]
    NotRunning(String),
    /// The live view without a terminal to draw on.
    #[error("the live view needs a terminal (stdout is not one); for one snapshot: smiarc top --once [--json]")]
    NoTerminal,
    /// The terminal refused a read or a draw.
    #[error("terminal: {0}")]
    Terminal(#[from] std::io::Error),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_say_what_to_do() {
        assert!(TopError::NoStack.to_string().contains("pass --prefix"));
        let e = TopError::SeveralStacks(vec!["a".into(), "b".into()]);
        assert_eq!(e.to_string(), "several stacks run: a, b; pass --prefix NAME");
        let e = TopError::NoHealth { prefix: "s".into(), wait_s: 2.0 };
        assert_eq!(e.to_string(), "no health message from stack `s` within 2 s");
        assert!(TopError::NoTerminal.to_string().contains("--once"));
        assert!(TopError::NotRunning("x".into()).to_string().contains("prefix `x`"));
    }
}
