//! The launcher's first phase: the resolved scenario into the run folder, one launcher per
//! prefix, the launcher's ports, the children with the contract's arguments
//! ([`smiarc_ipc::launch`]), the READY handshake and START.

use super::{controller_args, StackOptions};
use crate::run_dir::files;
use smiarc_contract::messages::{Bounds, ProcessStatus, Role, Telemetry};
use smiarc_contract::Scenario;
use smiarc_ipc::clock::now_ns;
use smiarc_ipc::domain::Cleanup;
use smiarc_ipc::launch::{await_ready, Children, ContractArgs, Controls, LaunchError};
use smiarc_ipc::ports::{publisher, subscriber, StackPorts, Sub};
use smiarc_ipc::prefix_lock::PrefixLock;
use smiarc_ipc::{rt, Domain, Mode, WaitMode};
use std::path::{Path, PathBuf};

/// A started stack: its children, the launcher's ports, and when START said to begin.
pub struct Stack {
    pub run_id: u64,
    /// CLOCK_MONOTONIC time of the run's first period.
    pub start_ns: u64,
    pub kids: Children,
    pub controls: Controls,
    pub status: Sub<ProcessStatus>,
    pub telemetry: Sub<Telemetry>,
    pub bounds: Sub<Bounds>,
    pub health: crate::monitor::HealthMonitor,
    /// The live Foxglove server (`--live`).
    pub live: Option<crate::live::Live>,
    /// Dead nodes of earlier runs removed when the domain was opened.
    pub cleaned_at_open: Cleanup,
    pub ports: StackPorts,
    pub domain: Domain,
    /// Held until the prefix's leftovers are removed.
    pub one_launcher: PrefixLock,
}

impl Stack {
    /// Starts the stack of `opts` on `sc`, into `dir`: returns once START is sent.
    pub fn start(sc: &Scenario, opts: &StackOptions, dir: &Path) -> Result<Stack, crate::Error> {
        let exe = match &opts.exe {
            Some(e) => e.clone(),
            None => std::env::current_exe().map_err(crate::Error::io("cannot find this executable"))?,
        };
        let run_id = opts.run_id.filter(|r| *r != 0).unwrap_or_else(smiarc_ipc::args::fresh_run_id);
        // the prefix first: a run refused on a busy prefix writes nothing
        let lock = smiarc_ipc::prefix_lock::claim(&opts.prefix).map_err(crate::Error::claim)?;
        // declared after the lock, so dropped before it: a start that fails from here on
        // (its children killed, its ports closed) leaves nothing of the prefix behind
        let mut leftovers = RemoveLeftovers(Some(&opts.prefix));
        let scenario = dir.join(files::SCENARIO);
        let text = toml::to_string(sc)?;
        std::fs::write(&scenario, text).map_err(crate::Error::io(format!("cannot write {}", scenario.display())))?;

        let ctl_core = opts.core.or_else(rt::last_core);
        if let Some(c) = ctl_core {
            rt::restrict_to_cores(&rt::other_cores(c));
        }
        let domain = Domain::open(&opts.prefix, "launcher")?;
        let ports = StackPorts::open_for(&domain, sc, opts.mode == Mode::Lockstep)?;
        // every subscriber exists before the children start: nothing of the run is missed
        let status = subscriber(&ports.status, ports.sizing.status)?;
        let telemetry = subscriber(&ports.telemetry, ports.sizing.stream)?;
        let bounds = subscriber(&ports.bounds, ports.sizing.bounds)?;
        let mut controls = Controls::new(publisher(&ports.control)?, run_id);
        let health = crate::monitor::HealthMonitor::new(&domain, sc, opts.mode, run_id)?;
        let live = match &opts.live {
            Some(addr) => Some(crate::live::Live::start(addr, sc.rates.control_period_s)?),
            None => None,
        };
        if let Some(l) = &live {
            eprintln!("live: Foxglove WebSocket server on {}", l.url());
        }
        let contract = ContractArgs {
            prefix: opts.prefix.clone(),
            run_id,
            scenario,
            mode: opts.mode,
            out: dir.to_path_buf(),
            peer_timeout: opts.peer_timeout,
        };
        let mut kids = Children::default();
        spawn_children(&mut kids, &exe, &contract, opts, ctl_core, dir)?;
        // a remote identifier's READY comes back over the bridge, as the identifier's
        let roles: Vec<Role> =
            kids.roles().into_iter().map(|r| if r == Role::Bridge { Role::Identifier } else { r }).collect();
        await_ready(&status, run_id, &mut kids, &roles, opts.peer_timeout).map_err(|e| match (&e, &opts.remote) {
            (LaunchError::NotReady { missing, timeout_s }, Some(z)) if missing[..] == [Role::Identifier] => {
                crate::Error::Run(smiarc_remote::hint::identifier_not_ready(&opts.prefix, z, *timeout_s))
            }
            _ => e.into(),
        })?;
        let start_ns = now_ns() + 5_000_000;
        controls.start(start_ns)?;
        leftovers.0 = None; // started: the run's end removes them
        Ok(Stack {
            run_id,
            start_ns,
            kids,
            controls,
            status,
            telemetry,
            bounds,
            health,
            live,
            cleaned_at_open: domain.cleaned_at_open,
            ports,
            domain,
            one_launcher: lock,
        })
    }
}

