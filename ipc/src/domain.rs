//! One iceoryx2 domain per stack prefix: its own config (`global.prefix` and root path),
//! so stacks never see each other's services or nodes, and dead-node cleanup that only
//! touches this stack.
//!
//! After a SIGKILL iceoryx2 leaves shared-memory files behind; they are removed by
//! iceoryx2's own dead-node cleanup ([`Domain::cleanup_dead_nodes`], which every process
//! runs when it starts), never by deleting files by hand (which breaks the services).

use iceoryx2::prelude::*;
use smiarc_contract::services::{check_prefix, ServiceNames};

/// Where a prefix's iceoryx2 files live (besides /dev/shm).
pub fn root_dir(prefix: &str) -> String {
    format!("/tmp/smiarc-iceoryx2/{prefix}/")
}

/// The isolated iceoryx2 configuration of a prefix.
pub fn config(prefix: &str) -> Result<Config, String> {
    check_prefix(prefix)?;
    let mut c = Config::default();
    c.global.prefix =
        FileName::new(format!("smiarc_{prefix}_").as_bytes()).map_err(|e| format!("prefix `{prefix}`: {e:?}"))?;
    c.global.set_root_path(
        &Path::new(root_dir(prefix).as_bytes()).map_err(|e| format!("root path for `{prefix}`: {e:?}"))?,
    );
    Ok(c)
}

/// A process's node in its stack's domain.
pub struct Domain {
    pub prefix: String,
    pub names: ServiceNames,
    pub config: Config,
    pub node: Node<ipc::Service>,
    /// What the cleanup before this node's creation found (a restart after a SIGKILL
    /// finds the killed stack's nodes here).
    pub cleaned_at_open: Cleanup,
}

/// What a dead-node cleanup found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Cleanup {
    pub dead_found: u32,
    pub removed: u32,
    pub alive: u32,
}

impl Domain {
    /// Creates the node `node_name` in the domain of `prefix`, after cleaning dead nodes.
    pub fn open(prefix: &str, node_name: &str) -> Result<Domain, String> {
        let config = config(prefix)?;
        let cleaned_at_open = cleanup_dead_nodes(&config).unwrap_or_default();
        let name = NodeName::new(node_name).map_err(|e| format!("node name `{node_name}`: {e:?}"))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| format!("cannot create iceoryx2 node `{node_name}` for prefix `{prefix}`: {e:?}"))?;
        crate::signals::install();
        Ok(Domain { prefix: prefix.to_string(), names: ServiceNames::new(prefix), config, node, cleaned_at_open })
    }

    /// Removes the stale resources of this domain's dead nodes.
    pub fn cleanup_dead_nodes(&self) -> Cleanup {
        cleanup_dead_nodes(&self.config).unwrap_or_default()
    }
}

/// Lists the nodes of a domain and removes the resources of the dead ones
/// (`DeadNodeView::try_remove_stale_resources`).
pub fn cleanup_dead_nodes(config: &Config) -> Result<Cleanup, String> {
    let mut c = Cleanup::default();
    Node::<ipc::Service>::list(config, |state| {
        match state {
            NodeState::Dead(view) => {
                c.dead_found += 1;
                // Err(ResourcesAlreadyCleanedUp) for half-created nodes: nothing left to remove
                let _ = view.try_remove_stale_resources();
                c.removed += 1;
            }
            NodeState::Alive(_) => c.alive += 1,
            _ => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| format!("cannot list nodes: {e:?}"))?;
    Ok(c)
}

/// Counts the live nodes of a domain (after cleaning dead ones).
pub fn live_nodes(prefix: &str) -> Result<u32, String> {
    let cfg = config(prefix)?;
    Ok(cleanup_dead_nodes(&cfg)?.alive)
}

/// Removes what a prefix leaves after every process of it has ended cleanly: the global
/// management segment in /dev/shm and the root folder. Does nothing while a node lives.
pub fn remove_leftovers(prefix: &str) -> Result<bool, String> {
    let cfg = config(prefix)?;
    let c = cleanup_dead_nodes(&cfg)?;
    if c.alive > 0 {
        return Ok(false);
    }
    // SAFETY: no node of this domain is alive (checked above); this only unlinks the
    // domain's management segment.
    unsafe {
        let _ = iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(&cfg);
    }
    let _ = std::fs::remove_dir_all(root_dir(prefix));
    Ok(true)
}
