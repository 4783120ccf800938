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

use crate::lockstep_nap::LockstepNap;
use crate::smi::{SmiStatus, SmiStep};
use crate::SmiCore;
use clap::Parser;
use serde::{Deserialize, Serialize};
use smiarc_contract::messages::{
    bounds_evidence, bounds_status, sample_status, Bounds, Header, PlantSample, MAX_PARAMS,
};
use smiarc_contract::validate::{check_sample, Limits, Reject, RejectCounts, SeqCheck};
use smiarc_contract::{ExitCode, Role, Scenario};
use smiarc_ipc::clock::{nap, now_ns, seq_base};
use smiarc_ipc::lifecycle::Lifecycle;
use smiarc_ipc::ports::{publisher, recv, send, subscriber, Pub, Sub};
use smiarc_ipc::shell::{self, by_reason, Context, Failure, Flow, Outcome, RoleStep, ShellError};
use smiarc_ipc::{rt, Mode, StackArgs};

#[derive(Debug, Parser)]
#[command(name = "identifier", about = "Set-membership identifier process of the smiarc stack")]
pub struct IdentifierArgs {
    #[command(flatten)]
    pub stack: StackArgs,
    /// Cores the identifier may run on (default: all but the last, which is the controller's).
    #[arg(long, value_delimiter = ',')]
    pub cores: Vec<usize>,
    /// Sleep between polls when no sample is waiting (µs), in real time. Lock-step naps
    /// paced to the next SMI instant instead (`lockstep_nap`).
    #[arg(long, default_value_t = 200)]
    pub poll_us: u64,
    /// SCHED_FIFO priority in real time (below the plant's 60 and the controller's 70; it
    /// naps between polls, so it takes little of its core); 0 = the default scheduler at
    /// nice 5. At the default scheduler a loaded host (a build beside the stack) held the
    /// identifier off its core for 0.2–0.4 s at a time: bounds late, samples lost. Where
    /// not permitted it warns once and goes on.
    #[arg(long, default_value_t = 20)]
    pub rt_priority: i32,
    /// The plant is taken for dead after this long without a sample (s): the run ends
    /// (exit 4). Shorter silences are gaps (the filters restart), as the controller rides
    /// them out (its `--dead-s`, the same 2 s).
    #[arg(long, default_value_t = 2.0)]
    pub stale_s: f64,
}

