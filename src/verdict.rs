//! What happened in a run, as typed events, and the one verdict derived from them.
//!
//! Every run (`simulate`, `run`) ends with a list of [`Event`]s: a process lost, a drive
//! fault, safe stops, samples lost, a run too short for its metrics, … Each kind has one
//! [`Severity`]. [`verdict`] takes the most severe event (the first such, in time order) as
//! the run's cause, and from it the three things a user reads: `status` in summary.json,
//! the printed `verdict:` line, and the exit code. They cannot contradict each other,
//! because nothing else computes them (docs/run-folder.md, "Status, verdict and exit code").

use crate::summary::RunStatus;
use serde::{Deserialize, Serialize};
use smiarc_ipc::plant_side::{FaultKind, PlantFault};

/// How bad an event is, least to most; the verdict's word is its cause's severity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Severity {
    /// Worth knowing, changes nothing (a process that ended at the run's end, a link event):
    /// a run with no worse event is healthy.
    Healthy,
    /// The run is too short for what its summary reports (the last-2-s metrics).
    Short,
    /// The run went on in a degraded way that the stack handled (safe stops, samples lost,
    /// an identifier lost with ρ̂ held, a controller that rejoined).
    Degraded,
    /// Ctrl-C or SIGTERM ended it early.
    Interrupted,
    /// The plant side faulted (drive, encoder, device): it safe-stopped at once.
    Faulted,
    /// The run failed: a process lost for good, a peer stale, no progress, a limit hit.
    Failed,
}

impl Severity {
    /// Its name in summary.json (`verdict.kind`).
    pub fn name(self) -> &'static str {
        match self {
            Severity::Healthy => "healthy",
            Severity::Short => "short",
            Severity::Degraded => "degraded",
            Severity::Interrupted => "interrupted",
            Severity::Faulted => "faulted",
            Severity::Failed => "failed",
        }
    }
}

/// A run's events, by kind (`kind` in summary.json's `events`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EventKind {
    /// A process ended at the run's end (or after it); `ok`: with exit status 0.
    ProcessExited { role: String, how: String, ok: bool },
    /// A process ended before the run's end. `rejoined`: a restarted one was heard from
    /// afterwards; `ends_run`: the launcher ended the run for it.
    ProcessLost { role: String, how: String, rejoined: bool, ends_run: bool },
    /// A process announced FAILED (e.g. it found its input stale).
    ProcessFailed { role: String, reason: String },
    /// The plant side faulted (`plant.json` `faults`).
    PlantFault { fault: FaultKind, code: Option<String>, k: u64 },
    /// The supervision safe-stopped the plant (horizon, budget or miss counter); `fault`
    /// stops are the plant faults' own and are counted apart.
    SafeStops { supervision: u64, budget: u64, horizon: u64, counter: u64, fault: u64, periods_in_safe_stop: u64 },
    /// Samples lost in transport (gaps in k at the identifier or the controller).
    SamplesLost { n: u64 },
    /// The controller rode out silences of the plant longer than its stale limit.
    PlantOutages { n: u64, longest_ms: f64 },
    /// Ctrl-C or SIGTERM.
    Interrupted,
    /// The launcher ended the run: the wall-clock limit, no progress in lock-step, lost
    /// lock-step telemetry.
    Aborted { reason: String },
    /// The plant side ended before the planned end, and nothing else says why (a plant side
    /// that stopped early and exited 0).
    EndedEarly { periods_run: u64, periods_planned: u64 },
    /// The run is shorter than the window of its last-2-s metrics.
    ShortRun { duration_s: f64, window_s: f64 },
    /// A remote identifier's link (Zenoh) event.
    Link,
}

impl EventKind {
    /// The kind's severity (the only place it is decided).
    pub fn severity(&self) -> Severity {
        match self {
            EventKind::ProcessExited { ok: true, .. } | EventKind::Link => Severity::Healthy,
            // it did its part, but did not end cleanly (a bridge that failed to disable)
            EventKind::ProcessExited { ok: false, .. } => Severity::Degraded,
            EventKind::ShortRun { .. } => Severity::Short,
            EventKind::ProcessLost { ends_run: true, .. } => Severity::Failed,
            EventKind::ProcessLost { role, rejoined, .. } => match role.as_str() {
                "plant" => Severity::Failed,
                "controller" if !rejoined => Severity::Failed,
                _ => Severity::Degraded,
            },
            EventKind::ProcessFailed { .. } | EventKind::Aborted { .. } | EventKind::EndedEarly { .. } => {
                Severity::Failed
            }
            EventKind::PlantFault { .. } => Severity::Faulted,
            EventKind::SafeStops { .. } | EventKind::SamplesLost { .. } | EventKind::PlantOutages { .. } => {
                Severity::Degraded
            }
            EventKind::Interrupted => Severity::Interrupted,
        }
    }
}

/// One event: when (s into the run; none for a count over the whole run), what, and the
/// sentence a user reads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub t_s: Option<f64>,
    #[serde(flatten)]
    pub kind: EventKind,
    pub text: String,
}

impl Event {
    pub fn new(t_s: Option<f64>, kind: EventKind, text: impl Into<String>) -> Self {
        Event { t_s: t_s.map(round_ns), kind, text: text.into() }
    }

    pub fn severity(&self) -> Severity {
        self.kind.severity()
    }

