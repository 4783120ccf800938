//! The `identifier` process: a thin shell around [`SmiCore`]. It receives *every* sample
//! (its buffer holds 0.5 s of them; gaps in k are detected, counted, and restart the
//! filters so that (4) stays exact), runs the filters on each, and at every SMI instant
//! publishes the bound matrix β with the OBE centre, diag P, its status and counters on
//! `<prefix>/identifier/bounds`. It shares the plant's core (never the controller's), and
//! sleeps between polls: it is not latency-critical, except in lock-step mode, where the
//! controller waits for it at SMI instants (it then polls every 20 µs).
//!
//! It also checks the data against the controller's initial bounds ρ̂(0): when the OBE
//! centre or β lie wholly outside ρ̂(0) for a parameter, the true parameters appear
//! inconsistent with ρ̂(0) (Theorem 1's K_ε case); this is counted and reported.

use crate::smi::SmiStatus;
use crate::SmiCore;
use clap::Parser;
use serde::Serialize;
use smiarc_contract::messages::{
    bounds_evidence, bounds_status, process_state, role, sample_status, Bounds, Header, MAX_PARAMS,
};
use smiarc_contract::validate::{check_sample, Limits, Reject, RejectCounts, SeqCheck};
use smiarc_ipc::clock::{nap, now_ns};
use smiarc_ipc::lifecycle::{Lifecycle, StartOutcome};
use smiarc_ipc::ports::{publisher, recv, send, subscriber, StackPorts};
use smiarc_ipc::{rt, Domain, Mode, StackArgs};

#[derive(Debug, Parser)]
#[command(name = "identifier", about = "Set-membership identifier process of the smiarc stack")]
pub struct IdentifierArgs {
    #[command(flatten)]
    pub stack: StackArgs,
    /// Cores the identifier may run on (default: all but the last, which is the controller's).
    #[arg(long, value_delimiter = ',')]
    pub cores: Vec<usize>,
    /// Sleep between polls when no sample is waiting (µs).
    #[arg(long, default_value_t = 200)]
    pub poll_us: u64,
    /// The plant is reported stale after this long without a sample (s).
    #[arg(long, default_value_t = 1.0)]
    pub stale_s: f64,
}

#[derive(Debug, Clone, Serialize, Default)]
pub struct IdentifierReport {
    pub role: &'static str,
    pub mode: String,
    pub samples_received: u64,
    pub samples_lost: u64,
    pub filter_restarts: u64,
    pub smi_steps: u64,
    pub bounds_published: u64,
    pub publish_failures: u64,
    pub obe_updates: u64,
    pub obe_skipped: u64,
    pub obe_divergences: u64,
    pub obe_resets: u64,
    pub outliers_flagged_by_plant: u64,
    /// Samples the measurement gate (`identifier.max_rate`) rejected as outliers.
    pub outliers_rejected: u64,
    pub max_normalized_residual_true_theta: f64,
    /// SMI steps at which some parameter's β or θc lay wholly outside ρ̂(0).
    pub inconsistent_with_initial_bounds_steps: u64,
    /// Per parameter: whether θc ended outside ρ̂(0).
    pub center_outside_initial_bounds: Vec<bool>,
    pub theta_c_final: Vec<f64>,
    pub beta_lower_final: Vec<f64>,
    pub beta_upper_final: Vec<f64>,
    pub invalid_messages: u64,
    pub invalid_by_reason: std::collections::BTreeMap<String, u64>,
    pub plant_stale: bool,
    pub completed: bool,
    pub failure: Option<String>,
}

pub fn run(args: IdentifierArgs) -> i32 {
    match run_inner(args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("identifier: error: {e}");
            2
        }
    }
}

fn pad(v: &[f64]) -> [f64; MAX_PARAMS] {
    let mut a = [0.0; MAX_PARAMS];
    a[..v.len()].copy_from_slice(v);
    a
}

