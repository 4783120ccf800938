//! The launcher's last phase: STOP, reap the children (kill what is left), remove the
//! prefix's iceoryx2 leftovers, and merge the children's reports (typed: `plant.json`,
//! `controller.json`, `identifier.json`) with what the launcher saw into the summary.

use super::start::Stack;
use super::watch::Watch;
use super::StackOptions;
use crate::run_dir::files;
use crate::simulate::FinalState;
use crate::stack_summary::{InvalidByProcess, StackLatency, StackSummary, Supervision};
use crate::verdict::{Event, EventKind};
use smiarc_contract::messages::{Bounds, Role, Telemetry};
use smiarc_contract::Scenario;
use smiarc_controller::bound_relocate::RelocationCounters;
use smiarc_controller::process::ControllerReport;
use smiarc_identifier::process::IdentifierReport;
use smiarc_identifier::smi::SmiCounters;
use smiarc_identifier::SmiCore;
use smiarc_ipc::domain::{self, Cleanup};
use smiarc_ipc::plant_side::PlantReport;
use smiarc_ipc::WaitMode;
use smiarc_remote::report::BridgeReport;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

/// How the children ended.
pub struct Ended {
    killed: Vec<Role>,
    exit_codes: Vec<(Role, Option<i32>)>,
    cleaned_at_start: Cleanup,
    cleaned_at_end: Cleanup,
    leftovers_removed: bool,
}

/// STOP, then up to 3 s (0.9 s after a signal) for the children to end; the rest are
/// killed, the domain closed and the prefix's leftovers removed.
pub fn stop(mut stack: Stack, prefix: &str, interrupted: bool) -> Ended {
    stack.controls.stop();
    let killed = stack.kids.reap(Duration::from_millis(if interrupted { 900 } else { 3000 }));
    let exit_codes = stack.kids.exit_codes();
    let Stack {
        domain, cleaned_at_open, kids, controls, status, telemetry, bounds, health, ports, one_launcher, ..
    } = stack;
    // the children and every port go first; the prefix stays claimed until its leftovers
    // are gone
    drop((kids, controls, status, telemetry, bounds, health, ports));
    let cleaned_at_end = domain.cleanup_dead_nodes();
    drop(domain);
    Ended {
        killed,
        exit_codes,
        cleaned_at_start: cleaned_at_open,
        cleaned_at_end,
        leftovers_removed: {
            let removed = domain::remove_leftovers(prefix).unwrap_or(false);
            drop(one_launcher);
            removed
        },
    }
}

/// The children's reports (a missing one reads as its defaults: a child that was killed
/// wrote none).
pub struct Reports {
    pub plant: PlantReport,
    pub controller: ControllerReport,
    pub identifier: IdentifierReport,
    /// `--remote`: the stack-side Zenoh bridge's.
    pub bridge: Option<BridgeReport>,
}

impl Reports {
    pub fn read(dir: &Path) -> Reports {
        Reports {
            plant: files::read_report(dir, Role::Plant).unwrap_or_default(),
            controller: files::read_report(dir, Role::Controller).unwrap_or_default(),
            identifier: files::read_report(dir, Role::Identifier).unwrap_or_default(),
            bridge: files::read_report(dir, Role::Bridge),
        }
    }
}

