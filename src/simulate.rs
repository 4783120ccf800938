//! `smiarc simulate`: plant, identifier and controller in one deterministic loop.
//!
//! Step k (t_k = k·h), in this order — the three-process stack in lock-step mode does
//! exactly the same, message by message, so its trace is bit-identical:
//!
//! 1. the plant's sample k: measured x̄(t_k) and the input held over [t_{k−1}, t_k];
//! 2. the identifier takes sample k; at t_k = jT (j ≥ 1) it runs one OBE update and its β
//!    is handed to the controller *before* step k;
//! 3. the controller computes u_k from x̄(t_k) (and advances θ̂);
//! 4. the trace row and the metrics of step k are recorded;
//! 5. the plant integrates [t_k, t_{k+1}] with u_k held.

use crate::feasibility_check::FeasibilityCheck;
use crate::metrics::RunMetrics;
use crate::record::mcap::Channel;
use crate::record::{Period, Pipe, Recording, StepMeta};
use crate::summary::{Bounds, Summary};
use crate::trace::TraceRow;
use crate::verdict::{Event, EventKind};
use smiarc_contract::messages::{Bounds as BoundsMsg, ProcessStatus};
use smiarc_contract::Scenario;
use smiarc_controller::bound_relocate::RelocationCounters;
use smiarc_controller::{ControlOutput, ControllerCore, ControllerKind};
use smiarc_identifier::smi::SmiCounters;
use smiarc_identifier::SmiCore;
use smiarc_plant::ClassOnePlant;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One recorded control period.
#[derive(Debug, Clone, Copy)]
pub struct StepRecord<'a> {
    pub t: f64,
    pub xbar: &'a [f64],
    pub out: ControlOutput,
    /// The input applied over [t_{k−1}, t_k] (the plant's `u_applied`).
    pub u_applied: f64,
    pub theta_hat: &'a [f64],
    pub rho_l: &'a [f64],
    pub rho_u: &'a [f64],
    pub beta_l: &'a [f64],
    pub beta_u: &'a [f64],
    /// β came from a consistent SMI step (the identifier's flag).
    pub beta_consistent: bool,
    /// Header, flags and status bits (recorded in run.mcap).
    pub meta: StepMeta,
}

/// Trace + metrics of a run, fed step by step; builds the summary at the end.
pub struct Recorder {
    scenario: Scenario,
    kind: ControllerKind,
    dir: PathBuf,
    pipe: Pipe,
    metrics: RunMetrics,
    started: Instant,
    /// The feasibility of each new consistent β, on a thread of its own.
    feasibility: FeasibilityCheck,
    /// The last β checked for feasibility ([β_l, β_u]).
    checked_beta: Vec<f64>,
}

/// What the run's components report at the end.
#[derive(Debug, Clone)]
pub struct FinalState {
    pub theta_hat: Vec<f64>,
    pub rho_l: Vec<f64>,
    pub rho_u: Vec<f64>,
    pub beta_l: Vec<f64>,
    pub beta_u: Vec<f64>,
    pub smi: SmiCounters,
    pub beta_entries_ignored: u64,
    pub bounds_frozen: u64,
    /// What the `follow_smi` rule did.
    pub relocation: RelocationCounters,
}

impl Recorder {
    /// Starts recording into `dir` what `rec` asks for (run.mcap with `channels`,
    /// trace.csv), on the recorder thread.
    pub fn create(
        sc: &Scenario,
        kind: ControllerKind,
        dir: &Path,
        rec: &Recording,
        channels: &[Channel],
    ) -> std::io::Result<Self> {
        Ok(Recorder {
            scenario: sc.clone(),
            kind,
            dir: dir.to_path_buf(),
            pipe: Pipe::start(sc, dir, *rec, channels).map_err(std::io::Error::other)?,
            metrics: RunMetrics::new(sc.rates.control_period_s, &sc.plant.theta),
            started: Instant::now(),
            feasibility: FeasibilityCheck::start(sc),
            checked_beta: Vec::with_capacity(2 * sc.n_params()),
        })
    }

