//! The latency benchmark's outputs: the machine, the markdown table (with each row's ratio
//! to `iceoryx2-raw`, to the paced `iceoryx2-paced` and to `cacheline`), the issues'
//! targets as measured ratios, and the JSON object.

use crate::hist::Pcts;
use crate::stack::Throughput;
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

/// The analysis variants `--cases` also takes (docs/performance.md, "Where the time goes"):
/// (name, what it is). `stack-paced-m<N>` stands for any whole N.
pub const VARIANTS: [(&str, &str); 10] = [
    ("iceoryx2-paced-spin", "iceoryx2-paced, the pong spinning through the whole period"),
    ("iceoryx2-copy", "iceoryx2-raw with copied instead of loaned samples"),
    ("iceoryx2-buf2", "iceoryx2-raw with a subscriber buffer of 2"),
    ("iceoryx2-2sub", "iceoryx2-raw with a second subscriber"),
    ("iceoryx2-paced-2sub", "iceoryx2-paced with a second subscriber"),
    ("iceoryx2-exp4", "iceoryx2-raw keeping 4 expired samples"),
    ("stack-spin-plantspin", "stack-spin, the plant spinning through its whole period"),
    ("stack-paced", "`smiarc run`'s default: paced controller, SCHED_FIFO 70 (as stack-default)"),
    ("stack-spin-fifo", "stack-spin at SCHED_FIFO 70 (the kernel's RT throttling applies)"),
    ("stack-paced-m<N>", "stack-paced, the controller waking N µs before the sample is due"),
];

/// The help of `--cases`, from [`CASES`] and [`VARIANTS`] (so it cannot name a number of
/// cases that does not run).
pub fn cases_help() -> String {
    let variants: Vec<String> = VARIANTS.iter().map(|(n, what)| format!("{n} ({what})")).collect();
    format!(
        "Cases to run, comma-separated (default: all {} of a default run: {}). Analysis variants: {}.",
        CASES.len(),
        CASES.join(", "),
        variants.join("; ")
    )
}

/// One argument as a POSIX shell reads it back: as is when it holds only characters no
/// shell treats specially, else in single quotes.
pub fn shell_quote(arg: &str) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "-_./=:,@+%".contains(c);
    if !arg.is_empty() && arg.chars().all(plain) {
        arg.to_string()
    } else {
        format!("'{}'", arg.replace('\'', "'\\''"))
    }
}

/// The command line that was run: its argv (the executable as it was invoked, then every
/// argument), quoted for a shell.
pub fn command_line(argv: &[String]) -> String {
    argv.iter().map(|a| shell_quote(a)).collect::<Vec<_>>().join(" ")
}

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

/// The throughput target of issue 4: `simulate` at ≥ 300× real time.
pub const THROUGHPUT_TARGET: f64 = 300.0;

/// The shortest run the throughput target is judged on, simulated s: the length of a
/// default benchmark's throughput runs (20 s). A shorter run (`--quick`: 1 s) is dominated
/// by what does not scale with its length (building the scenario, creating the run folder
/// and its files, writing summary.json), so its factor says nothing about the target.
pub const THROUGHPUT_JUDGED_FROM_S: f64 = 20.0;

/// A throughput run against [`THROUGHPUT_TARGET`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ThroughputVerdict {
    Met,
    Missed,
    /// Too short a run to judge ([`THROUGHPUT_JUDGED_FROM_S`]).
    NotJudged,
    /// No target for this run (the lock-step stack).
    NoTarget,
}

/// The verdict on one throughput run: only `simulate` has the target, and only on a run of
/// at least [`THROUGHPUT_JUDGED_FROM_S`].
pub fn throughput_verdict(t: &Throughput) -> ThroughputVerdict {
    if !t.what.starts_with("simulate") {
        ThroughputVerdict::NoTarget
    } else if t.simulated_s < THROUGHPUT_JUDGED_FROM_S * (1.0 - 1e-9) {
        ThroughputVerdict::NotJudged
    } else if t.realtime_factor >= THROUGHPUT_TARGET {
        ThroughputVerdict::Met
    } else {
        ThroughputVerdict::Missed
    }
}

impl ThroughputVerdict {
    /// The report's cell.
    pub fn cell(&self) -> String {
        match self {
            ThroughputVerdict::Met => "met".into(),
            ThroughputVerdict::Missed => "**missed**".into(),
            ThroughputVerdict::NotJudged => {
                format!("not judged: too short a run (judged from {THROUGHPUT_JUDGED_FROM_S} s)")
            }
            ThroughputVerdict::NoTarget => "—".into(),
        }
    }
}