/// What the identifier reports at the end (`identifier.json`).
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct IdentifierReport {
    pub role: String,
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

fn pad(v: &[f64]) -> [f64; MAX_PARAMS] {
    let mut a = [0.0; MAX_PARAMS];
    a[..v.len()].copy_from_slice(v);
    a
}

/// The identifier's step: one poll of the sample stream.
struct Identifier {
    sample_sub: Sub<PlantSample>,
    bounds_pub: Pub<Bounds>,
    smi: SmiCore,
    sc: Scenario,
    lim: Limits,
    check: SeqCheck,
    rejects: RejectCounts,
    rep: IdentifierReport,
    run_id: u64,
    outside_now: Vec<bool>,
    poll_ns: u64,
    /// Lock-step: naps paced to the next SMI instant (`lockstep_nap`); real time naps
    /// `poll_ns`.
    lockstep_nap: Option<LockstepNap>,
    stale_ns: u64,
    peer_ns: u64,
    seq: u64,
    expected_k: Option<u64>,
    last_sample_ns: u64,
    got_any: bool,
    polls: u64,
}

impl Identifier {
    fn new(args: &IdentifierArgs, ctx: &Context) -> Result<Self, ShellError> {
        rt::restrict_to_shared_cores(&args.cores);
        rt::set_timer_slack_ns(1_000);
        if args.rt_priority > 0 && ctx.args.mode == Mode::Realtime {
            rt::realtime(args.rt_priority);
        } else {
            // below the plant and the launcher on the shared core: it has 0.5 s of buffer
            // SAFETY: setpriority on this process.
            unsafe {
                libc::setpriority(libc::PRIO_PROCESS, 0, 5);
            }
        }
        let (sc, ports) = (&ctx.sc, &ctx.ports);
        Ok(Identifier {
            sample_sub: subscriber(&ports.sample, ports.sizing.stream)?,
            bounds_pub: publisher(&ports.bounds)?,
            smi: SmiCore::from_scenario(sc),
            lim: Limits { state: 1e6, input: sc.controller.u_max * (1.0 + 1e-9), bound: 1e9 },
            check: SeqCheck::new(ctx.run_id),
            rejects: RejectCounts::default(),
            rep: IdentifierReport {
                role: "identifier".into(),
                mode: ctx.args.mode.as_str().into(),
                ..Default::default()
            },
            run_id: ctx.run_id,
            outside_now: vec![false; sc.n_params()],
            poll_ns: args.poll_us * 1000,
            lockstep_nap: ctx.lockstep().then(|| LockstepNap::new(sc.smi_ratio())),
            stale_ns: (args.stale_s * 1e9) as u64,
            peer_ns: (ctx.args.peer_timeout * 1e9) as u64,
            seq: seq_base(),
            expected_k: None,
            last_sample_ns: now_ns(),
            got_any: false,
            polls: 0,
            sc: sc.clone(),
        })
    }

    /// The next valid sample waiting, if any.
    fn next_sample(&mut self) -> Option<PlantSample> {
        loop {
            match recv(&self.sample_sub) {
                Ok(Some(s)) => match check_sample(&s, &self.check, self.sc.model.order, &self.lim) {
                    Ok(()) => {
                        self.check.accept(&s.header);
                        return Some(s);
                    }
                    Err(r) => self.rejects.add(r),
                },
                Ok(None) => return None,
                Err(_) => {
                    self.rejects.add(Reject::BadShape);
                    return None;
                }
            }
        }
    }

    /// One sample through the filters; at an SMI instant, β published.
    fn take(&mut self, s: &PlantSample) {
        self.rep.samples_received += 1;
        if let Some(e) = self.expected_k {
            if s.k > e {
                self.rep.samples_lost += s.k - e;
            }
        }
        self.expected_k = Some(s.k + 1);
        if s.status & sample_status::OUTLIER_INJECTED != 0 {
            self.rep.outliers_flagged_by_plant += 1;
        }
        let n = self.sc.model.order;
        if let Some(step) = self.smi.push_sample_at(s.k, &s.xbar[..n], s.u_applied, s.t) {
            self.publish_bounds(s, &step);
        }
    }

    /// β of an SMI step, with the OBE centre, diag P, its status and counters; checked
    /// against ρ̂(0) (Theorem 1's K_ε case).
    fn publish_bounds(&mut self, s: &PlantSample, step: &SmiStep) {
        let smi = &self.smi;
        let p = self.sc.n_params();
        self.rep.smi_steps += 1;
        let r = smi.residual(&self.sc.plant.theta);
        if r.is_finite() {
            self.rep.max_normalized_residual_true_theta = self.rep.max_normalized_residual_true_theta.max(r);
        }
        let (bl, bu) = smi.bounds();
        let (rho_l0, rho_u0) = (&self.sc.controller.rho_lower0, &self.sc.controller.rho_upper0);
        let theta_c = smi.obe().center();
        let pm = smi.obe().shape();
        let mut diag = [0.0; MAX_PARAMS];
        let mut inconsistent = false;
        for i in 0..p {
            diag[i] = pm[(i, i)];
            inconsistent |= bu[i] < rho_l0[i] || bl[i] > rho_u0[i];
            self.outside_now[i] = theta_c[i] < rho_l0[i] || theta_c[i] > rho_u0[i];
        }
        if inconsistent {
            self.rep.inconsistent_with_initial_bounds_steps += 1;
        }
        let status = match step.status {
            SmiStatus::Updated => bounds_status::UPDATED,
            SmiStatus::Skipped => bounds_status::SKIPPED,
            SmiStatus::Diverged(_) => bounds_status::DIVERGED,
            SmiStatus::Reset(_) => bounds_status::RESET,
            SmiStatus::NoData => bounds_status::NO_DATA,
        };
        let c = smi.counters();
        self.seq += 1;
        let msg = Bounds {
            header: Header { seq: self.seq, stamp_ns: now_ns(), run_id: self.run_id },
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
            samples_lost: self.rep.samples_lost,
            residual_true: if r.is_finite() { r } else { f64::NAN },
        };
        if send(&self.bounds_pub, msg).is_some() {
            self.rep.bounds_published += 1;
        } else {
            self.rep.publish_failures += 1;
        }
    }
}

impl RoleStep for Identifier {
    type Report = IdentifierReport;

    fn started(&mut self, _start_ns: u64) {
        self.last_sample_ns = now_ns();
    }

    /// Every sample waiting; then the stale check, and a nap if there was none.
    fn step(&mut self, life: &mut Lifecycle) -> Flow {
        let mut any = false;
        while let Some(s) = self.next_sample() {
            any = true;
            if let Some(n) = self.lockstep_nap.as_mut() {
                n.sample(s.k, s.header.stamp_ns);
            }
            self.take(&s);
            if s.status & sample_status::FINAL != 0 {
                return Flow::Completed;
            }
        }
        let now = now_ns();
        if any {
            self.last_sample_ns = now;
            self.got_any = true;
            if let Some(n) = self.lockstep_nap.as_mut() {
                n.drained();
            }
        }
        self.polls += 1;
        if self.polls.is_multiple_of(64) {
            life.poll();
        }
        if life.should_stop() {
            return Flow::Stopped;
        }
        let limit = if self.got_any { self.stale_ns } else { self.peer_ns };
        if now.saturating_sub(self.last_sample_ns) > limit {
            self.rep.plant_stale = true;
            let ms = (now - self.last_sample_ns) as f64 / 1e6;
            return Flow::Failed(Failure::stale(format!("plant stale: no sample for {ms:.0} ms")));
        }
        if !any {
            nap(self.lockstep_nap.as_ref().map_or(self.poll_ns, LockstepNap::nap_ns));
        }
        Flow::Continue
    }

    fn report(&mut self, outcome: &Outcome) -> IdentifierReport {
        let smi = &self.smi;
        let mut rep = self.rep.clone();
        rep.completed = outcome.completed;
        rep.failure = outcome.failure.clone();
        rep.center_outside_initial_bounds = self.outside_now.clone();
        rep.filter_restarts = smi.filter_restarts();
        rep.outliers_rejected = smi.outliers();
        rep.invalid_messages = self.rejects.total() + outcome.control_rejected;
        rep.invalid_by_reason = by_reason(&[&self.rejects]);
        let c = smi.counters();
        rep.obe_updates = c.updates;
        rep.obe_skipped = c.skipped;
        rep.obe_divergences = c.divergences;
        rep.obe_resets = c.resets;
        rep.theta_c_final = smi.obe().center().as_slice().to_vec();
        let (l, u) = smi.bounds();
        rep.beta_lower_final = l.to_vec();
        rep.beta_upper_final = u.to_vec();
        rep
    }

    fn log_lines(&self, rep: &IdentifierReport) -> Vec<String> {
        vec![format!(
            "{} samples ({} lost), {} SMI steps: {} updates, {} skipped, {} divergences, {} invalid",
            rep.samples_received,
            rep.samples_lost,
            rep.smi_steps,
            rep.obe_updates,
            rep.obe_skipped,
            rep.obe_divergences,
            rep.invalid_messages
        )]
    }
}

/// Runs the identifier process; returns its exit code.
pub fn run(args: IdentifierArgs) -> ExitCode {
    shell::run("identifier", Role::Identifier, &args.stack, |ctx| Identifier::new(&args, ctx))
}
