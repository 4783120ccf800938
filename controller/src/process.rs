//! The `controller` process: a thin shell around [`ControllerCore`], pinned to its own core.
//!
//! Per sample k from `<prefix>/plant/sample` (validated: run id, seq, finite, magnitude,
//! order): hand over any SMI bounds that arrived, compute u_k, publish the command
//! (answering k) on `<prefix>/controller/command`, then the telemetry of the step on
//! `<prefix>/controller/telemetry`. The hot loop allocates nothing, takes no lock and
//! logs nothing; latencies go into pre-allocated hdrhistograms:
//!
//! * `controller_compute`: sample received → command published;
//! * `sample_to_command`: sample timestamp (plant, CLOCK_MONOTONIC) → command published.
//!
//! **lockstep**: at every SMI instant (k = jT/h, j ≥ 1) the controller waits (bounded) for
//! the identifier's β of that instant before computing u_k, as `simulate` does.
//! **realtime**: β is applied at the first sample after it arrived; if none comes for
//! `--bounds-stale-s`, ρ̂ is held (the shrink rule never widens) and this is reported.
//! A plant that stops publishing for `--stale-periods` periods is reported stale; the
//! controller then stops publishing commands and exits non-zero.

use crate::{ControllerCore, ControllerKind};
use clap::Parser;
use serde::Serialize;
use smiarc_contract::messages::{
    command_status, fail_reason, process_state, role, sample_status, telemetry_flags, Bounds, Command, Header,
    PlantSample, Telemetry, MAX_PARAMS,
};
use smiarc_contract::validate::{check_bounds, check_sample, Limits, Reject, RejectCounts, SeqCheck};
use smiarc_ipc::clock::now_ns;
use smiarc_ipc::latency::{Latency, Percentiles};
use smiarc_ipc::lifecycle::{Lifecycle, StartOutcome};
use smiarc_ipc::ports::{publisher, recv, send, subscriber, StackPorts};
use smiarc_ipc::{rt, Domain, Mode, StackArgs, WaitMode};
use std::time::Duration;

#[derive(Debug, Parser)]
#[command(name = "controller", about = "SMI-ARC controller process of the smiarc stack")]
pub struct ControllerArgs {
    #[command(flatten)]
    pub stack: StackArgs,
    /// smi-arc, fixed-arc, drc or pid.
    #[arg(long, default_value = "smi-arc")]
    pub controller: String,
    /// Core to pin to (default: the last core).
    #[arg(long)]
    pub core: Option<usize>,
    /// SCHED_FIFO priority and mlockall (warns once and goes on where not permitted).
    /// A spinning SCHED_FIFO thread meets the kernel's RT throttling (by default 950 ms of
    /// every second): without `sched_rt_runtime_us = -1` it is stopped for 50 ms each
    /// second. Measured here: it makes things worse; leave it off unless the host is set up.
    #[arg(long)]
    pub rt_priority: Option<i32>,
    /// spin (busy-poll on the pinned core) or event (block on the plant's sample-ready event).
    #[arg(long, value_enum, default_value_t = WaitMode::Spin)]
    pub wait: WaitMode,
    /// The plant is stale after this long without a sample (ms). The default leaves room
    /// for the multi-millisecond stalls of virtual machines; the plant side has its own,
    /// faster safe-stop rule.
    #[arg(long, default_value_t = 100.0)]
    pub stale_ms: f64,
    /// Realtime: the identifier is reported lost after this long without bounds (s).
    #[arg(long, default_value_t = 0.2)]
    pub bounds_stale_s: f64,
    /// `--wait paced`: wake this long before the next sample is due (µs; waking a halted
    /// virtual CPU takes tens of µs).
    #[arg(long, default_value_t = 60)]
    pub pace_margin_us: u64,
    /// Nice value under the default scheduler (ignored with --rt-priority).
    #[arg(long, default_value_t = -20, allow_hyphen_values = true)]
    pub nice: i32,
    /// Lockstep: do not wait for the identifier at SMI instants (no identifier running).
    #[arg(long)]
    pub no_identifier: bool,
    /// Fresh samples answered before asking a safe-stopped plant to re-arm.
    #[arg(long, default_value_t = 3)]
    pub rearm_after: u64,
}

