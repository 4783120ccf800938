//! The latency benchmark's outputs: the machine, the markdown table (with each row's ratio
//! to `iceoryx2-raw`, to the paced `iceoryx2-paced` and to `cacheline`), the issues'
//! targets as measured ratios, and the JSON object.

use crate::hist::Pcts;
use serde::Serialize;

/// The cases of a default run: issue 4's (a)–(f), then issue 11's paced raw ping-pong (the
/// floor of a plant that publishes once per period) and the default `smiarc run` mode, and
/// issue 12's `stack-spin-top` (stack-spin with `smiarc top` attached).
pub const CASES: [&str; 9] = [
    "stack-spin",
    "iceoryx2-raw",
    "uds",
    "crossbeam",
    "stack-event",
    "cacheline",
    "iceoryx2-paced",
    "stack-default",
    "stack-spin-top",
];

/// Where the numbers come from.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    pub nproc: usize,
    pub cpu_model: String,
    pub kernel: String,
    pub clocksource: String,
    pub loadavg_start: String,
    pub loadavg_end: String,
}

fn read_trim(path: &str) -> String {
    std::fs::read_to_string(path).map(|s| s.trim().to_string()).unwrap_or_else(|_| "?".into())
}

/// The 1-, 5- and 15-minute load averages.
pub fn loadavg() -> String {
    read_trim("/proc/loadavg").split_whitespace().take(3).collect::<Vec<_>>().join(" ")
}

impl Machine {
    pub fn probe() -> Machine {
        let cpu = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let cpu_model = cpu
            .lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split(':').nth(1))
            .map(|s| s.trim().to_string())
            .unwrap_or_else(|| "?".into());
        Machine {
            nproc: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
            cpu_model,
            kernel: read_trim("/proc/sys/kernel/osrelease"),
            clocksource: read_trim("/sys/devices/system/clocksource/clocksource0/current_clocksource"),
            loadavg_start: loadavg(),
            loadavg_end: String::new(),
        }
    }
}

/// One case's merged result.
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    pub name: String,
    pub pcts: Pcts,
    /// Stack cases: commands that missed the plant's deadline (not in the histogram).
    pub deadline_misses: Option<u64>,
    /// An error of one of its rounds (the case may still have data from the others).
    pub errors: Vec<String>,
}

/// The JSON case object of the issue: exactly these fields.
#[derive(Debug, Clone, Serialize)]
pub struct JsonCase {
    pub name: String,
    pub p50_ns: u64,
    pub p90_ns: u64,
    pub p99_ns: u64,
    pub p999_ns: u64,
    pub p9999_ns: u64,
    pub max_ns: u64,
    pub round_trips: u64,
}

impl From<&CaseResult> for JsonCase {
    fn from(c: &CaseResult) -> Self {
        let p = &c.pcts;
        JsonCase {
            name: c.name.clone(),
            p50_ns: p.p50,
            p90_ns: p.p90,
            p99_ns: p.p99,
            p999_ns: p.p999,
            p9999_ns: p.p9999,
            max_ns: p.max,
            round_trips: p.count,
        }
    }
}

/// ns → "1.23 µs" style, 3 significant digits.
pub fn us(ns: u64) -> String {
    let v = ns as f64 / 1000.0;
    if v >= 100.0 {
        format!("{v:.0}")
    } else if v >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

fn ratio(a: u64, b: u64) -> String {
    if b == 0 || a == 0 {
        "—".into()
    } else {
        format!("{:.2}", a as f64 / b as f64)
    }
}

fn find<'a>(cases: &'a [CaseResult], name: &str) -> Option<&'a CaseResult> {
    cases.iter().find(|c| c.name == name)
}