fn run_inner(args: IdentifierArgs) -> Result<i32, String> {
    let sa = &args.stack;
    let sc = sa.scenario()?;
    let run_id = sa.effective_run_id();
    let out = sa.out_dir();
    rt::restrict_to_shared_cores(&args.cores);
    rt::set_timer_slack_ns(1_000);
    // below the plant and the launcher on the shared core: it has 0.5 s of buffer
    // SAFETY: setpriority on this process.
    unsafe {
        libc::setpriority(libc::PRIO_PROCESS, 0, 5);
    }
    let domain = Domain::open(&sa.prefix, "identifier")?;
    let ports = StackPorts::open_for(&domain, &sc, sa.mode == smiarc_ipc::args::Mode::Lockstep)?;
    let sample_sub = subscriber(&ports.sample, ports.sizing.stream)?;
    let bounds_pub = publisher(&ports.bounds)?;
    let mut life = Lifecycle::new(&ports, role::IDENTIFIER, run_id)?;
    let mut smi = SmiCore::from_scenario(&sc);
    let p = sc.n_params();
    let n = sc.model.order;
    let lim = Limits { state: 1e6, input: sc.controller.u_max * (1.0 + 1e-9), bound: 1e9 };
    let mut check = SeqCheck::new(run_id);
    let mut rejects = RejectCounts::default();
    let mut rep = IdentifierReport { role: "identifier", mode: sa.mode.as_str().into(), ..Default::default() };
    let (rho_l0, rho_u0) = (&sc.controller.rho_lower0, &sc.controller.rho_upper0);
    let mut outside_now = vec![false; p];
    let poll_ns = if sa.mode == Mode::Lockstep { 20_000 } else { args.poll_us * 1000 };
    let stale_ns = (args.stale_s * 1e9) as u64;

    match life.ready_and_wait_for_start(sa.peer_timeout) {
        StartOutcome::Start(_) => {}
        StartOutcome::Stopped => {
            finish(&out, rep, &mut life, process_state::FINISHED, &smi);
            return Ok(0);
        }
        StartOutcome::TimedOut => {
            rep.failure = Some("no START within --peer-timeout".into());
            finish(&out, rep, &mut life, process_state::FAILED, &smi);
            return Ok(3);
        }
    }
    life.announce(process_state::RUNNING, 0);
    let mut seq = smiarc_ipc::clock::seq_base();
    let mut expected_k: Option<u64> = None;
    let mut last_sample_ns = now_ns();
    let mut got_any = false;
    let mut exit_code = 0;
    let mut polls = 0u64;
    'run: loop {
        let mut any = false;
        loop {
            let s = match recv(&sample_sub) {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(_) => {
                    rejects.add(Reject::BadShape);
                    break;
                }
            };
            if let Err(r) = check_sample(&s, &check, n, &lim) {
                rejects.add(r);
                continue;
            }
            check.accept(&s.header);
            any = true;
            rep.samples_received += 1;
            if let Some(e) = expected_k {
                if s.k > e {
                    rep.samples_lost += s.k - e;
                }
            }
            expected_k = Some(s.k + 1);
            if s.status & sample_status::OUTLIER_INJECTED != 0 {
                rep.outliers_flagged_by_plant += 1;
            }
            if let Some(step) = smi.push_sample_at(s.k, &s.xbar[..n], s.u_applied, s.t) {
                rep.smi_steps += 1;
                let r = smi.residual(&sc.plant.theta);
                if r.is_finite() {
                    rep.max_normalized_residual_true_theta = rep.max_normalized_residual_true_theta.max(r);
                }
                let (bl, bu) = smi.bounds();
                let c = smi.counters();
                let theta_c = smi.obe().center();
                let pm = smi.obe().shape();
                let mut diag = [0.0; MAX_PARAMS];
                let mut inconsistent = false;
                for i in 0..p {
                    diag[i] = pm[(i, i)];
                    let out_beta = bu[i] < rho_l0[i] || bl[i] > rho_u0[i];
                    let out_c = theta_c[i] < rho_l0[i] || theta_c[i] > rho_u0[i];
                    outside_now[i] = out_c;
                    inconsistent |= out_beta;
                }
                if inconsistent {
                    rep.inconsistent_with_initial_bounds_steps += 1;
                }
                let status = match step.status {
                    SmiStatus::Updated => bounds_status::UPDATED,
                    SmiStatus::Skipped => bounds_status::SKIPPED,
                    SmiStatus::Diverged(_) => bounds_status::DIVERGED,
                    SmiStatus::Reset(_) => bounds_status::RESET,
                    SmiStatus::NoData => bounds_status::NO_DATA,
                };
                seq += 1;
                let msg = Bounds {
                    header: Header { seq, stamp_ns: now_ns(), run_id },
                    smi_k: step.k,
                    sample_k: s.k,
                    p: p as u32,
                    status,
                    evidence: if step.consistent { bounds_evidence::CONSISTENT } else { 0 },
                    _reserved: 0,
                    beta_l: pad(bl),
                    beta_u: pad(bu),
                    theta_c: pad(theta_c.as_slice()),
                    diag_p: diag,
                    updates: c.updates,
                    skipped: c.skipped,
                    divergences: c.divergences,
                    resets: c.resets,
                    samples_lost: rep.samples_lost,
                    residual_true: if r.is_finite() { r } else { f64::NAN },
                };
                if send(&bounds_pub, msg).is_some() {
                    rep.bounds_published += 1;
                } else {
                    rep.publish_failures += 1;
                }
            }
            if s.status & sample_status::FINAL != 0 {
                rep.completed = true;
                // keep the ports (and the last bounds) until the launcher has read them
                life.wait_for_stop(2.0);
                break 'run;
            }
        }
        let now = now_ns();
        if any {
            last_sample_ns = now;
            got_any = true;
        }
        polls += 1;
        if polls.is_multiple_of(64) {
            life.poll();
        }
        if life.should_stop() {
            break;
        }
        let limit = if got_any { stale_ns } else { (sa.peer_timeout * 1e9) as u64 };
        if now.saturating_sub(last_sample_ns) > limit {
            rep.plant_stale = true;
            rep.failure = Some(format!("plant stale: no sample for {:.0} ms", (now - last_sample_ns) as f64 / 1e6));
            exit_code = 4;
            break;
        }
        if !any {
            nap(poll_ns);
        }
    }
    rep.center_outside_initial_bounds = outside_now;
    rep.filter_restarts = smi.filter_restarts();
    rep.outliers_rejected = smi.outliers();
    rep.invalid_messages = rejects.total() + life.rejected;
    for r in Reject::ALL {
        if rejects.get(r) > 0 {
            rep.invalid_by_reason.insert(r.as_str().into(), rejects.get(r));
        }
    }
    let state = if exit_code == 0 { process_state::FINISHED } else { process_state::FAILED };
    finish(&out, rep, &mut life, state, &smi);
    Ok(exit_code)
}

fn finish(out: &std::path::Path, mut rep: IdentifierReport, life: &mut Lifecycle, state: u32, smi: &SmiCore) {
    let c = smi.counters();
    rep.obe_updates = c.updates;
    rep.obe_skipped = c.skipped;
    rep.obe_divergences = c.divergences;
    rep.obe_resets = c.resets;
    rep.theta_c_final = smi.obe().center().as_slice().to_vec();
    let (l, u) = smi.bounds();
    rep.beta_lower_final = l.to_vec();
    rep.beta_upper_final = u.to_vec();
    if let Err(e) = smiarc_ipc::report::write_report(out, "identifier", &rep) {
        eprintln!("identifier: cannot write identifier.json: {e}");
    }
    eprintln!(
        "identifier: {} samples ({} lost), {} SMI steps: {} updates, {} skipped, {} divergences, {} invalid",
        rep.samples_received,
        rep.samples_lost,
        rep.smi_steps,
        rep.obe_updates,
        rep.obe_skipped,
        rep.obe_divergences,
        rep.invalid_messages
    );
    life.announce(state, 0);
}