    /// Item 2 of docs/unknown-bounds.md: with every new consistent β, the input the task
    /// needs for the identified parameters; the first time it exceeds u_max, a warning.
    /// Computed off this thread ([`FeasibilityCheck`]).
    fn check_feasibility(&mut self, t: f64, beta_l: &[f64], beta_u: &[f64]) {
        let same = self.checked_beta.len() == beta_l.len() + beta_u.len()
            && self.checked_beta.iter().eq(beta_l.iter().chain(beta_u));
        if same || !beta_l.iter().chain(beta_u).all(|v| v.is_finite()) {
            return;
        }
        self.checked_beta.clear();
        self.checked_beta.extend(beta_l.iter().chain(beta_u));
        self.feasibility.check(t, beta_l, beta_u);
    }

    #[inline]
    pub fn step(&mut self, r: &StepRecord<'_>) -> std::io::Result<()> {
        if r.beta_consistent {
            self.check_feasibility(r.t, r.beta_l, r.beta_u);
        }
        self.metrics.control_step(r.t, r.out.e, r.out.u, r.out.saturated, r.rho_l, r.rho_u);
        let row = TraceRow {
            t: r.t,
            xbar: r.xbar,
            x_d: r.out.x_d,
            e: r.out.e,
            u: r.out.u,
            u_applied: r.u_applied,
            theta_hat: r.theta_hat,
            rho_l: r.rho_l,
            rho_u: r.rho_u,
            beta_l: r.beta_l,
            beta_u: r.beta_u,
        };
        let p = Period { row, s: r.out.s, u_unsat: r.out.u_unsat, h: r.out.h, meta: r.meta };
        self.pipe.period(&p).map_err(std::io::Error::other)
    }

    /// SMI bounds as published (recorded in run.mcap).
    pub fn bounds(&mut self, b: &BoundsMsg) {
        self.pipe.bounds(b);
    }

    /// A process status (stack runs).
    pub fn status(&mut self, s: &ProcessStatus) {
        self.pipe.status(s);
    }

    /// A run event at run time `t` (s).
    pub fn event(&mut self, t: f64, text: &str) {
        self.pipe.event(t, text);
    }

    /// CLOCK_MONOTONIC ns of plant time 0 (stack runs: the START time).
    pub fn set_t0_ns(&mut self, t0: u64) {
        self.pipe.set_t0_ns(t0);
    }

    /// An SMI sample's normalised residual of the true θ.
    pub fn smi_residual(&mut self, r: f64) {
        self.metrics.smi_residual(r);
    }

    pub fn metrics(&self) -> &RunMetrics {
        &self.metrics
    }