/// The markdown table: percentiles in µs, round trips, deadline misses, ratios.
pub fn markdown_table(cases: &[CaseResult]) -> String {
    let raw = find(cases, "iceoryx2-raw").map(|c| c.pcts).unwrap_or_default();
    let paced = find(cases, "iceoryx2-paced").map(|c| c.pcts).unwrap_or_default();
    let floor = find(cases, "cacheline").map(|c| c.pcts).unwrap_or_default();
    let mut s = String::from(
        "| case | p50 µs | p90 µs | p99 µs | p99.9 µs | p99.99 µs | max µs | round trips | deadline misses | p50 / raw | p99 / raw | p50 / paced raw | p99 / paced raw | p50 / cacheline | p99 / cacheline |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for c in cases {
        let p = &c.pcts;
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            c.name,
            us(p.p50),
            us(p.p90),
            us(p.p99),
            us(p.p999),
            us(p.p9999),
            us(p.max),
            p.count,
            c.deadline_misses.map(|m| m.to_string()).unwrap_or_else(|| "—".into()),
            ratio(p.p50, raw.p50),
            ratio(p.p99, raw.p99),
            ratio(p.p50, paced.p50),
            ratio(p.p99, paced.p99),
            ratio(p.p50, floor.p50),
            ratio(p.p99, floor.p99),
        ));
    }
    s
}

/// One target of the issue, as measured.
#[derive(Debug, Clone, Serialize)]
pub struct Target {
    pub what: String,
    pub limit: String,
    pub measured: String,
    pub met: Option<bool>,
}

/// The latency targets of issues 4 and 11 (the step-cost and throughput targets are
/// checked by `steps-table` and the throughput section).
pub fn latency_targets(cases: &[CaseResult]) -> Vec<Target> {
    let get = |n: &str| find(cases, n).map(|c| c.pcts).filter(|p| p.count > 0);
    let (stack, raw, uds) = (get("stack-spin"), get("iceoryx2-raw"), get("uds"));
    let (paced, default) = (get("iceoryx2-paced"), get("stack-default"));
    let mut t = vec![];
    let mut push = |what: &str, limit: &str, v: Option<f64>, ok: fn(f64) -> bool| {
        t.push(Target {
            what: what.into(),
            limit: limit.into(),
            measured: v.map(|v| format!("{v:.2}×")).unwrap_or_else(|| "—".into()),
            met: v.map(ok),
        })
    };
    push(
        "stack-spin p50 / iceoryx2-raw p50",
        "≤ 1.25×",
        stack.zip(raw).map(|(s, r)| s.p50 as f64 / r.p50 as f64),
        |v| v <= 1.25,
    );
    push(
        "stack-spin p99 / iceoryx2-paced p99",
        "≤ 1.5×",
        stack.zip(paced).map(|(s, r)| s.p99 as f64 / r.p99 as f64),
        |v| v <= 1.5,
    );
    push(
        "stack-spin p99 / iceoryx2-raw p99",
        "≤ 5×",
        stack.zip(raw).map(|(s, r)| s.p99 as f64 / r.p99 as f64),
        |v| v <= 5.0,
    );
    push(
        "stack-default p99 / stack-spin p99",
        "≤ 2×",
        default.zip(stack).map(|(d, s)| d.p99 as f64 / s.p99 as f64),
        |v| v <= 2.0,
    );
    push("uds p50 / stack-spin p50", "≥ 20×", stack.zip(uds).map(|(s, u)| u.p50 as f64 / s.p50 as f64), |v| {
        v >= 20.0
    });
    // issue 12: `smiarc top` only observes; the limits leave room for the machine's noise
    // between two cases of one round
    let top = get("stack-spin-top");
    push(
        "stack-spin-top p50 / stack-spin p50 (top attached)",
        "≤ 1.1×",
        top.zip(stack).map(|(t, s)| t.p50 as f64 / s.p50 as f64),
        |v| v <= 1.1,
    );
    push(
        "stack-spin-top p99 / stack-spin p99 (top attached)",
        "≤ 1.25×",
        top.zip(stack).map(|(t, s)| t.p99 as f64 / s.p99 as f64),
        |v| v <= 1.25,
    );
    t
}

pub fn targets_table(t: &[Target]) -> String {
    let mut s = String::from("| target | limit | measured | |\n|---|---|---|---|\n");
    for x in t {
        let m = match x.met {
            Some(true) => "met",
            Some(false) => "**missed**",
            None => "not measured",
        };
        s.push_str(&format!("| {} | {} | {} | {} |\n", x.what, x.limit, x.measured, m));
    }
    s
}
