//! Zenoh key expressions, all named from the stack's prefix, one source of truth as
//! `contract::services` is for the iceoryx2 services (docs/distributed.md has the table).
//!
//! | key | from → to | payload | rate (paper scenario) |
//! |---|---|---|---|
//! | `smiarc/<prefix>/sample` | stack → identifier host | [`PlantSample`] batches | one per ≤ 5 ms and at each SMI instant |
//! | `smiarc/<prefix>/control` | stack → identifier host | [`RunControl`] | START, STOP |
//! | `smiarc/<prefix>/bounds` | identifier host → stack | [`Bounds`] | 50 Hz |
//! | `smiarc/<prefix>/status` | identifier host → stack | [`ProcessStatus`] (the identifier's) | on change, ~20 Hz before START |
//! | `smiarc/<prefix>/health` | stack → monitors | [`StackHealth`] | ~10 Hz |
//! | `smiarc/<prefix>/link/<side>` | each bridge → the other | JSON heartbeat with counters | 20 Hz |
//! | `smiarc/<prefix>/run` | queryable on the stack's bridge | JSON run id + scenario | on request |
//! | `smiarc/<prefix>/report/identifier` | identifier host → stack | the identifier's `identifier.json` | once, at the end |
//!
//! `<prefix>` is the stack's (the launcher's) prefix, also on the identifier host, whose
//! own iceoryx2 prefix is another: Zenoh names the stack, iceoryx2 the local domain.
//!
//! [`PlantSample`]: smiarc_contract::messages::PlantSample
//! [`RunControl`]: smiarc_contract::messages::RunControl
//! [`Bounds`]: smiarc_contract::messages::Bounds
//! [`ProcessStatus`]: smiarc_contract::messages::ProcessStatus
//! [`StackHealth`]: smiarc_contract::health::StackHealth

/// The root of every key.
pub const ROOT: &str = "smiarc";

/// The key expressions of one stack.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    pub sample: String,
    pub control: String,
    pub bounds: String,
    pub status: String,
    pub health: String,
    pub link_stack: String,
    pub link_identifier: String,
    pub run: String,
    pub report_identifier: String,
}

impl Keys {
    pub fn new(prefix: &str) -> Keys {
        let k = |s: &str| format!("{ROOT}/{prefix}/{s}");
        Keys {
            sample: k("sample"),
            control: k("control"),
            bounds: k("bounds"),
            status: k("status"),
            health: k("health"),
            link_stack: k("link/stack"),
            link_identifier: k("link/identifier"),
            run: k("run"),
            report_identifier: k("report/identifier"),
        }
    }
}

/// Every stack's health (what a remote monitor subscribes to).
pub fn all_health() -> String {
    format!("{ROOT}/*/health")
}

/// The prefix a health key names (`smiarc/<prefix>/health`).
pub fn prefix_of_health(key: &str) -> Option<&str> {
    let rest = key.strip_prefix(ROOT)?.strip_prefix('/')?;
    rest.strip_suffix("/health").filter(|p| !p.is_empty() && !p.contains('/'))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_derive_from_the_prefix() {
        let k = Keys::new("axis1");
        assert_eq!(k.sample, "smiarc/axis1/sample");
        assert_eq!(k.link_identifier, "smiarc/axis1/link/identifier");
        assert_ne!(Keys::new("a").bounds, Keys::new("b").bounds);
        assert_eq!(prefix_of_health("smiarc/axis1/health"), Some("axis1"));
        assert_eq!(prefix_of_health("smiarc/a/b/health"), None);
        assert_eq!(prefix_of_health("other/axis1/health"), None);
    }
}