#[derive(Debug, Clone, Serialize, Default)]
pub struct ControllerReport {
    pub role: &'static str,
    pub controller: String,
    pub mode: String,
    pub wait: String,
    pub core: Option<usize>,
    pub pinned: bool,
    pub realtime_priority: bool,
    pub samples_received: u64,
    /// Samples received but not answered: a newer one was already waiting (the controller
    /// was late; the plant counts the deadline miss).
    pub samples_superseded: u64,
    /// Samples never received (gaps in k): lost in transport.
    pub samples_lost: u64,
    pub commands_published: u64,
    pub publish_failures: u64,
    pub bounds_applied: u64,
    pub identifier_lost_events: u64,
    pub plant_stale: bool,
    pub invalid_messages: u64,
    pub invalid_by_reason: std::collections::BTreeMap<String, u64>,
    pub beta_entries_ignored: u64,
    pub beta_entries_looser: u64,
    pub bounds_frozen: u64,
    pub arm_requests: u64,
    pub compute: Percentiles,
    pub sample_to_command: Percentiles,
    pub theta_hat_final: Vec<f64>,
    pub rho_lower_final: Vec<f64>,
    pub rho_upper_final: Vec<f64>,
    pub completed: bool,
    pub failure: Option<String>,
}

fn limits(sc: &smiarc_contract::Scenario) -> Limits {
    Limits { state: 1e6, input: sc.controller.u_max * (1.0 + 1e-9), bound: 1e9 }
}

pub fn run(args: ControllerArgs) -> i32 {
    match run_inner(args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("controller: error: {e}");
            2
        }
    }
}

fn pad(v: &[f64]) -> [f64; MAX_PARAMS] {
    let mut a = [0.0; MAX_PARAMS];
    a[..v.len()].copy_from_slice(v);
    a
}

