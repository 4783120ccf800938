//! `smiarc run`: the three-process stack, started, watched and stopped by one command.
//!
//! 1. The resolved scenario is written to `<run>/scenario.toml`; every child reads it, so
//!    all three see exactly the same parameters. A fresh run id is drawn.
//! 2. iceoryx2 dead-node cleanup runs for the prefix (a restart after a SIGKILL starts
//!    clean), then plant-sim, controller and identifier are started as children of this
//!    process (`smiarc plant-sim …` etc.), their output in `<run>/<role>.log`; each gets
//!    SIGTERM if the launcher dies (PR_SET_PDEATHSIG).
//! 3. The launcher waits (bounded) until each announces READY, then sends START.
//! 4. While the run goes, it records the controller's telemetry into the trace (the same
//!    format and code as `simulate`) and the identifier's bounds.
//! 5. At the end (the plant's last sample answered), on Ctrl-C or SIGTERM, or when a child
//!    fails, it sends STOP, waits up to 1 s for the children, kills what is left, removes
//!    the prefix's iceoryx2 leftovers, merges the children's reports into `summary.json`.

use crate::simulate::{FinalState, Recorder, StepRecord};
use crate::summary::{RunStatus, Summary};
use iceoryx2::port::update_connections::UpdateConnections;
use smiarc_contract::messages::{
    control_command, fail_reason, process_state, role, telemetry_flags, Bounds, Header, ProcessStatus, RunControl,
    Telemetry,
};
use smiarc_contract::validate::SeqCheck;
use smiarc_contract::Scenario;
use smiarc_controller::bound_relocate::RelocationCounters;
use smiarc_controller::{ControlOutput, ControllerKind};
use smiarc_identifier::smi::SmiCounters;
use smiarc_identifier::SmiCore;
use smiarc_ipc::clock::{nap, now_ns};
use smiarc_ipc::ports::{publisher, recv, send, subscriber, StackPorts};
use smiarc_ipc::{domain, rt, signals, Domain, Mode, WaitMode};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// How to run the stack.
#[derive(Debug, Clone)]
pub struct StackOptions {
    pub mode: Mode,
    pub prefix: String,
    pub controller: ControllerKind,
    pub wait: WaitMode,
    pub core: Option<usize>,
    pub rt_priority: Option<i32>,
    /// What the run records (run.mcap, trace.csv, every N-th period).
    pub record: crate::record::Recording,
    /// Seconds to wait for READY, and for a silent peer in lock-step mode.
    pub peer_timeout: f64,
    /// Extra arguments for each child (role → args), e.g. fault-injection options.
    pub plant_args: Vec<String>,
    pub controller_args: Vec<String>,
    pub identifier_args: Vec<String>,
    /// Run without an identifier process (fault tests start their own).
    pub no_identifier: bool,
    /// The executable whose `plant-sim`, `controller`, `identifier` subcommands are the
    /// children (default: this executable).
    pub exe: Option<PathBuf>,
    /// Run id (default: a fresh one).
    pub run_id: Option<u64>,
    /// The plant-side process instead of `<exe> plant-sim`: a command line (words separated
    /// by spaces, no quoting), e.g. `drive-bridge --drive 10.0.0.2:7402`; the contract's
    /// arguments (`--prefix`, `--run-id`, `--scenario`, `--mode`, `--out`, …) and
    /// `plant_args` are appended.
    pub plant_cmd: Option<String>,
    /// A controller that exits early is reported, and the run goes on (the plant
    /// safe-stops; a restarted controller may rejoin). Without it, the run ends.
    pub keep_going: bool,
    /// An identifier that exits early ends the run (the behaviour before the command
    /// horizon). By default the run goes on with ρ̂ held (it only ever shrinks, so holding
    /// it is safe), the loss is in `events`, and a restarted identifier rejoins.
    pub stop_on_identifier_loss: bool,
    /// Serve the streams live to Foxglove on this `HOST:PORT` ([`crate::live`]).
    pub live: Option<String>,
}