/// Removes the prefix's iceoryx2 leftovers when dropped, unless disarmed (`None`).
struct RemoveLeftovers<'a>(Option<&'a str>);

impl Drop for RemoveLeftovers<'_> {
    fn drop(&mut self) {
        if let Some(p) = self.0 {
            let _ = smiarc_ipc::domain::remove_leftovers(p);
        }
    }
}

/// The controller, the identifier (unless `no_identifier`; the stack-side Zenoh bridge in its
/// place with `remote`) and the plant side (plant-sim or
/// `--plant-cmd`), each with the contract's arguments and its own.
fn spawn_children(
    kids: &mut Children,
    exe: &Path,
    contract: &ContractArgs,
    opts: &StackOptions,
    ctl_core: Option<usize>,
    dir: &Path,
) -> Result<(), crate::Error> {
    let log = |r: Role| dir.join(files::log(r));
    let sub = |name: &str, extra: &[String]| {
        let mut v = vec![name.to_string()];
        v.extend(contract.to_args(extra));
        v
    };
    kids.spawn(Role::Controller, exe, &sub("controller", &controller_args(opts, ctl_core)), &log(Role::Controller))?;
    if let Some(zargs) = &opts.remote {
        // the identifier's READY, bounds and status come back over the bridge
        let mut a = vec!["--side".to_string(), "stack".into()];
        a.extend(zargs.iter().cloned());
        kids.spawn(Role::Bridge, exe, &sub("zenoh-bridge", &a), &log(Role::Bridge))?;
    } else if !opts.no_identifier {
        kids.spawn(Role::Identifier, exe, &sub("identifier", &opts.identifier_args), &log(Role::Identifier))?;
    }
    let mut plant_extra = opts.plant_args.clone();
    if opts.wait == WaitMode::Event {
        plant_extra.push("--notify-samples".into());
    }
    let (program, words): (PathBuf, Vec<String>) =
        match opts.plant_cmd.as_deref().map(|c| c.split_whitespace().map(String::from).collect::<Vec<_>>()) {
            Some(words) if !words.is_empty() => {
                let mut w = words[1..].to_vec();
                w.extend(contract.to_args(&plant_extra));
                (crate::plant_cmd::program(&words[0])?, w)
            }
            Some(_) => return Err("--plant-cmd is empty".into()),
            None => (exe.to_path_buf(), sub("plant-sim", &plant_extra)),
        };
    kids.spawn(Role::Plant, &program, &words, &log(Role::Plant))?;
    Ok(())
}
