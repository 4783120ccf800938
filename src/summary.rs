//! `summary.json`: what a run reports, with the exact field names of the project's issues.
//! Bounds are `{ "lower": [...], "upper": [...] }` in the order of `parameter_names`.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Bounds {
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl Bounds {
    pub fn new(lower: &[f64], upper: &[f64]) -> Self {
        Bounds { lower: lower.to_vec(), upper: upper.to_vec() }
    }
    pub fn widths(&self) -> Vec<f64> {
        self.lower.iter().zip(&self.upper).map(|(l, u)| u - l).collect()
    }
}

/// The input the desired trajectory needs for the identified bounds β (from a consistent
/// SMI step), against u_max (controller/src/feasibility.rs).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct InputNeed {
    /// When β showed it, s.
    pub t_s: f64,
    /// Needed at least, for every θ inside β, N.
    pub at_least_n: f64,
    /// Needed at β's centre θc, N.
    pub at_center_n: f64,
    pub u_max_n: f64,
}

impl InputNeed {
    /// The one-line warning of an infeasible task.
    pub fn infeasible_line(&self) -> String {
        format!(
            "infeasible task: from t = {:.2} s the identified bounds show that the trajectory needs at least \
             {:.1} N (about {:.1} N at the estimate θc) against u_max = {} N",
            self.t_s, self.at_least_n, self.at_center_n, self.u_max_n
        )
    }
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// It ran to its planned end.
    Ok,
    /// Ctrl-C or SIGTERM ended it early.
    Interrupted,
    /// A process failed or the run could not go on (`error` says why).
    Failed,
    /// The plant side faulted (a drive, encoder or device fault: the plant safe-stopped at
    /// once; `events` names the fault and its code).
    Faulted,
}