fn run_inner(args: ControllerArgs) -> Result<i32, String> {
    let sa = &args.stack;
    let sc = sa.scenario()?;
    let kind: ControllerKind = args.controller.parse()?;
    let run_id = sa.effective_run_id();
    let out = sa.out_dir();
    let core = args.core.or_else(rt::last_core);
    let mut rep = ControllerReport {
        role: "controller",
        controller: kind.to_string(),
        mode: sa.mode.as_str().into(),
        wait: format!("{:?}", args.wait).to_lowercase(),
        core,
        ..Default::default()
    };
    if let Some(c) = core {
        rep.pinned = rt::pin_to_core(c);
    }
    if let Some(p) = args.rt_priority {
        rep.realtime_priority = rt::realtime(p);
    } else if args.nice != 0 {
        // Under the default scheduler a busy-polling controller shares its core with any
        // other runnable task; nice −20 gives it ~99 % of the core against a nice-0 task
        // without SCHED_FIFO's throttling (see --rt-priority).
        // SAFETY: setpriority on this process.
        if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, args.nice) } != 0 {
            eprintln!(
                "warning: nice {} not permitted ({}); running at the default priority",
                args.nice,
                std::io::Error::last_os_error()
            );
        }
    }
    let domain = Domain::open(&sa.prefix, "controller")?;
    let ports = StackPorts::open(&domain, &sc)?;
    let sample_sub = subscriber(&ports.sample, ports.sizing.stream)?;
    let bounds_sub = subscriber(&ports.bounds, ports.sizing.bounds)?;
    let cmd_pub = publisher(&ports.command)?;
    let tel_pub = publisher(&ports.telemetry)?;
    let listener = if args.wait == WaitMode::Event {
        Some(ports.sample_ready.listener_builder().create().map_err(|e| format!("cannot create listener: {e:?}"))?)
    } else {
        None
    };
    let mut life = Lifecycle::new(&ports, role::CONTROLLER, run_id)?;

    let mut core_ctl = ControllerCore::from_scenario(&sc, kind);
    let p = sc.n_params();
    let n = sc.model.order;
    let ratio = sc.smi_ratio();
    let lim = limits(&sc);
    let h_ns = (sc.rates.control_period_s * 1e9).round() as u64;
    let stale_ns = ((args.stale_ms * 1e6) as u64).max(h_ns);
    let bounds_stale_ns = (args.bounds_stale_s * 1e9) as u64;
    let peer_ns = (sa.peer_timeout * 1e9) as u64;
    let lockstep = sa.mode == Mode::Lockstep;
    let paced = args.wait == WaitMode::Paced && !lockstep;
    let pace_margin_ns = args.pace_margin_us * 1000;
    let mut rejects = RejectCounts::default();
    let mut sample_check = SeqCheck::new(run_id);
    let mut bounds_check = SeqCheck::new(run_id);
    let mut compute = Latency::new("controller_compute");
    let mut s2c = Latency::new("sample_to_command");

    match life.ready_and_wait_for_start(sa.peer_timeout) {
        StartOutcome::Start(_) => {}
        StartOutcome::Stopped => {
            finish(&out, rep, &compute, &s2c, &mut life, process_state::FINISHED, &core_ctl);
            return Ok(0);
        }
        StartOutcome::TimedOut => {
            rep.failure = Some("no START within --peer-timeout".into());
            finish(&out, rep, &compute, &s2c, &mut life, process_state::FAILED, &core_ctl);
            return Ok(3);
        }
    }
    life.announce(process_state::RUNNING, 0);

    let mut seq = smiarc_ipc::clock::seq_base();
    let mut tel_seq = seq;
    let mut expected_k = 0u64;
    let mut last_sample_ns = now_ns();
    let mut got_any = false;
    let mut last_bounds_ns = now_ns();
    let mut bounds_ever = false;
    let mut bounds_lost = false;
    let mut fresh = 0u64;
    let mut spins = 0u32;
    let mut exit_code = 0;
    let mut pending_bounds: Option<Bounds> = None;

    'run: loop {
        // ---- newest valid sample
        let mut sample: Option<PlantSample> = None;
        let mut superseded = 0u64;
        loop {
            match recv(&sample_sub) {
                Ok(Some(s)) => match check_sample(&s, &sample_check, n, &lim) {
                    Ok(()) => {
                        sample_check.accept(&s.header);
                        if sample.is_some() {
                            superseded += 1;
                        }
                        sample = Some(s);
                        if lockstep {
                            break; // lock-step answers every sample, in order
                        }
                    }
                    Err(r) => rejects.add(r),
                },
                Ok(None) => break,
                Err(_) => {
                    rejects.add(Reject::BadShape);
                    break;
                }
            }
        }
        let Some(s) = sample else {
            spins = spins.wrapping_add(1);
            if let Some(l) = &listener {
                let _ = l.timed_wait(|_| {}, Duration::from_millis(1));
            } else {
                std::hint::spin_loop();
            }
            if spins.is_multiple_of(1024) || listener.is_some() {
                if life.should_stop() {
                    break 'run;
                }
                let now = now_ns();
                let limit = if got_any { stale_ns } else { peer_ns };
                if now.saturating_sub(last_sample_ns) > limit
                    && !(lockstep && got_any && now - last_sample_ns < peer_ns)
                {
                    rep.plant_stale = true;
                    rep.failure = Some(format!(
                        "plant stale: no sample for {:.1} ms (limit {:.1} ms); commands stopped",
                        (now - last_sample_ns) as f64 / 1e6,
                        limit as f64 / 1e6
                    ));
                    exit_code = 4;
                    break 'run;
                }
                if spins.is_multiple_of(1 << 20) {
                    life.poll();
                }
            }
            continue;
        };
        let t_recv = now_ns();
        last_sample_ns = t_recv;
        rep.samples_received += 1;
        // received but not answered (a newer one was waiting), and never received (lost)
        rep.samples_superseded += superseded;
        if !got_any {
            // a controller that joins a running plant starts counting at its first sample
            expected_k = s.k - superseded;
        }
        if s.k > expected_k + superseded {
            rep.samples_lost += s.k - expected_k - superseded;
        }
        expected_k = s.k + 1;
        got_any = true;

        // ---- SMI bounds
        let mut flags = 0u32;
        let smi_instant = s.k > 0 && s.k.is_multiple_of(ratio);
        if lockstep && !args.no_identifier && smi_instant {
            // wait (bounded) for the β computed at this very sample
            let until = now_ns() + peer_ns;
            loop {
                let b = match pending_bounds.take() {
                    Some(b) => Some(b),
                    None => match recv(&bounds_sub) {
                        Ok(Some(b)) => match check_bounds(&b, &bounds_check, p, &lim) {
                            Ok(()) => {
                                bounds_check.accept(&b.header);
                                Some(b)
                            }
                            Err(r) => {
                                rejects.add(r);
                                None
                            }
                        },
                        _ => None,
                    },
                };
                if let Some(b) = b {
                    if b.sample_k > s.k {
                        pending_bounds = Some(b);
                        break;
                    }
                    core_ctl.apply_bounds(s.t, &b.beta_l[..p], &b.beta_u[..p]);
                    rep.bounds_applied += 1;
                    flags |= telemetry_flags::BOUNDS_APPLIED;
                    if b.sample_k == s.k {
                        break;
                    }
                    continue;
                }
                if now_ns() > until || life.should_stop() {
                    rep.failure = Some(format!("lockstep: no bounds for sample {} within {} s", s.k, sa.peer_timeout));
                    exit_code = 3;
                    break 'run;
                }
                std::hint::spin_loop();
            }
        } else if !lockstep {
            while let Ok(Some(b)) = recv(&bounds_sub) {
                match check_bounds(&b, &bounds_check, p, &lim) {
                    Ok(()) => {
                        bounds_check.accept(&b.header);
                        core_ctl.apply_bounds(s.t, &b.beta_l[..p], &b.beta_u[..p]);
                        rep.bounds_applied += 1;
                        flags |= telemetry_flags::BOUNDS_APPLIED;
                        last_bounds_ns = t_recv;
                        bounds_ever = true;
                        bounds_lost = false;
                    }
                    Err(r) => rejects.add(r),
                }
            }
            if bounds_ever && t_recv.saturating_sub(last_bounds_ns) > bounds_stale_ns {
                if !bounds_lost {
                    rep.identifier_lost_events += 1;
                    bounds_lost = true;
                }
                flags |= telemetry_flags::BOUNDS_STALE;
            }
        }

        // ---- control step and command
        let out = core_ctl.step(s.t, &s.xbar[..n]);
        let mut status = if out.saturated { command_status::SATURATED } else { 0 };
        if flags & telemetry_flags::BOUNDS_STALE != 0 {
            status |= command_status::BOUNDS_STALE;
        }
        if s.status & sample_status::SAFE_STOP != 0 {
            fresh += 1;
            if fresh >= args.rearm_after {
                status |= command_status::ARM_REQUEST;
                rep.arm_requests += 1;
            }
        } else {
            fresh = 0;
        }
        seq += 1;
        let cmd = Command {
            header: Header { seq, stamp_ns: now_ns(), run_id },
            sample_k: s.k,
            u: out.u,
            status,
            _reserved: 0,
        };
        if send(&cmd_pub, cmd).is_some() {
            rep.commands_published += 1;
        } else {
            rep.publish_failures += 1;
        }
        let t_cmd = now_ns();
        compute.record(t_cmd - t_recv);
        s2c.record(t_cmd.saturating_sub(s.header.stamp_ns));

        // ---- telemetry (off the critical path: after the command)
        if out.saturated {
            flags |= telemetry_flags::SATURATED;
        }
        let (rl, ru) = core_ctl.rho();
        let (bl, bu) = core_ctl.beta();
        tel_seq += 1;
        let tel = Telemetry {
            header: Header { seq: tel_seq, stamp_ns: t_cmd, run_id },
            sample_k: s.k,
            t: s.t,
            xbar: s.xbar,
            x_d: out.x_d,
            e: out.e,
            s: out.s,
            u: out.u,
            u_unsat: out.u_unsat,
            h: out.h,
            compute_ns: t_cmd - t_recv,
            order: n as u32,
            p: p as u32,
            flags,
            _reserved: 0,
            theta_hat: pad(core_ctl.theta_hat()),
            rho_l: pad(rl),
            rho_u: pad(ru),
            beta_l: pad(bl),
            beta_u: pad(bu),
        };
        let _ = send(&tel_pub, tel);
        if paced {
            // sleep until shortly before the next sample is due (never in lock-step)
            let wake = s.header.stamp_ns.saturating_add(h_ns).saturating_sub(pace_margin_ns);
            if wake > now_ns() + 5_000 {
                smiarc_ipc::clock::sleep_until(wake, 0);
            }
        }
        if s.status & sample_status::FINAL != 0 {
            rep.completed = true;
            // keep the ports (and the last telemetry) until the launcher has read them
            life.wait_for_stop(2.0);
            break;
        }
        if life.should_stop() {
            break;
        }
    }
    rep.invalid_messages = rejects.total() + life.rejected;
    for r in Reject::ALL {
        if rejects.get(r) > 0 {
            rep.invalid_by_reason.insert(r.as_str().into(), rejects.get(r));
        }
    }
    let state = if exit_code == 0 { process_state::FINISHED } else { process_state::FAILED };
    if exit_code == 4 {
        life.announce(process_state::FAILED, fail_reason::PEER_STALE);
    }
    finish(&out, rep, &compute, &s2c, &mut life, state, &core_ctl);
    Ok(exit_code)
}