    /// A plant-side fault from `plant.json`.
    pub fn plant_fault(f: &PlantFault) -> Self {
        let kind = EventKind::PlantFault { fault: f.kind, code: f.code.clone(), k: f.k };
        Event::new(Some(f.t_s), kind, format!("{}: the plant side safe-stopped", f.line()))
    }

    /// The line the printed summary shows.
    pub fn line(&self) -> String {
        match self.t_s {
            Some(t) => format!("{t:>8.3} s  {}", self.text),
            None => format!("{:>10}  {}", "", self.text),
        }
    }
}

/// A time in seconds rounded to the nanosecond (so that 5.9999 + 0.0001 reads 6, not
/// 6.000000000000001).
pub fn round_ns(s: f64) -> f64 {
    if s.is_finite() {
        (s * 1e9).round() / 1e9
    } else {
        s
    }
}

/// The run's verdict: its word, its sentence, `status` and the exit code.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    pub kind: Severity,
    pub text: String,
}

impl Verdict {
    /// summary.json's `status`: ok for a healthy, short or degraded run.
    pub fn status(&self) -> RunStatus {
        match self.kind {
            Severity::Healthy | Severity::Short | Severity::Degraded => RunStatus::Ok,
            Severity::Interrupted => RunStatus::Interrupted,
            Severity::Faulted => RunStatus::Faulted,
            Severity::Failed => RunStatus::Failed,
        }
    }

    /// The exit code of `smiarc run` and `smiarc simulate`: 0 ok, 1 failed, 3 faulted,
    /// 130 interrupted.
    pub fn exit_code(&self) -> u8 {
        match self.status() {
            RunStatus::Ok => 0,
            RunStatus::Failed => 1,
            RunStatus::Faulted => 3,
            RunStatus::Interrupted => 130,
        }
    }

    /// summary.json's `error`: why the run did not end as planned (none when ok).
    pub fn error(&self) -> Option<String> {
        (self.status() != RunStatus::Ok).then(|| self.text.clone())
    }
}

/// The healthy verdict's sentence.
pub const HEALTHY: &str = "healthy: no fault, no process lost, no safe stop, no sample lost";

/// The verdict of a run with these events: the first of the most severe is the cause; the
/// others of the same severity are counted in the sentence.
pub fn verdict(events: &[Event]) -> Verdict {
    let worst = events.iter().map(Event::severity).max().unwrap_or(Severity::Healthy);
    let mut causes = events.iter().filter(|e| e.severity() == worst);
    let Some(first) = causes.next().filter(|_| worst > Severity::Healthy) else {
        return Verdict { kind: Severity::Healthy, text: HEALTHY.into() };
    };
    let more = causes.count();
    // the time, where the event's sentence does not say it already
    let at = first.t_s.map(|t| format!(" at {t:.3} s")).filter(|a| !first.text.contains(&a[4..])).unwrap_or_default();
    let also = if more > 0 { format!(" (and {more} more, see events)") } else { String::new() };
    let word = if worst == Severity::Short { "too short" } else { worst.name() };
    let hint = match (&first.kind, worst) {
        (EventKind::SafeStops { supervision, .. }, Severity::Degraded) if *supervision > 0 => {
            "; a stall longer than the budget, or frequent misses: see `smiarc doctor`"
        }
        _ => "",
    };
    Verdict { kind: worst, text: format!("{word}: {}{at}{also}{hint}", first.text) }
}

/// The events of a whole run's counts (no time): safe stops, samples lost, plant outages.
pub fn count_events(
    ss: &smiarc_ipc::plant_side::SafeStopCounters,
    samples_lost: u64,
    outages: (u64, f64),
) -> Vec<Event> {
    let mut e = vec![];
    let supervision = ss.budget_exhaustions + ss.horizon_exhaustions + ss.counter_trips;
    if ss.safe_stops > 0 {
        let text = format!(
            "{} safe stop(s): {} by the supervision ({} budget, {} horizon, {} counter), {} by a fault; {} periods in safe stop",
            ss.safe_stops,
            supervision,
            ss.budget_exhaustions,
            ss.horizon_exhaustions,
            ss.counter_trips,
            ss.fault_stops,
            ss.periods_in_safe_stop
        );
        let kind = EventKind::SafeStops {
            supervision,
            budget: ss.budget_exhaustions,
            horizon: ss.horizon_exhaustions,
            counter: ss.counter_trips,
            fault: ss.fault_stops,
            periods_in_safe_stop: ss.periods_in_safe_stop,
        };
        e.push(Event::new(None, kind, text));
    }
    if samples_lost > 0 {
        let text = format!("{samples_lost} samples lost in transport");
        e.push(Event::new(None, EventKind::SamplesLost { n: samples_lost }, text));
    }
    if outages.0 > 0 {
        let text = format!(
            "controller: {} plant outage(s) ridden out, the longest {:.1} ms without a sample",
            outages.0, outages.1
        );
        e.push(Event::new(None, EventKind::PlantOutages { n: outages.0, longest_ms: outages.1 }, text));
    }
    e
}

/// A run shorter than the metrics' window: its event.
pub fn short_run(duration_s: f64, window_s: f64) -> Option<Event> {
    (duration_s < window_s).then(|| {
        let text = format!(
            "the run is {} s long, shorter than the {window_s} s window of the last-2-s metrics: they cover the whole run, start-up included",
            round_ns(duration_s)
        );
        Event::new(None, EventKind::ShortRun { duration_s: round_ns(duration_s), window_s }, text)
    })
}

#[cfg(test)]
mod tests;