/// A run that did not end as planned: why, and its summary where one was written
/// (partial results: `status`, `error`, the data recorded until then).
#[derive(Debug)]
pub struct RunFailure {
    pub error: String,
    pub summary: Option<Box<Summary>>,
}

impl From<String> for RunFailure {
    fn from(error: String) -> Self {
        RunFailure { error, summary: None }
    }
}

impl std::fmt::Display for RunFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.error)
    }
}

impl StackOptions {
    pub fn new(mode: Mode, prefix: &str, controller: ControllerKind) -> Self {
        StackOptions {
            mode,
            prefix: prefix.to_string(),
            controller,
            wait: WaitMode::Spin,
            core: None,
            rt_priority: None,
            record: crate::record::Recording::default(),
            peer_timeout: 10.0,
            plant_args: vec![],
            controller_args: vec![],
            identifier_args: vec![],
            no_identifier: false,
            exe: None,
            run_id: None,
            keep_going: false,
            stop_on_identifier_loss: false,
            live: None,
            plant_cmd: None,
        }
    }
}

struct Children {
    list: Vec<(u32, Child)>,
    reported: u32,
}

impl Children {
    fn spawn(&mut self, exe: &Path, role_id: u32, sub: &str, args: &[String], log: &Path) -> Result<(), String> {
        self.spawn_cmd(exe, &[sub.to_string()], role_id, args, log)
    }

