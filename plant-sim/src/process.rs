//! The `plant-sim` process: the reference implementation of the plant contract
//! (docs/plant-contract.md). A thin shell around [`ClassOnePlant`]:
//!
//! * publishes sample k (x̄(t_k), the input held over [t_{k−1}, t_k], status bits) on
//!   `<prefix>/plant/sample`, then waits for the command answering k on
//!   `<prefix>/controller/command`;
//! * **lockstep**: integrates [t_k, t_{k+1}] only after that command arrived (bounded
//!   wait: `--peer-timeout`), so the run is the same as `smiarc simulate`;
//! * **realtime**: sample k is published at t_k on the wall clock (absolute
//!   `clock_nanosleep` deadlines, then a short spin); the command must arrive within
//!   `--deadline-fraction`·h. A miss is counted and the controller's horizon entry for
//!   the period is applied (the last command is held where the controller sends no
//!   horizon); when the horizon, the time budget or the leaky miss counter of the
//!   scenario's `[supervision]` runs out, the plant applies the safe command u = 0 and
//!   reports a safe stop (status bit SAFE_STOP), until the controller re-arms it with a
//!   command carrying ARM_REQUEST (`smiarc_ipc::plant_side`). A drive bridge follows the
//!   same rule.
//!
//! Every command is validated (run id, finite, |u| ≤ u_max, increasing seq, answering the
//! current sample); a rejected one is counted and never applied.

use crate::{ClassOnePlant, Outliers};
use clap::Parser;
use serde::Serialize;
use smiarc_contract::messages::{process_state, role, sample_status, Header, PlantSample, MAX_ORDER};
use smiarc_contract::validate::Limits;
use smiarc_ipc::clock::{now_ns, sleep_until};
use smiarc_ipc::latency::{Latency, Percentiles};
use smiarc_ipc::lifecycle::{Lifecycle, StartOutcome};
use smiarc_ipc::plant_side::{CommandIntake, SafeStopCounters, SafeStopRule, SupervisionRule};
use smiarc_ipc::ports::{publisher, send, subscriber, StackPorts};
use smiarc_ipc::{rt, Domain, Mode, StackArgs};

#[derive(Debug, Parser)]
#[command(
    name = "plant-sim",
    about = "Simulated plant of the smiarc stack (reference implementation of the plant contract)"
)]
pub struct PlantArgs {
    #[command(flatten)]
    pub stack: StackArgs,
    /// Realtime: the command for sample k must arrive within this fraction of the period.
    #[arg(long, default_value_t = 0.9)]
    pub deadline_fraction: f64,
    /// Realtime: the supervision's time budget, ms (default: the scenario's
    /// `supervision.budget_s`): the longest stretch without a fresh command before the
    /// safe stop (u = 0).
    #[arg(long)]
    pub budget_ms: Option<f64>,
    /// Realtime: the leaky miss counter's limit (default: the scenario's
    /// `supervision.miss_limit`).
    #[arg(long)]
    pub miss_limit: Option<u64>,
    /// Cores the plant may run on (default: all but the last, which is the controller's).
    #[arg(long, value_delimiter = ',')]
    pub cores: Vec<usize>,
    /// Notify `<prefix>/plant/sample-ready` after each sample (for a controller with --wait event).
    #[arg(long)]
    pub notify_samples: bool,
    /// Spin this long (µs) before each sample instant and while a command is due (waking a
    /// halted virtual CPU from a timer costs tens of µs; the spin absorbs it).
    /// Default: 60 % of the period, at most 60 µs.
    #[arg(long)]
    pub spin_us: Option<u64>,
    /// SCHED_FIFO priority of the plant (it sleeps between samples, so it only preempts
    /// the identifier and launcher on its core when a sample is due); 0 = default scheduler.
    /// Where not permitted it warns once and goes on.
    #[arg(long, default_value_t = 60)]
    pub rt_priority: i32,
    /// Test only: a deliberately broken plant that never applies the safe stop (for the
    /// conformance suite's own test). Never use it with a real plant.
    #[arg(long, hide = true)]
    pub never_safe_stop: bool,
}