fn finish(
    out: &std::path::Path,
    mut rep: ControllerReport,
    compute: &Latency,
    s2c: &Latency,
    life: &mut Lifecycle,
    state: u32,
    core: &ControllerCore,
) {
    rep.compute = compute.percentiles();
    rep.sample_to_command = s2c.percentiles();
    rep.theta_hat_final = core.theta_hat().to_vec();
    let (l, u) = core.rho();
    rep.rho_lower_final = l.to_vec();
    rep.rho_upper_final = u.to_vec();
    rep.beta_entries_ignored = core.shrink_counters().ignored_entries;
    rep.bounds_frozen = core.shrink_counters().frozen;
    rep.beta_entries_looser = core.shrink_counters().looser_entries;
    let _ = compute.save(out);
    let _ = s2c.save(out);
    if let Err(e) = smiarc_ipc::report::write_report(out, "controller", &rep) {
        eprintln!("controller: cannot write controller.json: {e}");
    }
    eprintln!("controller: {}", compute.line());
    eprintln!("controller: {}", s2c.line());
    eprintln!(
        "controller: {} samples, {} superseded, {} lost, {} commands, {} bounds applied, {} invalid{}",
        rep.samples_received,
        rep.samples_superseded,
        rep.samples_lost,
        rep.commands_published,
        rep.bounds_applied,
        rep.invalid_messages,
        rep.failure.as_ref().map(|f| format!("; {f}")).unwrap_or_default()
    );
    life.announce(state, 0);
}