    /// Starts `prog pre… args…` (`pre`: a subcommand, or the words of `--plant-cmd`).
    fn spawn_cmd(
        &mut self,
        prog: &Path,
        pre: &[String],
        role_id: u32,
        args: &[String],
        log: &Path,
    ) -> Result<(), String> {
        let f = std::fs::File::create(log).map_err(|e| format!("cannot create {}: {e}", log.display()))?;
        let f2 = f.try_clone().map_err(|e| e.to_string())?;
        let mut cmd = Command::new(prog);
        cmd.args(pre).args(args).stdin(Stdio::null()).stdout(f).stderr(f2);
        // SAFETY: prctl, setsid, sysconf and sched_setaffinity are async-signal-safe; they
        // run in the child between fork and exec.
        unsafe {
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                // A session of its own: with the kernel's autogroup scheduling (on by default
                // on desktop kernels) a session is one scheduling group, sharing one fair
                // share of the CPU. In one group, a controller that spins (lock-step; spin
                // mode) spends its peers' share, and each hand-off of a period then waits
                // behind other sessions' load: lock-step ran 50-75× slower (0.41 s → 31 s
                // for 2 s) beside a build started from another terminal. Ctrl-C reaches the
                // launcher, which stops the children (STOP, then SIGTERM); PDEATHSIG still
                // ends them with the launcher.
                libc::setsid();
                // children start with every core allowed; each then picks its own
                let mut set: libc::cpu_set_t = std::mem::zeroed();
                let n = libc::sysconf(libc::_SC_NPROCESSORS_ONLN).max(1) as usize;
                for c in 0..n {
                    libc::CPU_SET(c, &mut set);
                }
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
                Ok(())
            });
        }
        let child = cmd.spawn().map_err(|e| format!("cannot start `{} {}`: {e}", prog.display(), pre.join(" ")))?;
        self.list.push((role_id, child));
        Ok(())
    }

    /// The first child that exited, with its status.
    fn exited(&mut self) -> Option<(u32, std::process::ExitStatus)> {
        for (r, c) in self.list.iter_mut() {
            if let Ok(Some(st)) = c.try_wait() {
                return Some((*r, st));
            }
        }
        None
    }

    /// Children that exited since the last call, each reported once.
    fn newly_exited(&mut self) -> Vec<(u32, std::process::ExitStatus)> {
        let mut out = vec![];
        for (i, (r, c)) in self.list.iter_mut().enumerate() {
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
        self.list.iter_mut().all(|(_, c)| matches!(c.try_wait(), Ok(Some(_))))
    }

    /// Waits up to `timeout` for every child, then SIGKILLs the rest. Returns the roles killed.
    fn reap(&mut self, timeout: Duration) -> Vec<u32> {
        let until = now_ns() + timeout.as_nanos() as u64;
        while !self.all_exited() && now_ns() < until {
            nap(2_000_000);
        }
        let mut killed = vec![];
        for (r, c) in self.list.iter_mut() {
            if matches!(c.try_wait(), Ok(None)) {
                let _ = c.kill();
                let _ = c.wait();
                killed.push(*r);
            }
        }
        killed
    }

    fn exit_codes(&mut self) -> Vec<(u32, Option<i32>)> {
        self.list.iter_mut().map(|(r, c)| (*r, c.try_wait().ok().flatten().and_then(|s| s.code()))).collect()
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        for (_, c) in self.list.iter_mut() {
            if matches!(c.try_wait(), Ok(None)) {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
    }
}

fn log_tail(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(5)..].join("\n    ")
}

fn pct(v: &serde_json::Value) -> serde_json::Value {
    serde_json::json!({ "p50": v["p50"], "p90": v["p90"], "p99": v["p99"], "p999": v["p999"], "p9999": v["p9999"], "max": v["max"], "count": v["count"] })
}

fn u(v: &serde_json::Value, k: &str) -> u64 {
    v[k].as_u64().unwrap_or(0)
}

/// Runs the scenario on the three-process stack and records it into `dir`.
pub fn run_stack(sc: &Scenario, opts: &StackOptions, dir: &Path) -> Result<Summary, RunFailure> {
    run_stack_with_progress(sc, opts, dir, &mut |_, _| {})
}

/// [`run_stack`] with a progress hook: `progress(periods recorded, periods in the run)`,
/// called about a thousand times over the run. It only observes the run.
pub fn run_stack_with_progress(
    sc: &Scenario,
    opts: &StackOptions,
    dir: &Path,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Summary, RunFailure> {
    let exe = match &opts.exe {
        Some(e) => e.clone(),
        None => std::env::current_exe().map_err(|e| format!("cannot find this executable: {e}"))?,
    };
    let run_id = opts.run_id.filter(|r| *r != 0).unwrap_or_else(smiarc_ipc::args::fresh_run_id);
    let scenario_file = dir.join("scenario.toml");
    let text = toml::to_string(sc).map_err(|e| format!("cannot write the scenario: {e}"))?;
    std::fs::write(&scenario_file, text).map_err(|e| format!("cannot write {}: {e}", scenario_file.display()))?;

    let _one_launcher = smiarc_ipc::prefix_lock::claim(&opts.prefix)
        .map_err(|e| format!("{e}: pass --prefix NAME for a second stack"))?;
    let ctl_core = opts.core.or_else(rt::last_core);
    if let Some(c) = ctl_core {
        rt::restrict_to_cores(&rt::other_cores(c));
    }
    let domain = Domain::open(&opts.prefix, "launcher")?;
    let cleaned = domain.cleaned_at_open;
    let ports = StackPorts::open_for(&domain, sc, opts.mode == Mode::Lockstep)?;
    let status_sub = subscriber(&ports.status, ports.sizing.status)?;
    let tel_sub = subscriber(&ports.telemetry, ports.sizing.stream)?;
    let bounds_sub = subscriber(&ports.bounds, ports.sizing.bounds)?;
    let control_pub = publisher(&ports.control)?;
    let mut health = crate::monitor::HealthMonitor::new(&domain, sc, opts.mode, run_id)?;
    let mut live = match &opts.live {
        Some(addr) => Some(crate::live::Live::start(addr, sc.rates.control_period_s)?),
        None => None,
    };
    if let Some(l) = &live {
        eprintln!("live: Foxglove WebSocket server on {}", l.url());
    }

    let common = |extra: &[String]| -> Vec<String> {
        let mut v = vec![
            "--prefix".to_string(),
            opts.prefix.clone(),
            "--run-id".into(),
            run_id.to_string(),
            "--scenario".into(),
            scenario_file.display().to_string(),
            "--mode".into(),
            opts.mode.as_str().into(),
            "--out".into(),
            dir.display().to_string(),
            "--peer-timeout".into(),
            opts.peer_timeout.to_string(),
        ];
        v.extend(extra.iter().cloned());
        v
    };
    let mut plant_extra = opts.plant_args.clone();
    if opts.wait == WaitMode::Event {
        plant_extra.push("--notify-samples".into());
    }
    let ctl_extra = controller_args(opts, ctl_core);

    let mut kids = Children { list: vec![], reported: 0 };
    let mut roles = vec![role::PLANT, role::CONTROLLER];
    kids.spawn(&exe, role::CONTROLLER, "controller", &common(&ctl_extra), &dir.join("controller.log"))?;
    if !opts.no_identifier {
        kids.spawn(&exe, role::IDENTIFIER, "identifier", &common(&opts.identifier_args), &dir.join("identifier.log"))?;
        roles.push(role::IDENTIFIER);
    }
    match opts.plant_cmd.as_deref().map(|c| c.split_whitespace().map(String::from).collect::<Vec<_>>()) {
        Some(words) if !words.is_empty() => kids.spawn_cmd(
            &crate::plant_cmd::program(&words[0])?,
            &words[1..],
            role::PLANT,
            &common(&plant_extra),
            &dir.join("plant.log"),
        )?,
        Some(_) => return Err(String::from("--plant-cmd is empty").into()),
        None => kids.spawn(&exe, role::PLANT, "plant-sim", &common(&plant_extra), &dir.join("plant.log"))?,
    }

    // ---- READY handshake
    // status messages come from three publishers, each with its own sequence: they are
    // checked by run id
    let mut ready = [false; 5];
    let until = now_ns() + (opts.peer_timeout * 1e9) as u64;
    while roles.iter().any(|r| !ready[*r as usize]) {
        while let Ok(Some(st)) = recv::<ProcessStatus>(&status_sub) {
            if st.header.run_id == run_id && st.state == process_state::READY && (st.role as usize) < ready.len() {
                ready[st.role as usize] = true;
            }
        }
        if let Some((r, st)) = kids.exited() {
            let log = dir.join(format!("{}.log", role::name(r)));
            return Err(format!(
                "{} exited during start-up ({st}); its log {}:\n    {}",
                role::name(r),
                log.display(),
                log_tail(&log)
            )
            .into());
        }
        if signals::stop_requested() {
            kids.reap(Duration::from_millis(500));
            return Err(String::from("interrupted during start-up").into());
        }
        if now_ns() > until {
            let missing: Vec<&str> = roles.iter().filter(|r| !ready[**r as usize]).map(|r| role::name(*r)).collect();
            return Err(format!("{} not ready within {} s", missing.join(", "), opts.peer_timeout).into());
        }
        nap(1_000_000);
    }

    let mut ctl_seq = smiarc_ipc::clock::seq_base();
    let start = RunControl {
        header: Header { seq: ctl_seq, stamp_ns: now_ns(), run_id },
        command: control_command::START,
        _reserved: 0,
        arg: now_ns() + 5_000_000,
    };
    send(&control_pub, start).ok_or_else(|| String::from("cannot send START"))?;

    // ---- the run
    let kind = opts.controller;
    let mut rec = Recorder::create(sc, kind, dir, &opts.record, &crate::record::stack::CHANNELS)
        .map_err(|e| format!("cannot create the recording: {e}"))?;
    rec.set_t0_ns(start.arg);
    let p = sc.n_params();
    let n = sc.model.order;
    let steps = sc.steps();
    let mut tel_check = SeqCheck::new(run_id);
    let mut bounds_check = SeqCheck::new(run_id);
    let mut last_tel: Option<Telemetry> = None;
    let mut last_bounds: Option<Bounds> = None;
    let mut expected_k = 0u64;
    let mut next_progress = 0u64;
    let mut telemetry_lost = 0u64;
    let mut telemetry_rejected = 0u64;
    let mut interrupted = false;
    let mut failure: Option<String> = None;
    let mut done_at: Option<u64> = None;
    let mut plant_done_at: Option<u64> = None;
    let mut events: Vec<String> = vec![];
    let mut last_connections_update = now_ns();
    let mut last_progress = now_ns();
    let wall_limit_ns =
        if opts.mode == Mode::Realtime { ((sc.duration_s * 2.0 + 30.0) * 1e9) as u64 } else { u64::MAX };
    let started = now_ns();
    loop {
        let mut any = false;
        while let Ok(Some(t)) = recv::<Telemetry>(&tel_sub) {
            if tel_check.check(&t.header).is_err() || t.order as usize != n || t.p as usize != p {
                telemetry_rejected += 1;
                continue;
            }
            tel_check.accept(&t.header);
            any = true;
            if t.sample_k > expected_k {
                telemetry_lost += t.sample_k - expected_k;
                if opts.mode == Mode::Lockstep && failure.is_none() {
                    // cannot happen (lock-step telemetry is lossless): say so if it does
                    failure =
                        Some(format!("lock-step lost telemetry before sample {}: the trace is incomplete", t.sample_k));
                }
            }
            expected_k = t.sample_k + 1;
            let out = ControlOutput {
                u: t.u,
                u_unsat: t.u_unsat,
                e: t.e,
                s: t.s,
                x_d: t.x_d,
                h: t.h,
                saturated: t.flags & telemetry_flags::SATURATED != 0,
            };
            health.telemetry(&t);
            if let Some(l) = live.as_mut() {
                l.telemetry(&t);
            }
            rec.step(&StepRecord {
                t: t.t,
                xbar: &t.xbar[..n],
                out,
                u_applied: t.u_applied,
                theta_hat: &t.theta_hat[..p],
                rho_l: &t.rho_l[..p],
                rho_u: &t.rho_u[..p],
                beta_l: &t.beta_l[..p],
                beta_u: &t.beta_u[..p],
                beta_consistent: t.flags & telemetry_flags::BOUNDS_CONSISTENT != 0,
                meta: crate::record::stack::telemetry_meta(&t),
            })
            .map_err(|e| format!("cannot write the trace: {e}"))?;
            last_tel = Some(t);
        }
        while let Ok(Some(b)) = recv::<Bounds>(&bounds_sub) {
            if bounds_check.check(&b.header).is_err() || b.p as usize != p {
                continue;
            }
            bounds_check.accept(&b.header);
            rec.smi_residual(b.residual_true);
            health.bounds(&b);
            if let Some(l) = live.as_mut() {
                l.bounds(&b);
            }
            rec.bounds(&b);
            last_bounds = Some(b);
            any = true;
        }
        while let Ok(Some(st)) = recv::<ProcessStatus>(&status_sub) {
            if st.header.run_id != run_id {
                continue;
            }
            health.status(&st, now_ns());
            if let Some(l) = live.as_mut() {
                l.status(&st);
            }
            rec.status(&st);
            if st.role == role::PLANT && st.state == process_state::FINISHED {
                plant_done_at.get_or_insert(now_ns());
            }
            if st.state == process_state::FAILED && failure.is_none() {
                failure = Some(if st.detail == fail_reason::PEER_STALE {
                    format!("{} found its input stale (see {}.log)", role::name(st.role), role::name(st.role))
                } else {
                    format!("{} reported a failure (see {}.log)", role::name(st.role), role::name(st.role))
                });
            }
        }
        let now = now_ns();
        health.tick(now, telemetry_lost);
        if any {
            last_progress = now;
            if expected_k >= next_progress {
                progress(expected_k, steps);
                next_progress = expected_k + (steps / 1000).clamp(1, 1000);
            }
        }
        let complete = last_tel.is_some_and(|t| t.sample_k + 1 >= steps);
        if complete && done_at.is_none() {
            done_at = Some(now);
        }
        // after the last telemetry, give the identifier a moment for its last bounds
        if let Some(d) = done_at {
            let bounds_done = opts.no_identifier || last_bounds.is_some_and(|b| b.sample_k + sc.smi_ratio() >= steps);
            if bounds_done || now - d > 500_000_000 {
                break;
            }
        }
        if signals::stop_requested() {
            interrupted = true;
            break;
        }
        let recorded = events.len();
        for (r, st) in kids.newly_exited() {
            let t_run = (now.saturating_sub(started)) as f64 / 1e9;
            events.push(format!("{} exited ({st}) {t_run:.3} s into the run", role::name(r)));
            if r == role::PLANT {
                plant_done_at.get_or_insert(now);
                if !st.success() && failure.is_none() {
                    failure = Some(format!("the plant exited ({st}); see plant.log"));
                }
            } else if r == role::IDENTIFIER && !opts.stop_on_identifier_loss {
                // degrade, do not stop: ρ̂ is held by the controller, a restarted
                // identifier rejoins
                events.push(format!("identifier lost {t_run:.3} s into the run: ρ̂ held until it rejoins"));
            } else if done_at.is_none() && !opts.keep_going && failure.is_none() {
                failure = Some(format!("{} exited early ({st}); see {}.log", role::name(r), role::name(r)));
            }
        }
        for e in &events[recorded..] {
            rec.event(now.saturating_sub(start.arg) as f64 / 1e9, e);
        }
        // the plant is the run's clock: once it is done, drain what is left and end
        if plant_done_at.is_some_and(|t| now - t > 300_000_000) {
            break;
        }
        if failure.is_some() && now - last_progress > 200_000_000 {
            break;
        }
        if now - started > wall_limit_ns {
            failure = Some("the run exceeded its wall-clock limit".into());
            break;
        }
        if opts.mode == Mode::Lockstep && now - last_progress > (opts.peer_timeout * 1e9) as u64 * 2 {
            failure = Some("no progress in lock-step mode".into());
            break;
        }
        // a process that (re)joins late gets START from the control service's history, which
        // iceoryx2 delivers when the publisher updates its connections
        if now.saturating_sub(last_connections_update) > 50_000_000 {
            let _ = control_pub.update_connections();
            last_connections_update = now;
        }
        if !any {
            nap(200_000);
        }
    }

    // ---- stop everything
    ctl_seq += 1;
    let stop = RunControl {
        header: Header { seq: ctl_seq, stamp_ns: now_ns(), run_id },
        command: control_command::STOP,
        _reserved: 0,
        arg: 0,
    };
    let _ = send(&control_pub, stop);
    let killed = kids.reap(Duration::from_millis(if interrupted { 900 } else { 3000 }));
    let codes = kids.exit_codes();
    drop(kids);
    drop((status_sub, tel_sub, bounds_sub, control_pub, ports));
    let after = domain.cleanup_dead_nodes();
    drop(domain);
    let leftovers_removed = domain::remove_leftovers(&opts.prefix).unwrap_or(false);

    // ---- summary
    let plant = smiarc_ipc::report::read_report(dir, "plant").unwrap_or_default();
    let ctl = smiarc_ipc::report::read_report(dir, "controller").unwrap_or_default();
    let idr = smiarc_ipc::report::read_report(dir, "identifier").unwrap_or_default();
    let fin = final_state(sc, last_tel.as_ref(), last_bounds.as_ref(), &ctl);
    let samples_published = u(&plant, "samples_published");
    let id_lost = u(&idr, "samples_lost");
    let ctl_lost = u(&ctl, "samples_lost");
    let invalid = u(&plant, "invalid_messages") + u(&ctl, "invalid_messages") + u(&idr, "invalid_messages");
    let mut stack = serde_json::json!({
        "mode": opts.mode.as_str(),
        "prefix": opts.prefix,
        "run_id": run_id,
        "rate_hz": 1.0 / sc.rates.control_period_s,
        "wait": match opts.wait { WaitMode::Spin => "spin", WaitMode::Event => "event", WaitMode::Paced => "paced" },
        "samples_published": samples_published,
        "commands_received": u(&plant, "commands_received"),
        // lost in transport: gaps in k seen by the identifier (which needs every sample) or
        // by the controller; samples the controller received too late to answer are
        // `samples_superseded` (each is also a deadline miss at the plant)
        "samples_lost": id_lost + ctl_lost,
        "samples_lost_identifier": id_lost,
        "samples_lost_controller": ctl_lost,
        "samples_superseded": u(&ctl, "samples_superseded"),
        "telemetry_lost": telemetry_lost,
        "telemetry_rejected": telemetry_rejected,
        "deadline_misses": u(&plant, "deadline_misses"),
        "max_consecutive_misses": u(&plant, "max_consecutive_misses"),
        "safe_stops": u(&plant, "safe_stops"),
        "periods_to_safe_stop": plant["periods_to_safe_stop"],
        "rearms": u(&plant, "rearms"),
        "commands_late": u(&plant, "commands_late"),
        "overruns": u(&plant, "overruns"),
        "invalid_messages": invalid,
        "invalid_by_process": {
            "plant": plant["invalid_by_reason"],
            "controller": ctl["invalid_by_reason"],
            "identifier": idr["invalid_by_reason"],
        },
        "identifier_lost_events": u(&ctl, "identifier_lost_events"),
        "plant_stale": ctl["plant_stale"].as_bool().unwrap_or(false),
        "inconsistent_with_initial_bounds_steps": u(&idr, "inconsistent_with_initial_bounds_steps"),
        "center_outside_initial_bounds": idr["center_outside_initial_bounds"],
        "outliers_rejected": u(&idr, "outliers_rejected"),
        "filter_restarts": u(&idr, "filter_restarts"),
        "latency_ns": {
            "controller_compute": pct(&ctl["compute"]),
            "sample_to_command": pct(&ctl["sample_to_command"]),
            "round_trip": pct(&plant["round_trip"]),
            "plant_wake_late": pct(&plant["wake_late"]),
            "controller_predict": pct(&ctl["predict"]),
        },
        "controller_core": ctl["core"],
        "controller_pinned": ctl["pinned"],
        "interrupted": interrupted,
        "events": events,
        "controller_rejoined": ctl["samples_received"].as_u64().is_some_and(|n| n > 0) && events.iter().any(|e| e.starts_with("controller exited")),
        "beta_entries_looser": u(&ctl, "beta_entries_looser"),
        "failure": failure,
        "children_killed": killed.iter().map(|r| role::name(*r)).collect::<Vec<_>>(),
        "exit_codes": codes.iter().map(|(r, c)| (role::name(*r).to_string(), serde_json::json!(c))).collect::<serde_json::Map<_, _>>(),
        "dead_nodes_cleaned_at_start": cleaned.dead_found,
        "dead_nodes_cleaned_at_end": after.dead_found,
        "iceoryx2_leftovers_removed": leftovers_removed,
    });
    if let (Some(all), serde_json::Value::Object(more)) = (stack.as_object_mut(), supervision_fields(sc, &plant, &ctl))
    {
        all.extend(more);
    }
    let (status, error) = match (&failure, interrupted) {
        (_, true) => (RunStatus::Interrupted, Some("interrupted (SIGINT or SIGTERM)".to_string())),
        (Some(f), false) => (RunStatus::Failed, Some(f.clone())),
        (None, false) => (RunStatus::Ok, None),
    };
    let summary =
        rec.finish_as(&fin, Some(stack), status, error).map_err(|e| format!("cannot write the summary: {e}"))?;
    let failed = |what: String| {
        Err(RunFailure {
            error: format!("{what}; partial results in {}", dir.display()),
            summary: Some(Box::new(summary.clone())),
        })
    };
    if interrupted {
        return failed("interrupted".into());
    }
    if let Some(f) = failure {
        return failed(f);
    }
    Ok(summary)
}

/// The controller's own arguments (after the contract's common ones).
fn controller_args(opts: &StackOptions, ctl_core: Option<usize>) -> Vec<String> {
    let mut ctl_extra = vec!["--controller".to_string(), opts.controller.to_string()];
    ctl_extra.push("--wait".into());
    ctl_extra.push(match opts.wait {
        WaitMode::Spin => "spin".into(),
        WaitMode::Event => "event".into(),
        WaitMode::Paced => "paced".into(),
    });
    if let Some(c) = ctl_core {
        ctl_extra.extend(["--core".to_string(), c.to_string()]);
    }
    if let Some(p) = opts.rt_priority {
        ctl_extra.extend(["--rt-priority".to_string(), p.to_string()]);
    }
    if opts.no_identifier {
        ctl_extra.push("--no-identifier".into());
    }
    ctl_extra.extend(opts.controller_args.iter().cloned());
    ctl_extra
}

/// The run's final θ̂, ρ̂ and β: from the last telemetry and bounds, or the initial ones.
fn final_state(
    sc: &Scenario,
    last_tel: Option<&Telemetry>,
    last_bounds: Option<&Bounds>,
    ctl: &serde_json::Value,
) -> FinalState {
    let p = sc.n_params();
    let init_smi = SmiCore::from_scenario(sc);
    let (bl0, bu0) = init_smi.bounds();
    match last_tel {
        Some(t) => FinalState {
            theta_hat: t.theta_hat[..p].to_vec(),
            rho_l: t.rho_l[..p].to_vec(),
            rho_u: t.rho_u[..p].to_vec(),
            beta_l: last_bounds.map(|b| b.beta_l[..p].to_vec()).unwrap_or_else(|| bl0.to_vec()),
            beta_u: last_bounds.map(|b| b.beta_u[..p].to_vec()).unwrap_or_else(|| bu0.to_vec()),
            smi: last_bounds
                .map(|b| SmiCounters {
                    updates: b.updates,
                    skipped: b.skipped,
                    divergences: b.divergences,
                    resets: b.resets,
                    no_data: 0,
                })
                .unwrap_or_default(),
            beta_entries_ignored: u(ctl, "beta_entries_ignored"),
            bounds_frozen: u(ctl, "bounds_frozen"),
            relocation: RelocationCounters {
                consistent_beta: u(ctl, "consistent_beta"),
                relocations: u(ctl, "relocations"),
                first_relocation_t: ctl["first_relocation_s"].as_f64(),
                evidence_conflicts: u(ctl, "evidence_conflicts"),
            },
        },
        None => FinalState {
            theta_hat: sc.controller.theta_hat0.clone(),
            rho_l: sc.controller.rho_lower0.clone(),
            rho_u: sc.controller.rho_upper0.clone(),
            beta_l: bl0.to_vec(),
            beta_u: bu0.to_vec(),
            smi: SmiCounters::default(),
            beta_entries_ignored: 0,
            bounds_frozen: 0,
            relocation: RelocationCounters::default(),
        },
    }
}

/// The command horizon's and the supervision's part of the summary.
fn supervision_fields(sc: &Scenario, plant: &serde_json::Value, ctl: &serde_json::Value) -> serde_json::Value {
    let h = sc.rates.control_period_s;
    serde_json::json!({
        "late_periods": u(plant, "deadline_misses"),
        "periods_on_horizon": u(plant, "periods_on_horizon"),
        "periods_held": u(plant, "periods_held"),
        "longest_open_loop": u(plant, "longest_open_loop"),
        "horizon_exhaustions": u(plant, "horizon_exhaustions"),
        "budget_exhaustions": u(plant, "budget_exhaustions"),
        "counter_trips": u(plant, "counter_trips"),
        "miss_counter_max": u(plant, "miss_counter_max"),
        "horizons_published": u(ctl, "horizons_published"),
        "horizons_received": u(plant, "horizons_received"),
        "horizon_periods": sc.horizon_len(),
        "supervision_budget_periods": sc.supervision.budget_periods(h),
        "supervision_miss_limit": sc.supervision.limit(h),
    })
}