/// What the plant reports at the end (`plant.json`).
#[derive(Debug, Clone, Serialize, Default)]
pub struct PlantReport {
    pub role: &'static str,
    pub mode: String,
    pub rate_hz: f64,
    pub steps_planned: u64,
    pub samples_published: u64,
    pub publish_failures: u64,
    pub commands_received: u64,
    pub commands_late: u64,
    /// Deadline misses, safe stops, re-arms (the rule of `smiarc_ipc::plant_side`).
    #[serde(flatten)]
    pub safe_stop: SafeStopCounters,
    pub invalid_messages: u64,
    pub invalid_by_reason: std::collections::BTreeMap<String, u64>,
    pub overruns: u64,
    pub round_trip: Percentiles,
    pub wake_late: Percentiles,
    pub completed: bool,
    pub stopped_early: bool,
    pub failure: Option<String>,
    pub final_state: Vec<f64>,
}

fn limits(sc: &smiarc_contract::Scenario) -> Limits {
    Limits { state: 1e6, input: sc.controller.u_max * (1.0 + 1e-9), bound: 1e9 }
}

impl PlantArgs {
    /// The supervision rule: the scenario's, with the command line's overrides.
    pub fn supervision(&self, sc: &smiarc_contract::Scenario) -> Result<SupervisionRule, String> {
        let mut rule = SupervisionRule::from_scenario(sc);
        if let Some(ms) = self.budget_ms {
            if !(ms.is_finite() && ms > 0.0) {
                return Err(format!("--budget-ms must be a finite number > 0 (got {ms})"));
            }
            rule.budget_periods = ((ms * 1e-3 / sc.rates.control_period_s).round() as u64).max(1);
        }
        if let Some(l) = self.miss_limit {
            rule.limit = l;
        }
        Ok(rule)
    }
}

/// Runs the plant process; returns the process exit code.
pub fn run(args: PlantArgs) -> i32 {
    match run_inner(args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("plant-sim: error: {e}");
            2
        }
    }
}

