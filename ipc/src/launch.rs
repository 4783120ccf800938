//! Starting the stack's processes, in one place: the launcher (`smiarc run`), the
//! conformance suite and the bench start their children through this module.
//!
//! * [`ContractArgs`]: the arguments every stack process takes (docs/plant-contract.md),
//!   written from the same names [`crate::args::StackArgs`] parses;
//! * [`spawn`]: a child that ends with its parent (PR_SET_PDEATHSIG), in a session of its
//!   own, with every core allowed;
//! * [`Children`]: the started processes by role, watched and reaped;
//! * [`RunControl`](Controls): START and STOP on the control service;
//! * [`await_ready`]: the READY handshake, bounded.

use crate::clock::{nap, now_ns};
use crate::ports::{recv, send, Pub, Sub};
use crate::signals;
use crate::Mode;
use smiarc_contract::messages::{control_command, Header, ProcessState, ProcessStatus, Role, RunControl};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::Duration;

/// Why a launch step failed.
#[derive(Debug)]
pub enum LaunchError {
    /// A log file could not be made.
    Log { path: PathBuf, source: std::io::Error },
    /// The program could not be started.
    Spawn { what: String, source: std::io::Error },
    /// A child ended before it announced READY (its log's last lines).
    ExitedAtStart { role: Role, status: ExitStatus, log: PathBuf, tail: String },
    /// These roles were not READY within the timeout (s).
    NotReady { missing: Vec<Role>, timeout_s: f64 },
    /// SIGINT or SIGTERM during start-up.
    Interrupted,
    /// START could not be published.
    StartNotSent,
}

impl std::fmt::Display for LaunchError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LaunchError::Log { path, source } => write!(f, "cannot create {}: {source}", path.display()),
            LaunchError::Spawn { what, source } => write!(f, "cannot start `{what}`: {source}"),
            LaunchError::ExitedAtStart { role, status, log, tail } => {
                write!(f, "{} exited during start-up ({status}); its log {}:\n    {tail}", role.name(), log.display())
            }
            LaunchError::NotReady { missing, timeout_s } => {
                let names: Vec<&str> = missing.iter().map(|r| r.name()).collect();
                write!(f, "{} not ready within {timeout_s} s", names.join(", "))
            }
            LaunchError::Interrupted => f.write_str("interrupted during start-up"),
            LaunchError::StartNotSent => f.write_str("cannot send START"),
        }
    }
}

impl std::error::Error for LaunchError {}

/// The arguments of docs/plant-contract.md that every stack process gets from its launcher.
#[derive(Debug, Clone)]
pub struct ContractArgs {
    pub prefix: String,
    pub run_id: u64,
    /// The resolved scenario file every process reads.
    pub scenario: PathBuf,
    pub mode: Mode,
    /// The run folder (reports, histograms).
    pub out: PathBuf,
    pub peer_timeout: f64,
}

impl ContractArgs {
    /// `--prefix P --run-id R --scenario F --mode M --out D --peer-timeout S`, then `extra`.
    pub fn to_args(&self, extra: &[String]) -> Vec<String> {
        let mut v = vec![
            "--prefix".to_string(),
            self.prefix.clone(),
            "--run-id".into(),
            self.run_id.to_string(),
            "--scenario".into(),
            self.scenario.display().to_string(),
            "--mode".into(),
            self.mode.as_str().into(),
            "--out".into(),
            self.out.display().to_string(),
            "--peer-timeout".into(),
            self.peer_timeout.to_string(),
        ];
        v.extend(extra.iter().cloned());
        v
    }

    /// `words` (a subcommand, a plant's own arguments) followed by the contract's arguments.
    pub fn to_args_after(&self, words: &[String]) -> Vec<String> {
        let mut v = words.to_vec();
        v.extend(self.to_args(&[]));
        v
    }
}

