//! A network namespace joined to the host by a veth pair on a private /30, made with
//! `ip` (the tests run as root in CI) and removed on drop, also when a test fails. Used
//! by the tests that put a process on the far side of a real link (drive bridge, remote
//! identifier, EtherCAT).

use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};

/// Namespaces made by this test process so far (each gets its own names and subnet).
static MADE: AtomicU32 = AtomicU32::new(0);

/// A network namespace and a veth pair on a private /30; removed on drop (also when the
/// test fails).
pub struct Netns {
    pub ns: String,
    pub veth: String,
    pub host_ip: String,
    pub ns_ip: String,
    /// The veth end inside the namespace.
    pub peer: String,
}

pub fn ip(args: &[&str]) -> Result<(), String> {
    let o = Command::new("ip").args(args).stdin(Stdio::null()).output().map_err(|e| format!("ip: {e}"))?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!("`ip {}`: {}", args.join(" "), String::from_utf8_lossy(&o.stderr).trim()))
    }
}

impl Netns {
    pub fn create() -> Result<Netns, String> {
        let pid = std::process::id();
        let k = MADE.fetch_add(1, Ordering::Relaxed);
        let net = format!("10.{}.{}", 213 + k % 40, pid % 250);
        let peer = format!("smv{pid}{k}b");
        let n = Netns {
            ns: format!("smiarc{pid}_{k}"),
            veth: format!("smv{pid}{k}a"),
            host_ip: format!("{net}.1"),
            ns_ip: format!("{net}.2"),
            peer: peer.clone(),
        };
        let steps: Vec<Vec<String>> = vec![
            vec!["netns".into(), "add".into(), n.ns.clone()],
            vec![
                "link".into(),
                "add".into(),
                n.veth.clone(),
                "type".into(),
                "veth".into(),
                "peer".into(),
                "name".into(),
                peer.clone(),
            ],
            vec!["link".into(), "set".into(), peer.clone(), "netns".into(), n.ns.clone()],
            vec!["addr".into(), "add".into(), format!("{}/30", n.host_ip), "dev".into(), n.veth.clone()],
            vec!["link".into(), "set".into(), n.veth.clone(), "up".into()],
            vec![
                "netns".into(),
                "exec".into(),
                n.ns.clone(),
                "ip".into(),
                "addr".into(),
                "add".into(),
                format!("{}/30", n.ns_ip),
                "dev".into(),
                peer.clone(),
            ],
            vec![
                "netns".into(),
                "exec".into(),
                n.ns.clone(),
                "ip".into(),
                "link".into(),
                "set".into(),
                peer.clone(),
                "up".into(),
            ],
            vec![
                "netns".into(),
                "exec".into(),
                n.ns.clone(),
                "ip".into(),
                "link".into(),
                "set".into(),
                "lo".into(),
                "up".into(),
            ],
        ];
        for s in steps {
            let a: Vec<&str> = s.iter().map(String::as_str).collect();
            if let Err(e) = ip(&a) {
                drop(n); // removes what was made
                return Err(e);
            }
        }
        Ok(n)
    }
}

/// What a test does when no namespace can be made ([`Netns::required`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoNetns {
    /// `CI=true`: CI runs as root, so this is a broken set-up: fail.
    Fail,
    /// `SMIARC_ALLOW_NO_NETNS=1` outside CI: say NOT RUN, list it, and return.
    NotRun,
    /// Otherwise: fail, saying how to allow it.
    FailUnlessAllowed,
}

impl NoNetns {
    pub fn from_env() -> NoNetns {
        let var = |k: &str, v: &str| std::env::var(k).is_ok_and(|x| x.eq_ignore_ascii_case(v));
        if var("CI", "true") || var("CI", "1") {
            NoNetns::Fail
        } else if var("SMIARC_ALLOW_NO_NETNS", "1") {
            NoNetns::NotRun
        } else {
            NoNetns::FailUnlessAllowed
        }
    }
}

impl Netns {
    /// A namespace for `test`, which cannot make its claim without one. When none can be
    /// made: under `CI=true` the test fails (a broken set-up); outside CI it fails too,
    /// unless `SMIARC_ALLOW_NO_NETNS=1`, with which it prints NOT RUN, is put on the "not
    /// proven" list and returns `None` (docs/testing.md).
    pub fn required(test: &str) -> Option<Netns> {
        Netns::create_or(test, Netns::create(), NoNetns::from_env())
    }

    /// [`Netns::required`] with the attempt and the rule given.
    pub fn create_or(test: &str, made: Result<Netns, String>, rule: NoNetns) -> Option<Netns> {
        let e = match made {
            Ok(n) => return Some(n),
            Err(e) => e,
        };
        let why = format!("{test}: NOT RUN: cannot make a network namespace with a veth pair ({e})");
        match rule {
            NoNetns::Fail => panic!("{why}; under CI=true (root) that is a broken set-up"),
            NoNetns::FailUnlessAllowed => {
                panic!("{why}; run as root, or set SMIARC_ALLOW_NO_NETNS=1 to list it as not run")
            }
            NoNetns::NotRun => {
                eprintln!("\n!!! {why}\n");
                super::attempts::not_proven(
                    &super::attempts::NotProven { ok: true, ..super::attempts::NotProven::from_env() },
                    test,
                    &[format!("NOT RUN: {e}")],
                );
                None
            }
        }
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = ip(&["link", "del", &self.veth]); // the peer goes with it
        let _ = ip(&["netns", "del", &self.ns]);
    }
}
