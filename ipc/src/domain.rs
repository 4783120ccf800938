//! One iceoryx2 domain per stack prefix: its own config (`global.prefix` and root path),
//! so stacks never see each other's services or nodes, and dead-node cleanup that only
//! touches this stack.
//!
//! After a SIGKILL iceoryx2 leaves shared-memory files behind; they are removed by
//! iceoryx2's own dead-node cleanup ([`Domain::cleanup_dead_nodes`], which every process
//! runs when it starts), never by deleting files by hand (which breaks the services).

use crate::error::IpcError;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use smiarc_contract::services::{check_prefix, ServiceNames};

/// Where a prefix's iceoryx2 files live (besides /dev/shm).
pub fn root_dir(prefix: &str) -> String {
    format!("/tmp/smiarc-iceoryx2/{prefix}/")
}

/// Connections a subscriber keeps after their publisher left with samples unread
/// (iceoryx2's `defaults.publish_subscribe.subscriber_expired_connection_buffer`, 128 by
/// default). Every `receive()` scans this many slots besides the `max_publishers` live
/// ones: with 4, an empty poll takes 186 instead of 1 054 instructions (docs/performance.md).
/// A stack has at most [`crate::ports::MAX_PUBLISHERS`] publishers per service, so at most
/// that many can expire at once; iceoryx2 raises it to `subscriber_max_borrowed_samples`
/// (4) where that is larger.
pub const EXPIRED_CONNECTION_BUFFER: usize = 4;

/// The isolated iceoryx2 configuration of a prefix.
pub fn config(prefix: &str) -> Result<Config, IpcError> {
    check_prefix(prefix)?;
    let mut c = Config::default();
    c.defaults.publish_subscribe.subscriber_expired_connection_buffer = EXPIRED_CONNECTION_BUFFER;
    c.global.prefix =
        FileName::new(format!("smiarc_{prefix}_").as_bytes()).map_err(|e| IpcError::name("prefix", prefix, e))?;
    c.global.set_root_path(
        &Path::new(root_dir(prefix).as_bytes()).map_err(|e| IpcError::name("root path for", prefix, e))?,
    );
    set_global_config(&c);
    Ok(c)
}