fn run_inner(args: PlantArgs) -> Result<i32, String> {
    let sa = &args.stack;
    let sc = sa.scenario()?;
    if sc.model.order > MAX_ORDER {
        return Err(format!("model.order {} exceeds the message limit {MAX_ORDER}", sc.model.order));
    }
    let run_id = sa.effective_run_id();
    let out = sa.out_dir();
    rt::restrict_to_shared_cores(&args.cores);
    rt::set_timer_slack_ns(1);
    if args.rt_priority > 0 && sa.mode == Mode::Realtime {
        rt::realtime(args.rt_priority);
    }
    let domain = Domain::open(&sa.prefix, "plant")?;
    let ports = StackPorts::open_for(&domain, &sc, sa.mode == smiarc_ipc::args::Mode::Lockstep)?;
    let sample_pub = publisher(&ports.sample)?;
    let cmd_sub = subscriber(&ports.command, ports.sizing.command)?;
    let horizon_sub = subscriber(&ports.horizon, ports.sizing.horizon)?;
    let notifier = if args.notify_samples {
        Some(ports.sample_ready.notifier_builder().create().map_err(|e| format!("cannot create notifier: {e:?}"))?)
    } else {
        None
    };
    let mut life = Lifecycle::new(&ports, role::PLANT, run_id)?;

    let mut plant = ClassOnePlant::from_scenario(&sc);
    let outliers: Outliers = ClassOnePlant::outliers_from_scenario(&sc);
    let steps = sc.steps();
    let h_ns = (sc.rates.control_period_s * 1e9).round() as u64;
    let lim = limits(&sc);
    let mut rep = PlantReport {
        role: "plant",
        mode: sa.mode.as_str().into(),
        rate_hz: 1.0 / sc.rates.control_period_s,
        steps_planned: steps,
        ..Default::default()
    };
    let mut rule = SafeStopRule::new(args.supervision(&sc)?);
    rule.never_safe_stop = args.never_safe_stop;
    let mut rtt = Latency::new("plant_round_trip");
    let mut wake = Latency::new("plant_wake_late");

    let start_ns = match life.ready_and_wait_for_start(sa.peer_timeout) {
        StartOutcome::Start(t) => t,
        StartOutcome::Stopped => {
            rep.stopped_early = true;
            finish(&out, &rep, &rtt, &wake, &mut life, process_state::FINISHED);
            return Ok(0);
        }
        StartOutcome::TimedOut => {
            rep.failure = Some("no START within --peer-timeout".into());
            finish(&out, &rep, &rtt, &wake, &mut life, process_state::FAILED);
            return Ok(3);
        }
    };
    life.announce(process_state::RUNNING, 0);

    let order = sc.model.order;
    let mut xbar = [0.0; MAX_ORDER];
    let mut u_held = 0.0;
    let seq_base = smiarc_ipc::clock::seq_base();
    let realtime = sa.mode == Mode::Realtime;
    let deadline_ns = ((args.deadline_fraction.clamp(0.05, 1.0)) * h_ns as f64) as u64;
    let spin_ns = args.spin_us.map(|u| u * 1000).unwrap_or((h_ns * 6 / 10).min(60_000));
    let timeout_ns = (sa.peer_timeout * 1e9) as u64;
    // leave the core to the identifier between polls (lock-step: it computes meanwhile)
    let mut intake = CommandIntake::new(run_id, lim, spin_ns, if realtime { 10_000 } else { 20_000 });
    let mut exit_code = 0;

    for k in 0..steps {
        if life.should_stop() {
            rep.stopped_early = true;
            break;
        }
        let t_k = start_ns + k * h_ns;
        if realtime {
            let late = sleep_until(t_k, spin_ns);
            wake.record(late);
            if late > h_ns / 2 {
                rep.overruns += 1;
            }
        }
        // ---- publish sample k
        outliers.measure(k, plant.state(), &mut xbar[..order]);
        let mut status = rule.status_bits();
        if outliers.is_outlier(k) {
            status |= sample_status::OUTLIER_INJECTED;
        }
        if k + 1 == steps {
            status |= sample_status::FINAL;
        }
        let seq = seq_base + k + 1;
        let t_pub = now_ns();
        let sample = PlantSample {
            header: Header { seq, stamp_ns: t_pub, run_id },
            k,
            t: k as f64 * sc.rates.control_period_s,
            xbar,
            u_applied: u_held,
            order: order as u32,
            status,
        };
        if send(&sample_pub, sample).is_some() {
            rep.samples_published += 1;
        } else {
            rep.publish_failures += 1;
        }
        if let Some(n) = &notifier {
            let _ = n.notify();
        }
        // ---- wait for the command answering k
        // the deadline counts from the sample's publication: a plant that woke late (its own
        // overrun, counted in wake_late) does not charge the controller with a miss
        let due = if realtime { t_k.max(t_pub) + deadline_ns } else { t_pub + timeout_ns };
        let got = if realtime {
            intake.wait_for(&cmd_sub, k, t_pub, due, || life.should_stop())
        } else {
            intake.wait_for(&cmd_sub, k, t_pub, due, || {
                life.poll();
                life.should_stop()
            })
        };
        match got {
            Some(c) => {
                rtt.record(now_ns() - t_pub);
                rep.commands_received += 1;
                if rule.on_command(&c) {
                    rule.rearm();
                }
            }
            None if !realtime => {
                if life.should_stop() {
                    rep.stopped_early = true;
                    break;
                }
                rep.failure = Some(format!("lockstep: no command for sample {k} within {} s", sa.peer_timeout));
                exit_code = 3;
                break;
            }
            None => {
                intake.take_horizons(&horizon_sub, &mut rule);
                rule.on_miss(k);
            }
        }
        let u = rule.input();
        plant.step(u);
        u_held = u;
        // off the critical path: the horizon that followed this period's command
        intake.take_horizons(&horizon_sub, &mut rule);
        if k.is_multiple_of(256) {
            life.poll();
        }
    }
    rep.completed = !rep.stopped_early && exit_code == 0 && plant.steps() == steps;
    if rep.completed {
        life.wait_for_stop(2.0);
    }
    rep.safe_stop = rule.counters.clone();
    rep.commands_late = intake.late;
    rep.invalid_messages = intake.rejected_total() + life.rejected;
    rep.invalid_by_reason = intake.rejected_by_reason();
    rep.final_state = plant.state().to_vec();
    let state = if exit_code == 0 { process_state::FINISHED } else { process_state::FAILED };
    finish(&out, &rep, &rtt, &wake, &mut life, state);
    Ok(exit_code)
}

fn finish(out: &std::path::Path, rep: &PlantReport, rtt: &Latency, wake: &Latency, life: &mut Lifecycle, state: u32) {
    let mut rep = rep.clone();
    rep.round_trip = rtt.percentiles();
    rep.wake_late = wake.percentiles();
    let _ = rtt.save(out);
    let _ = wake.save(out);
    if let Err(e) = smiarc_ipc::report::write_report(out, "plant", &rep) {
        eprintln!("plant-sim: cannot write plant.json: {e}");
    }
    eprintln!("plant-sim: {}", rtt.line());
    eprintln!(
        "plant-sim: published {} samples, {} commands, {} deadline misses, {} safe stops, {} invalid",
        rep.samples_published,
        rep.commands_received,
        rep.safe_stop.deadline_misses,
        rep.safe_stop.safe_stops,
        rep.invalid_messages
    );
    life.announce(state, 0);
}