/// The stack's part of the summary.
pub fn stack_summary(
    sc: &Scenario,
    opts: &StackOptions,
    run_id: u64,
    w: &Watch,
    r: &Reports,
    e: &Ended,
) -> StackSummary {
    let (plant, ctl, idr) = (&r.plant, &r.controller, &r.identifier);
    let ss = &plant.safe_stop;
    StackSummary {
        mode: opts.mode.as_str().into(),
        prefix: opts.prefix.clone(),
        run_id,
        rate_hz: 1.0 / sc.rates.control_period_s,
        wait: wait_name(opts.wait).into(),
        samples_published: plant.samples_published,
        commands_received: plant.commands_received,
        samples_lost: idr.samples_lost + ctl.samples_lost,
        samples_lost_identifier: idr.samples_lost,
        samples_lost_controller: ctl.samples_lost,
        samples_superseded: ctl.samples_superseded,
        telemetry_lost: w.telemetry_lost,
        telemetry_rejected: w.telemetry_rejected,
        deadline_misses: ss.deadline_misses,
        max_consecutive_misses: ss.max_consecutive_misses,
        safe_stops: ss.safe_stops,
        periods_to_safe_stop: ss.periods_to_safe_stop.clone(),
        rearms: ss.rearms,
        commands_late: plant.commands_late,
        overruns: plant.overruns,
        invalid_messages: plant.invalid_messages + ctl.invalid_messages + idr.invalid_messages,
        invalid_by_process: InvalidByProcess {
            plant: plant.invalid_by_reason.clone(),
            controller: ctl.invalid_by_reason.clone(),
            identifier: idr.invalid_by_reason.clone(),
        },
        identifier_lost_events: ctl.identifier_lost_events,
        plant_outages: ctl.plant_outages,
        longest_plant_silence_ms: ctl.longest_plant_silence_ms,
        plant_stale: ctl.plant_stale,
        inconsistent_with_initial_bounds_steps: idr.inconsistent_with_initial_bounds_steps,
        center_outside_initial_bounds: idr.center_outside_initial_bounds.clone(),
        outliers_rejected: idr.outliers_rejected,
        filter_restarts: idr.filter_restarts,
        latency_ns: StackLatency {
            controller_compute: ctl.compute,
            sample_to_command: ctl.sample_to_command,
            round_trip: plant.round_trip,
            plant_wake_late: plant.wake_late,
            controller_wake_late: ctl.wake_late,
            controller_predict: ctl.predict,
            bounds: ctl.bounds_latency,
        },
        controller_core: ctl.core,
        controller_pinned: ctl.pinned,
        interrupted: w.interrupted,
        controller_rejoined: w.losses.iter().any(|l| l.role == Role::Controller && w.rejoined(l)),
        beta_entries_looser: ctl.beta_entries_looser,
        failure: w.failure.clone(),
        children_killed: e.killed.iter().map(|r| r.name().to_string()).collect(),
        exit_codes: e.exit_codes.iter().map(|(r, c)| (r.name().to_string(), *c)).collect::<BTreeMap<_, _>>(),
        dead_nodes_cleaned_at_start: e.cleaned_at_start.dead_found,
        dead_nodes_cleaned_at_end: e.cleaned_at_end.dead_found,
        iceoryx2_leftovers_removed: e.leftovers_removed,
        supervision: supervision(sc, r),
        bounds_untimed: ctl.bounds_untimed,
        bounds_seq_gaps: ctl.bounds_seq_gaps,
        remote: r.bridge.clone(),
    }
}

/// A remote identifier's link events (both bridges'), for the summary's `events`.
fn remote_events(bridge: Option<&BridgeReport>) -> Vec<Event> {
    let Some(b) = bridge else { return vec![] };
    let far = b.far.iter().flat_map(|f| f.events.iter());
    b.events.iter().chain(far).map(|e| Event::new(None, EventKind::Link, format!("zenoh: {e}"))).collect()
}