    /// Writes `summary.json` with how the run ended: its events (a run shorter than the
    /// metrics' window adds its own), and from them the one verdict, `status` and `error`.
    pub fn finish_as(
        self,
        fin: &FinalState,
        stack: Option<crate::stack_summary::StackSummary>,
        end: RunEnd,
    ) -> std::io::Result<Summary> {
        let RunEnd { mut events, reached_end, periods_run } = end;
        events.extend(crate::verdict::short_run(self.scenario.duration_s, crate::metrics::WINDOW_S));
        let verdict = crate::verdict::verdict(&events);
        let (status, error) = (verdict.status(), verdict.error());
        let found = self.feasibility.finish();
        let (sha, rows) = close_pipe(self.pipe, self.metrics.recorded_duration(), &verdict)?;
        let sc = &self.scenario;
        let c = &sc.controller;
        let m = &self.metrics;
        let initial = Bounds::new(&c.rho_lower0, &c.rho_upper0);
        let fin_b = Bounds::new(&fin.rho_l, &fin.rho_u);
        let ratio =
            fin_b.widths().iter().zip(initial.widths()).map(|(f, i)| if i > 0.0 { f / i } else { 1.0 }).collect();
        let summary = Summary {
            scenario: sc.name.clone(),
            controller: self.kind.to_string(),
            status,
            error,
            partial: !reached_end,
            verdict,
            events,
            duration_s: crate::verdict::round_ns(m.recorded_duration()),
            duration_planned_s: sc.duration_s,
            control_period_s: sc.rates.control_period_s,
            smi_period_s: sc.rates.smi_period_s,
            parameter_names: sc.model.parameter_names.clone(),
            parameter_units: sc.model.units(),
            max_abs_error_last2s: m.max_abs_error_last2s(),
            rms_error_last2s: m.rms_error_last2s(),
            max_abs_error: m.max_abs_error(),
            max_abs_u: m.max_abs_u(),
            saturated_fraction: m.saturated_fraction(),
            theta_true: sc.plant.theta.clone(),
            theta_hat_final: fin.theta_hat.clone(),
            bounds_initial: initial,
            bounds_final: fin_b,
            width_ratio_final: ratio,
            beta_final: Bounds::new(&fin.beta_l, &fin.beta_u),
            theta_inside_bounds_always: m.theta_inside_bounds_always(),
            first_time_theta_outside_s: m.first_time_outside(),
            bounds_rule: c.bounds_rule.as_str().to_string(),
            relocations: fin.relocation.relocations,
            first_relocation_s: fin.relocation.first_relocation_t,
            theta_inside_bounds_since_relocation: fin
                .relocation
                .first_relocation_t
                .map(|tr| m.last_time_outside().is_none_or(|lo| lo < tr)),
            consistent_beta: fin.relocation.consistent_beta,
            evidence_conflicts: fin.relocation.evidence_conflicts,
            infeasible: found.infeasible,
            required_input: found.required,
            obe_updates: fin.smi.updates,
            obe_skipped: fin.smi.skipped,
            obe_divergences: fin.smi.divergences,
            obe_resets: fin.smi.resets,
            beta_entries_ignored: fin.beta_entries_ignored,
            bounds_frozen: fin.bounds_frozen,
            max_normalized_residual_true_theta: m.max_normalized_residual_true_theta(),
            steps: periods_run.unwrap_or(m.steps()),
            trace_rows: rows,
            trace_sha256: sha,
            wall_time_s: self.started.elapsed().as_secs_f64(),
            run_dir: self.dir.display().to_string(),
            stack,
        };
        let json = serde_json::to_string_pretty(&summary).map_err(std::io::Error::other)?;
        std::fs::write(self.dir.join("summary.json"), json + "\n")?;
        Ok(summary)
    }
}

/// The recording's last event (how the run ended, at `t`), then the recording closed:
/// its hash and rows.
fn close_pipe(mut pipe: Pipe, t: f64, verdict: &crate::verdict::Verdict) -> std::io::Result<(String, u64)> {
    let why = verdict.error().map(|e| format!(" ({e})")).unwrap_or_default();
    pipe.event(t, &format!("run ended: {}{why}", verdict.status().as_str()));
    pipe.finish().map_err(std::io::Error::other)
}

/// How a run ended, for its summary: what happened (typed), whether it reached its planned
/// end, and the periods the plant ran (stack runs: the plant's count, which includes the
/// periods whose telemetry the launcher never got; `simulate`: every recorded period).
pub struct RunEnd {
    pub events: Vec<Event>,
    pub reached_end: bool,
    pub periods_run: Option<u64>,
}

/// The channels of a `simulate` recording (no process status: `run` only).
pub const CHANNELS: [Channel; 5] =
    [Channel::Sample, Channel::Command, Channel::Telemetry, Channel::Bounds, Channel::Events];

/// Runs the scenario in one process and records it into `dir`.
pub fn simulate(sc: &Scenario, kind: ControllerKind, dir: &Path, rec: &Recording) -> std::io::Result<Summary> {
    simulate_with_progress(sc, kind, dir, rec, &mut |_, _| {})
}

/// How often (in control periods) [`simulate_with_progress`] reports.
pub const PROGRESS_EVERY: u64 = 4096;

/// How often (in control periods) [`simulate_until`] asks whether to stop.
pub const STOP_POLL_EVERY: u64 = 1024;