/// Where a child's output goes.
pub enum Output<'a> {
    /// stdout and stderr into this file (created afresh).
    Log(&'a Path),
    /// stdout and stderr appended to this file (a restarted process keeps the earlier log).
    Append(&'a Path),
    /// stdout silenced, stderr shared with the parent.
    Quiet,
}

/// Starts `program words…`: SIGTERM when this process dies (PR_SET_PDEATHSIG), a session
/// of its own, every core allowed (the launcher may have restricted its own cores).
///
/// The session: with the kernel's autogroup scheduling (on by default on desktop kernels)
/// a session is one scheduling group sharing one fair share of the CPU. In one group, a
/// controller that spins (lock-step; spin mode) spends its peers' share, and each hand-off
/// of a period then waits behind other sessions' load: lock-step ran 50-75× slower (0.41 s
/// → 31 s for 2 s) beside a build started from another terminal. Ctrl-C reaches the
/// launcher, which stops the children (STOP, then SIGTERM); PDEATHSIG still ends them with
/// the launcher.
pub fn spawn(program: &Path, words: &[String], out: Output<'_>) -> Result<Child, LaunchError> {
    let mut cmd = Command::new(program);
    cmd.args(words).stdin(Stdio::null());
    match out {
        Output::Log(path) | Output::Append(path) => {
            let log_err = |source| LaunchError::Log { path: path.to_path_buf(), source };
            let append = matches!(out, Output::Append(_));
            let f = std::fs::OpenOptions::new()
                .create(true)
                .write(true)
                .append(append)
                .truncate(!append)
                .open(path)
                .map_err(log_err)?;
            let f2 = f.try_clone().map_err(log_err)?;
            cmd.stdout(f).stderr(f2);
        }
        Output::Quiet => {
            cmd.stdout(Stdio::null()).stderr(Stdio::inherit());
        }
    }
    // SAFETY: prctl, setsid, sysconf and sched_setaffinity are async-signal-safe; they run
    // in the child between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            libc::setsid();
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            let n = libc::sysconf(libc::_SC_NPROCESSORS_ONLN).max(1) as usize;
            for c in 0..n {
                libc::CPU_SET(c, &mut set);
            }
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
            Ok(())
        });
    }
    let what = std::iter::once(program.display().to_string()).chain(words.iter().cloned()).collect::<Vec<_>>();
    cmd.spawn().map_err(|source| LaunchError::Spawn { what: what.join(" "), source })
}