/// The run's events, typed: what the launcher saw (in time order, with the losses and
/// whether each lost process rejoined), the plant side's faults, the interruption, then
/// the counts over the whole run (safe stops, samples lost, plant outages) and the link's
/// events.
pub fn run_events(sc: &Scenario, w: &Watch, r: &Reports) -> Vec<Event> {
    let (plant, ctl) = (&r.plant, &r.controller);
    let ss = &plant.safe_stop;
    let mut timed: Vec<Event> = w.events.clone();
    timed.extend(w.losses.iter().map(|l| w.loss_event(l, ss.periods_in_safe_stop)));
    timed.extend(plant.faults.iter().map(Event::plant_fault));
    timed.sort_by(|a, b| a.t_s.unwrap_or(f64::MAX).total_cmp(&b.t_s.unwrap_or(f64::MAX)));
    if w.interrupted {
        timed.push(Event::new(None, EventKind::Interrupted, "stopped by SIGINT or SIGTERM"));
    }
    let failed = timed.iter().any(|e| e.severity() >= crate::verdict::Severity::Interrupted);
    if !reached_end(sc, w, r) && !failed {
        // the plant side stopped before the planned end and exited 0 (a STOP or SIGTERM it
        // was sent, a plant side that ends early): never a healthy run
        let (run, planned) = (plant.periods_run, sc.steps());
        let text =
            format!("the plant side ended after {run} of {planned} periods, before the planned end (see plant.log)");
        let kind = EventKind::EndedEarly { periods_run: run, periods_planned: planned };
        timed.push(Event::new(Some(run as f64 * sc.rates.control_period_s), kind, text));
    }
    let lost = r.identifier.samples_lost + ctl.samples_lost;
    timed.extend(crate::verdict::count_events(ss, lost, (ctl.plant_outages, ctl.longest_plant_silence_ms)));
    timed.extend(remote_events(r.bridge.as_ref()));
    timed
}

/// Whether the run reached its planned end: the plant completed it, or its last period's
/// telemetry was recorded.
pub fn reached_end(sc: &Scenario, w: &Watch, r: &Reports) -> bool {
    r.plant.completed || w.last_tel.is_some_and(|t| t.sample_k + 1 >= sc.steps())
}

fn wait_name(w: WaitMode) -> &'static str {
    match w {
        WaitMode::Spin => "spin",
        WaitMode::Event => "event",
        WaitMode::Paced => "paced",
    }
}

/// The command horizon's and the supervision's part of the summary.
fn supervision(sc: &Scenario, r: &Reports) -> Supervision {
    let h = sc.rates.control_period_s;
    let ss = &r.plant.safe_stop;
    Supervision {
        late_periods: ss.deadline_misses,
        periods_on_horizon: ss.periods_on_horizon,
        periods_held: ss.periods_held,
        longest_open_loop: ss.longest_open_loop,
        horizon_exhaustions: ss.horizon_exhaustions,
        budget_exhaustions: ss.budget_exhaustions,
        counter_trips: ss.counter_trips,
        miss_counter_max: ss.miss_counter_max,
        horizons_published: r.controller.horizons_published,
        horizons_received: ss.horizons_received,
        horizon_periods: sc.horizon_len() as u64,
        supervision_budget_periods: sc.supervision.budget_periods(h),
        supervision_miss_limit: sc.supervision.limit(h),
        periods_in_safe_stop: ss.periods_in_safe_stop,
        fault_stops: ss.fault_stops,
    }
}

/// The run's final θ̂, ρ̂ and β: from the last telemetry and bounds, or the initial ones.
pub fn final_state(
    sc: &Scenario,
    last_tel: Option<&Telemetry>,
    last_bounds: Option<&Bounds>,
    ctl: &ControllerReport,
) -> FinalState {
    let p = sc.n_params();
    let smi0 = SmiCore::from_scenario(sc);
    let (bl0, bu0) = smi0.bounds();
    let Some(t) = last_tel else {
        return FinalState {
            theta_hat: sc.controller.theta_hat0.clone(),
            rho_l: sc.controller.rho_lower0.clone(),
            rho_u: sc.controller.rho_upper0.clone(),
            beta_l: bl0.to_vec(),
            beta_u: bu0.to_vec(),
            smi: SmiCounters::default(),
            beta_entries_ignored: 0,
            bounds_frozen: 0,
            relocation: RelocationCounters::default(),
        };
    };
    FinalState {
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
        beta_entries_ignored: ctl.beta_entries_ignored,
        bounds_frozen: ctl.bounds_frozen,
        relocation: RelocationCounters {
            consistent_beta: ctl.consistent_beta,
            relocations: ctl.relocations,
            first_relocation_t: ctl.first_relocation_s,
            evidence_conflicts: ctl.evidence_conflicts,
        },
    }
}