/// The throughput table of latency.md.
pub fn throughput_table(t: &[Throughput]) -> String {
    let mut s = format!(
        "| run | simulated s | wall s (each repetition) | simulated s per wall s | ≥ {THROUGHPUT_TARGET}× | note |\n|---|---|---|---|---|---|\n"
    );
    for x in t {
        let walls: Vec<String> = x.wall_s.iter().map(|w| format!("{w:.3}")).collect();
        s.push_str(&format!(
            "| {} | {} | {} | {:.0}× | {} | {} |\n",
            x.what,
            x.simulated_s,
            walls.join(", "),
            x.realtime_factor,
            throughput_verdict(x).cell(),
            x.note
        ));
    }
    s
}

/// A throughput run in latency.json: its fields and its verdict.
#[derive(Debug, Clone, Serialize)]
pub struct JsonThroughput<'a> {
    #[serde(flatten)]
    pub run: &'a Throughput,
    pub target: ThroughputVerdict,
}

impl<'a> From<&'a Throughput> for JsonThroughput<'a> {
    fn from(run: &'a Throughput) -> Self {
        JsonThroughput { run, target: throughput_verdict(run) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn every_case_of_a_run_has_its_own_colour_and_every_known_case_its_own_style() {
        let colours: HashSet<_> =
            (0..CASES.len()).map(|i| smiarc_plots::series_style::latency_style(i).colour).collect();
        assert_eq!(colours.len(), CASES.len(), "two of the {} default cases share a colour", CASES.len());
        let all = CASES.len() + VARIANTS.len();
        let styles: HashSet<_> = (0..all).map(smiarc_plots::series_style::latency_style).collect();
        assert_eq!(styles.len(), all, "the {all} cases and variants do not all get a style of their own");
    }

    #[test]
    fn the_cases_help_names_every_case_and_their_number() {
        let h = cases_help();
        for c in CASES.iter().chain(VARIANTS.iter().map(|(n, _)| n)) {
            assert!(h.contains(c), "`{c}` missing from: {h}");
        }
        assert!(h.contains(&format!("all {} of a default run", CASES.len())), "{h}");
    }

    #[test]
    fn the_command_line_is_the_argv_quoted_for_a_shell() {
        let argv: Vec<String> = ["/x/target/release/latency", "--quick", "--out", "/tmp/a b", "--prefix", "it's", ""]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(command_line(&argv), r#"/x/target/release/latency --quick --out '/tmp/a b' --prefix 'it'\''s' ''"#);
        assert_eq!(command_line(&argv[..1]), "/x/target/release/latency");
        assert_eq!(shell_quote("--cases=stack-spin,uds"), "--cases=stack-spin,uds");
        assert_eq!(shell_quote("$HOME"), "'$HOME'");
    }

    fn run(what: &str, simulated_s: f64, factor: f64) -> Throughput {
        Throughput {
            what: what.into(),
            simulated_s,
            wall_s: vec![simulated_s / factor],
            realtime_factor: factor,
            note: String::new(),
        }
    }

    #[test]
    fn a_short_throughput_run_is_not_judged_a_full_one_is() {
        use ThroughputVerdict::*;
        assert_eq!(throughput_verdict(&run("simulate, records none", 1.0, 150.0)), NotJudged);
        assert_eq!(throughput_verdict(&run("simulate, records none", 1.0, 900.0)), NotJudged);
        assert_eq!(throughput_verdict(&run("simulate, records none", 20.0, 310.0)), Met);
        assert_eq!(throughput_verdict(&run("simulate, records none", 20.0, 290.0)), Missed);
        assert_eq!(throughput_verdict(&run("lock-step stack (3 processes), trace_every 1", 20.0, 20.0)), NoTarget);
        let quick = throughput_table(&[run("simulate, records none", 1.0, 150.0)]);
        assert!(
            quick.contains("not judged: too short a run (judged from 20 s)") && !quick.contains("missed"),
            "{quick}"
        );
        let full = throughput_table(&[run("simulate, records none", 20.0, 150.0)]);
        assert!(full.contains("**missed**"), "{full}");
        let j = serde_json::to_value(JsonThroughput::from(&run("simulate, records none", 1.0, 150.0))).unwrap();
        assert_eq!(j["target"], "not_judged");
        assert_eq!(j["simulated_s"], 1.0);
    }
}