/// Sets iceoryx2's process-wide configuration, once, to the first domain's `c`.
///
/// iceoryx2 falls back to `Config::global_config()` where it has no config of its own (the
/// dead-node cleanup of a node whose details cannot be read, e.g. one half created or half
/// removed). Left unset, that call looks for `config/iceoryx2.toml`, the user's and the
/// system's config files, and warns "No config file was loaded" on stderr (into every
/// child's log). iceoryx2 sets it only from a file: `c` goes through a file of this
/// process's own, removed at once. Should that file fail, nothing else changes (the
/// warning may then come, as before).
fn set_global_config(c: &Config) {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let Ok(text) = toml::to_string(c) else { return };
        let file = std::env::temp_dir().join(format!("smiarc-iceoryx2-{}.toml", std::process::id()));
        if std::fs::write(&file, text).is_err() {
            return;
        }
        if let Ok(path) = FilePath::new(file.as_os_str().as_encoded_bytes()) {
            let _ = Config::setup_global_config_from_file(&path);
        }
        let _ = std::fs::remove_file(&file);
    });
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
    pub fn open(prefix: &str, node_name: &str) -> Result<Domain, IpcError> {
        let config = config(prefix)?;
        let cleaned_at_open = cleanup_dead_nodes(&config).unwrap_or_default();
        let name = NodeName::new(node_name).map_err(|e| IpcError::name("node name", node_name, e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| IpcError::Node { node: node_name.into(), prefix: prefix.into(), detail: format!("{e:?}") })?;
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
pub fn cleanup_dead_nodes(config: &Config) -> Result<Cleanup, IpcError> {
    visit_nodes(config, true)
}

/// Counts the live and the dead nodes of a domain, removing nothing (`removed` is 0).
pub fn count_nodes(config: &Config) -> Result<Cleanup, IpcError> {
    visit_nodes(config, false)
}

fn visit_nodes(config: &Config, remove_dead: bool) -> Result<Cleanup, IpcError> {
    let mut c = Cleanup::default();
    Node::<ipc::Service>::list(config, |state| {
        match state {
            NodeState::Dead(view) if remove_dead => {
                c.dead_found += 1;
                // Err(ResourcesAlreadyCleanedUp) for half-created nodes: nothing left to remove
                let _ = view.try_remove_stale_resources();
                c.removed += 1;
            }
            NodeState::Dead(_) => c.dead_found += 1,
            NodeState::Alive(_) => c.alive += 1,
            _ => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::ListNodes { detail: format!("{e:?}") })?;
    Ok(c)
}

/// Counts the live nodes of a domain (after cleaning dead ones).
pub fn live_nodes(prefix: &str) -> Result<u32, IpcError> {
    let cfg = config(prefix)?;
    Ok(cleanup_dead_nodes(&cfg)?.alive)
}

/// The node name of monitors, which only watch a stack (see [`in_use_by`]).
pub const MONITOR_NODE: &str = "monitor";

/// Whether a live stack uses `prefix`: the pids of the processes started with
/// `--prefix <prefix>` (from /proc), where the prefix has live iceoryx2 nodes. `None`: free.
/// It only looks: dead nodes are left for the run's own cleanup to find and report.
/// Monitors (`smiarc top`) do not count: watching a prefix does not occupy it.
pub fn in_use_by(prefix: &str) -> Option<Vec<u32>> {
    let cfg = config(prefix).ok()?;
    let mut alive = 0;
    Node::<ipc::Service>::list(&cfg, |state| {
        if let NodeState::Alive(view) = state {
            let monitor = view.details().as_ref().is_some_and(|d| d.name().as_str() == MONITOR_NODE);
            alive += u32::from(!monitor);
        }
        CallbackProgression::Continue
    })
    .ok()?;
    if alive == 0 {
        return None;
    }
    let me = std::process::id();
    let mut pids: Vec<u32> = std::fs::read_dir("/proc")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| *pid != me)
        .filter(|pid| {
            let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            let words: Vec<&[u8]> = cmd.split(|b| *b == 0).collect();
            let monitor = words.get(1) == Some(&&b"top"[..]);
            !monitor && words.windows(2).any(|w| w[0] == b"--prefix" && w[1] == prefix.as_bytes())
        })
        .collect();
    pids.sort_unstable();
    Some(pids)
}

/// Removes what a prefix leaves after every process of it has ended cleanly: the global
/// management segment in /dev/shm and the root folder. Does nothing while a node lives.
pub fn remove_leftovers(prefix: &str) -> Result<bool, IpcError> {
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

/// What [`remove_dead_prefixes`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PrefixSweep {
    /// Prefixes whose leftovers were removed (no live node, nothing new for a while).
    pub removed: Vec<String>,
    /// Prefixes left alone: a node of theirs lives, or they changed just now (starting).
    pub in_use: Vec<String>,
}

/// A prefix whose folder changed more recently than this is taken as starting up.
const SETTLE: std::time::Duration = std::time::Duration::from_secs(2);

const SHM_DIR: &str = "/dev/shm";
const ROOT_PARENT: &str = "/tmp/smiarc-iceoryx2";

/// The prefix of a shared-memory file name `smiarc_<prefix>_<40 hex digits>_…`.
fn prefix_of_shm(name: &str) -> Option<&str> {
    let rest = name.strip_prefix("smiarc_")?;
    let b = rest.as_bytes();
    (1..b.len()).find_map(|i| {
        let hex = b.get(i + 1..i + 41)?;
        let ok = b[i] == b'_' && b.get(i + 41) == Some(&b'_') && hex.iter().all(u8::is_ascii_hexdigit);
        ok.then(|| &rest[..i])
    })
}

/// Every prefix that has something on this machine: a root folder under
/// /tmp/smiarc-iceoryx2/ or a shared-memory file in /dev/shm (sorted, each once).
pub fn known_prefixes() -> Vec<String> {
    let names = |dir: &str| -> Vec<String> {
        std::fs::read_dir(dir).into_iter().flatten().flatten().map(|e| e.file_name().to_string_lossy().into()).collect()
    };
    let mut v: Vec<String> = names(ROOT_PARENT);
    v.extend(names(SHM_DIR).iter().filter_map(|n| prefix_of_shm(n).map(String::from)));
    v.retain(|p| check_prefix(p).is_ok());
    v.sort();
    v.dedup();
    v
}

/// Whether the prefix's root folder (or its node list) changed within [`SETTLE`].
fn changed_just_now(prefix: &str) -> bool {
    let root = root_dir(prefix);
    [root.clone(), format!("{root}nodes")].iter().any(|d| {
        std::fs::metadata(d).and_then(|m| m.modified()).is_ok_and(|t| t.elapsed().map_or(true, |age| age < SETTLE))
    })
}

/// Shared-memory files of `prefix` left after iceoryx2's own cleanup (none of its nodes
/// lives: they are orphans).
fn remove_orphan_segments(prefix: &str) {
    for e in std::fs::read_dir(SHM_DIR).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if prefix_of_shm(&name) == Some(prefix) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// The files a prefix has on this machine: its root folder (if it exists) and its
/// shared-memory files in /dev/shm (sorted).
pub fn files_of(prefix: &str) -> Vec<String> {
    let root = root_dir(prefix);
    let mut v: Vec<String> = std::fs::read_dir(SHM_DIR)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| prefix_of_shm(n) == Some(prefix))
        .map(|n| format!("{SHM_DIR}/{n}"))
        .collect();
    v.sort();
    if std::path::Path::new(&root).exists() {
        v.insert(0, root);
    }
    v
}

/// `smiarc cleanup` without a prefix: removes the leftovers of every smiarc prefix that no
/// live node uses (dead nodes' resources, the management segment, orphan segments, the
/// root folder). A prefix that changed in the last 2 s is left alone (a stack starting).
pub fn remove_dead_prefixes() -> Result<PrefixSweep, IpcError> {
    sweep_dead_prefixes(false)
}

/// [`remove_dead_prefixes`], or with `dry_run` only what it would remove (`removed`: the
/// prefixes it would remove; nothing is touched).
pub fn sweep_dead_prefixes(dry_run: bool) -> Result<PrefixSweep, IpcError> {
    let mut sweep = PrefixSweep::default();
    for p in known_prefixes() {
        // before the dead-node cleanup, which itself changes the node list
        let recent = changed_just_now(&p);
        let cfg = config(&p)?;
        let nodes = if dry_run { count_nodes(&cfg) } else { cleanup_dead_nodes(&cfg) };
        let alive = nodes.map(|c| c.alive).unwrap_or(0);
        if alive > 0 || recent {
            sweep.in_use.push(p);
            continue;
        }
        if dry_run {
            sweep.removed.push(p);
            continue;
        }
        if remove_leftovers(&p)? {
            remove_orphan_segments(&p);
            sweep.removed.push(p);
        } else {
            sweep.in_use.push(p);
        }
    }
    Ok(sweep)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_global_config_is_the_first_domains_never_a_default_looked_up() {
        let c = config("globalcfg").expect("a valid prefix");
        // unset, this is where iceoryx2 warns and takes its defaults; set, it is the first
        // domain's of this process (other tests here may have made theirs first)
        let g = Config::global_config();
        let prefix = String::from_utf8_lossy(g.global.prefix.as_bytes()).into_owned();
        assert!(prefix.starts_with("smiarc_") && g.global.root_path() != Config::default().global.root_path(), "{g:?}");
        assert_eq!(g.defaults, c.defaults);
        assert!(!std::env::temp_dir().join(format!("smiarc-iceoryx2-{}.toml", std::process::id())).exists());
    }

    #[test]
    fn the_prefix_of_a_segment_name_is_found_before_its_hash() {
        let h = "9204dd183d1c4d8e1ff592a30766ffa6765aa8b5";
        assert_eq!(prefix_of_shm(&format!("smiarc_exp17_{h}_node.0_10_0.global_mgmt")), Some("exp17"));
        assert_eq!(prefix_of_shm(&format!("smiarc_t12_drive_conf1_{h}_x")), Some("t12_drive_conf1"));
        assert_eq!(prefix_of_shm("smiarc_exp17_nothex_x"), None);
        assert_eq!(prefix_of_shm("other_exp17"), None);
    }
}