/// Waits up to `timeout` for `child`, then SIGKILLs it. Its exit code (`None`: killed or
/// ended by a signal).
pub fn reap_one(child: &mut Child, timeout: Duration) -> Option<i32> {
    let until = now_ns() + timeout.as_nanos() as u64;
    loop {
        if let Ok(Some(st)) = child.try_wait() {
            return st.code();
        }
        if now_ns() > until {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        nap(1_000_000);
    }
}

/// The started processes, by role; the ones still running are killed on drop.
#[derive(Default)]
pub struct Children {
    list: Vec<(Role, Child, PathBuf)>,
    reported: u32,
}

impl Children {
    /// Starts `program words…` for `role`, its output into `log`.
    pub fn spawn(&mut self, role: Role, program: &Path, words: &[String], log: &Path) -> Result<(), LaunchError> {
        let child = spawn(program, words, Output::Log(log))?;
        self.list.push((role, child, log.to_path_buf()));
        Ok(())
    }

    /// The roles started, in order.
    pub fn roles(&self) -> Vec<Role> {
        self.list.iter().map(|(r, _, _)| *r).collect()
    }

    /// The first child that exited, with its status.
    pub fn exited(&mut self) -> Option<(Role, ExitStatus)> {
        self.list.iter_mut().find_map(|(r, c, _)| c.try_wait().ok().flatten().map(|st| (*r, st)))
    }

    /// Children that exited since the last call, each reported once.
    pub fn newly_exited(&mut self) -> Vec<(Role, ExitStatus)> {
        let mut out = vec![];
        for (i, (r, c, _)) in self.list.iter_mut().enumerate() {
            if self.reported & (1 << i) == 0 {
                if let Ok(Some(st)) = c.try_wait() {
                    self.reported |= 1 << i;
                    out.push((*r, st));
                }
            }
        }
        out
    }

    fn all_exited(&mut self) -> bool {
        self.list.iter_mut().all(|(_, c, _)| matches!(c.try_wait(), Ok(Some(_))))
    }

    /// Waits up to `timeout` for every child, then SIGKILLs the rest. The roles killed.
    pub fn reap(&mut self, timeout: Duration) -> Vec<Role> {
        let until = now_ns() + timeout.as_nanos() as u64;
        while !self.all_exited() && now_ns() < until {
            nap(2_000_000);
        }
        let mut killed = vec![];
        for (r, c, _) in self.list.iter_mut() {
            if matches!(c.try_wait(), Ok(None)) {
                let _ = c.kill();
                let _ = c.wait();
                killed.push(*r);
            }
        }
        killed
    }

    /// Each child's exit code (`None`: running, killed or ended by a signal).
    pub fn exit_codes(&mut self) -> Vec<(Role, Option<i32>)> {
        self.list.iter_mut().map(|(r, c, _)| (*r, c.try_wait().ok().flatten().and_then(|s| s.code()))).collect()
    }

    /// The start-up failure of a child that exited: its status and its log's last lines.
    fn exited_at_start(&self, role: Role, status: ExitStatus) -> LaunchError {
        let log = self.list.iter().find(|(r, _, _)| *r == role).map(|(_, _, l)| l.clone()).unwrap_or_default();
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        let tail = lines[lines.len().saturating_sub(5)..].join("\n    ");
        LaunchError::ExitedAtStart { role, status, log, tail }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        for (_, c, _) in self.list.iter_mut() {
            if matches!(c.try_wait(), Ok(None)) {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
    }
}

/// Waits (bounded by `timeout_s`) until every role in `roles` announced READY for `run_id`
/// on `status`. A child that exits first, a signal or the timeout end the wait with the
/// reason. (Status messages come from several publishers, each with its own sequence:
/// they are checked by run id.)
pub fn await_ready(
    status: &Sub<ProcessStatus>,
    run_id: u64,
    kids: &mut Children,
    roles: &[Role],
    timeout_s: f64,
) -> Result<(), LaunchError> {
    let mut ready: Vec<Role> = vec![];
    let until = now_ns() + (timeout_s * 1e9) as u64;
    while roles.iter().any(|r| !ready.contains(r)) {
        while let Ok(Some(st)) = recv::<ProcessStatus>(status) {
            // a status whose role or state names none is not a READY
            if let (true, Ok(ProcessState::Ready), Ok(r)) = (st.header.run_id == run_id, st.state(), st.role()) {
                ready.push(r);
            }
        }
        if let Some((r, st)) = kids.exited() {
            return Err(kids.exited_at_start(r, st));
        }
        if signals::stop_requested() {
            kids.reap(Duration::from_millis(500));
            return Err(LaunchError::Interrupted);
        }
        if now_ns() > until {
            let missing = roles.iter().copied().filter(|r| !ready.contains(r)).collect();
            return Err(LaunchError::NotReady { missing, timeout_s });
        }
        nap(1_000_000);
    }
    Ok(())
}

/// START and STOP on the control service, each with the next sequence number.
pub struct Controls {
    publisher: Pub<RunControl>,
    run_id: u64,
    seq: u64,
}

impl Controls {
    pub fn new(publisher: Pub<RunControl>, run_id: u64) -> Self {
        Controls { publisher, run_id, seq: crate::clock::seq_base() }
    }

    fn send(&mut self, command: u32, arg: u64) -> Option<usize> {
        self.seq += 1;
        let header = Header { seq: self.seq, stamp_ns: now_ns(), run_id: self.run_id };
        send(&self.publisher, RunControl { header, command, _reserved: 0, arg })
    }

    /// START at CLOCK_MONOTONIC `at_ns`.
    pub fn start(&mut self, at_ns: u64) -> Result<(), LaunchError> {
        self.send(control_command::START, at_ns).map(|_| ()).ok_or(LaunchError::StartNotSent)
    }

    /// STOP (best effort: a child that misses it is reaped).
    pub fn stop(&mut self) {
        let _ = self.send(control_command::STOP, 0);
    }

    /// The publisher (a process that rejoins late gets START from the service's history
    /// once the publisher updates its connections).
    pub fn publisher(&self) -> &Pub<RunControl> {
        &self.publisher
    }
}