impl RunStatus {
    /// The name in summary.json.
    pub fn as_str(self) -> &'static str {
        match self {
            RunStatus::Ok => "ok",
            RunStatus::Interrupted => "interrupted",
            RunStatus::Failed => "failed",
            RunStatus::Faulted => "faulted",
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    pub scenario: String,
    pub controller: String,
    pub status: RunStatus,
    /// Why the run did not end as planned (with `status` ≠ ok).
    pub error: Option<String>,
    /// The run stopped before its planned end (interrupted, failed, or a plant side that
    /// ended early). Periods whose telemetry was superseded or lost do not make a run
    /// partial: `steps` and `trace_rows` tell them apart.
    pub partial: bool,
    /// The one verdict (healthy, short, degraded, interrupted, faulted, failed) and its
    /// sentence, from `events` ([`crate::verdict::verdict`]): `status`, `error` and the exit
    /// code come from it.
    pub verdict: crate::verdict::Verdict,
    /// What happened, typed, in time order (counts over the whole run last).
    pub events: Vec<crate::verdict::Event>,
    /// The data recorded, s (from the first to the last recorded period).
    pub duration_s: f64,
    /// The scenario's duration.
    pub duration_planned_s: f64,
    pub control_period_s: f64,
    pub smi_period_s: f64,
    pub parameter_names: Vec<String>,
    /// θ's units, in the same order (`model.parameter_units`, or derived from the basis).
    pub parameter_units: Vec<String>,
    /// Over the last 2 s of the recorded data; null without data.
    pub max_abs_error_last2s: Option<f64>,
    pub rms_error_last2s: Option<f64>,
    pub max_abs_error: Option<f64>,
    pub max_abs_u: Option<f64>,
    pub saturated_fraction: Option<f64>,
    pub theta_true: Vec<f64>,
    pub theta_hat_final: Vec<f64>,
    pub bounds_initial: Bounds,
    pub bounds_final: Bounds,
    /// Final width / initial width per parameter.
    pub width_ratio_final: Vec<f64>,
    /// The last SMI bounds β.
    pub beta_final: Bounds,
    pub theta_inside_bounds_always: bool,
    pub first_time_theta_outside_s: Option<f64>,
    /// `controller.bounds_rule`: shrink or follow_smi.
    pub bounds_rule: String,
    /// Relocations of ρ̂ by `follow_smi` (0 or 1).
    pub relocations: u64,
    pub first_relocation_s: Option<f64>,
    /// θ inside ρ̂ at every period from the relocation on (null: no relocation).
    pub theta_inside_bounds_since_relocation: Option<bool>,
    /// β's the identifier flagged consistent (counted by `follow_smi` only).
    pub consistent_beta: u64,
    /// Consistent β entries that contradicted the earlier evidence (`follow_smi`).
    pub evidence_conflicts: u64,
    /// The first time the identified bounds showed that the task needs more than u_max.
    pub infeasible: Option<InputNeed>,
    /// The input the task needs for the last consistent β.
    pub required_input: Option<InputNeed>,
    pub obe_updates: u64,
    pub obe_skipped: u64,
    pub obe_divergences: u64,
    pub obe_resets: u64,
    pub beta_entries_ignored: u64,
    pub bounds_frozen: u64,
    pub max_normalized_residual_true_theta: f64,
    pub steps: u64,
    pub trace_rows: u64,
    pub trace_sha256: String,
    pub wall_time_s: f64,
    pub run_dir: String,
    /// Fields only stack runs have.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub stack: Option<crate::stack_summary::StackSummary>,
}

impl Summary {
    /// A short human-readable table.
    pub fn human(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!(
            "scenario {}  controller {}  {} s at {} Hz (SMI every {} s)\n",
            self.scenario,
            self.controller,
            smiarc_contract::text::secs(self.duration_s),
            (1.0 / self.control_period_s).round(),
            smiarc_contract::text::secs(self.smi_period_s)
        ));
        if self.partial {
            s.push_str(&format!(
                "  partial: {:.3} s of {} s recorded (the run stopped before its end)\n",
                self.duration_s, self.duration_planned_s
            ));
        }
        let m = |v: Option<f64>| v.map(|v| format!("{v:.3e} m")).unwrap_or_else(|| "— (no data)".into());
        s.push_str(&format!("  max |e| last 2 s   {}\n", m(self.max_abs_error_last2s)));
        s.push_str(&format!("  rms e last 2 s     {}\n", m(self.rms_error_last2s)));
        s.push_str(&format!(
            "  max |u|            {}   saturated {}\n",
            self.max_abs_u.map(|u| format!("{u:.3}")).unwrap_or_else(|| "—".into()),
            self.saturated_fraction.map(|f| format!("{:.2} %", 100.0 * f)).unwrap_or_else(|| "—".into())
        ));
        s.push_str(&format!("  θ inside ρ̂ always  {}\n", self.theta_inside_bounds_always));
        if let Some(tr) = self.first_relocation_s {
            s.push_str(&format!(
                "  bounds rule {}: ρ̂ relocated at t = {:.2} s; θ inside ρ̂ since {}\n",
                self.bounds_rule,
                tr,
                self.theta_inside_bounds_since_relocation.unwrap_or(false)
            ));
        }
        if let Some(need) = &self.infeasible {
            s.push_str(&format!("  WARNING {}\n", need.infeasible_line()));
        } else if let Some(need) = &self.required_input {
            s.push_str(&format!(
                "  required input     ≥ {:.1} N (≈ {:.1} N at θc) of u_max = {} N\n",
                need.at_least_n, need.at_center_n, need.u_max_n
            ));
        }
        s.push_str(&format!(
            "  OBE updates {} skipped {} divergences {}   max true residual {:.3}\n",
            self.obe_updates, self.obe_skipped, self.obe_divergences, self.max_normalized_residual_true_theta
        ));
        s.push_str("  parameter  unit        true    θ̂ final     ρ̂_l        ρ̂_u     width/initial\n");
        for (i, name) in self.parameter_names.iter().enumerate() {
            s.push_str(&format!(
                "  {:<8} {:<8} {:>9.4} {:>10.4} {:>10.4} {:>10.4} {:>10.4}\n",
                name,
                self.parameter_units.get(i).map(String::as_str).unwrap_or(""),
                self.theta_true[i],
                self.theta_hat_final[i],
                self.bounds_final.lower[i],
                self.bounds_final.upper[i],
                self.width_ratio_final[i]
            ));
        }
        if let Some(st) = &self.stack {
            s.push_str(&stack_health(st));
        }
        if !self.events.is_empty() {
            s.push_str("  events:\n");
            for e in &self.events {
                s.push_str(&format!("    {}\n", e.line()));
            }
        }
        s.push_str(&format!("  verdict: {} (status {})\n", self.verdict.text, self.status.as_str()));
        s.push_str(&format!("  trace {} ({} rows)  wall {:.2} s\n", self.run_dir, self.trace_rows, self.wall_time_s));
        s
    }
}

/// The stack's health in the human summary: late periods and how they were bridged, safe
/// stops, samples lost (the verdict is the summary's own, from its events).
fn stack_health(st: &crate::stack_summary::StackSummary) -> String {
    let sv = &st.supervision;
    let samples = st.samples_published.max(1);
    let late = sv.late_periods;
    let mut s = format!(
        "  stack: {} late periods ({:.2} %), {} on the horizon, {} held, longest open loop {} periods\n",
        late,
        100.0 * late as f64 / samples as f64,
        sv.periods_on_horizon,
        sv.periods_held,
        sv.longest_open_loop
    );
    s.push_str(&format!(
        "         {} safe stops ({} budget, {} horizon, {} counter, {} fault), {} periods in safe stop, {} samples lost, {} invalid messages\n",
        st.safe_stops,
        sv.budget_exhaustions,
        sv.horizon_exhaustions,
        sv.counter_trips,
        sv.fault_stops,
        sv.periods_in_safe_stop,
        st.samples_lost,
        st.invalid_messages
    ));
    s
}