/// [`simulate`] with a progress hook: `progress(periods done, periods in the run)` is called
/// every [`PROGRESS_EVERY`] periods and once at the end. The hook only observes (it gets
/// two counters, nothing of the state), so the results and the trace are the same with or
/// without it.
pub fn simulate_with_progress(
    sc: &Scenario,
    kind: ControllerKind,
    dir: &Path,
    rec: &Recording,
    progress: &mut dyn FnMut(u64, u64),
) -> std::io::Result<Summary> {
    simulate_until(sc, kind, dir, rec, progress, &|| false).map(|(s, _)| s)
}

/// [`simulate_with_progress`] that ends early when `stop()` says so (asked every
/// [`STOP_POLL_EVERY`] periods, e.g. on SIGINT): the trace and the summary then hold the
/// periods run so far. Returns the summary and whether the run was stopped early.
pub fn simulate_until(
    sc: &Scenario,
    kind: ControllerKind,
    dir: &Path,
    record: &Recording,
    progress: &mut dyn FnMut(u64, u64),
    stop: &dyn Fn() -> bool,
) -> std::io::Result<(Summary, bool)> {
    let mut plant = ClassOnePlant::from_scenario(sc);
    let outliers = ClassOnePlant::outliers_from_scenario(sc);
    let mut smi = SmiCore::from_scenario(sc);
    let mut ctrl = ControllerCore::from_scenario(sc, kind);
    let mut rec = Recorder::create(sc, kind, dir, record, &CHANNELS)?;
    let h = sc.rates.control_period_s;
    let mut xbar = vec![0.0; sc.model.order];
    let mut u_held = 0.0;
    let steps = sc.steps();
    let mut stopped = false;
    for k in 0..steps {
        if k.is_multiple_of(PROGRESS_EVERY) {
            progress(k, steps);
        }
        if k.is_multiple_of(STOP_POLL_EVERY) && stop() {
            stopped = true;
            break;
        }
        let t = k as f64 * h;
        outliers.measure(k, plant.state(), &mut xbar);
        let step = smi.push_sample(&xbar, u_held, t);
        if let Some(st) = &step {
            let consistent = st.consistent;
            let r = smi.residual(&sc.plant.theta);
            rec.smi_residual(r);
            rec.bounds(&crate::record::sim::bounds(&smi, st, k, if r.is_finite() { r } else { f64::NAN }));
            let (bl, bu) = smi.bounds();
            ctrl.apply_bounds(t, bl, bu, consistent);
        }
        let out = ctrl.step(t, &xbar);
        let (rl, ru) = ctrl.rho();
        let (bl, bu) = ctrl.beta();
        rec.step(&StepRecord {
            t,
            xbar: &xbar,
            out,
            u_applied: u_held,
            theta_hat: ctrl.theta_hat(),
            rho_l: rl,
            rho_u: ru,
            beta_l: bl,
            beta_u: bu,
            beta_consistent: ctrl.beta_consistent(),
            meta: crate::record::sim::step_meta(k, &out, step.is_some()),
        })?;
        plant.step(out.u);
        u_held = out.u;
    }
    if !stopped {
        progress(steps, steps);
    }
    let (rl, ru) = ctrl.rho();
    let (bl, bu) = smi.bounds();
    let fin = FinalState {
        theta_hat: ctrl.theta_hat().to_vec(),
        rho_l: rl.to_vec(),
        rho_u: ru.to_vec(),
        beta_l: bl.to_vec(),
        beta_u: bu.to_vec(),
        smi: smi.counters(),
        beta_entries_ignored: ctrl.shrink_counters().ignored_entries,
        bounds_frozen: ctrl.shrink_counters().frozen,
        relocation: ctrl.relocation_counters(),
    };
    let t_end = rec.metrics().recorded_duration();
    let events = stopped.then(|| Event::new(Some(t_end), EventKind::Interrupted, "stopped by SIGINT or SIGTERM"));
    let events = events.into_iter().collect();
    rec.finish_as(&fin, None, RunEnd { events, reached_end: !stopped, periods_run: None }).map(|s| (s, stopped))
}
