//! Claims that a host stall can spoil (issue 31): one rule for every test that makes a
//! run again. Each attempt ends in one of three ways:
//! - [`Attempt::Proven`]: the full claim held; the test passes on it.
//! - [`Attempt::Spoiled`]: the host stalled the run, and the stack's own counters say so
//!   (the evidence is kept: `held_up_max_ns`, a watchdog fault 0x8130 in both the
//!   emulator's and the bridge's report, a supervision stop after a silence longer than the
//!   budget, …). Never decided on a message's text.
//! - a panic: the claim failed. It is never caught and never retried.
//!
//! When every attempt was spoiled, the claim was not proven on this host: the claim and
//! the evidence of each attempt are appended to the "not proven" list
//! (`SMIARC_NOT_PROVEN_FILE`, default `target/not-proven.txt`), and the test fails unless
//! `SMIARC_NOT_PROVEN_OK=1` (.ci/run sets it, and fails with more than 2 such claims).
//! docs/testing.md.

use std::io::Write;

/// How one attempt at a claim ended (a failure panics instead).
#[derive(Debug)]
pub enum Attempt<T> {
    /// The full claim held; what the test still checks on it.
    Proven(T),
    /// The host spoiled the attempt: the evidence, measured by the stack's own counters.
    Spoiled(String),
}

/// Where the "not proven" list goes and whether a claim on it may pass: from the
/// environment ([`NotProven::from_env`]).
#[derive(Debug, Clone)]
pub struct NotProven {
    pub file: std::path::PathBuf,
    /// `SMIARC_NOT_PROVEN_OK=1`: a claim on the list passes (CI bounds how many).
    pub ok: bool,
}

impl NotProven {
    pub fn from_env() -> NotProven {
        NotProven { file: not_proven_file(), ok: std::env::var("SMIARC_NOT_PROVEN_OK").as_deref() == Ok("1") }
    }
}

/// At most `max` attempts at `claim`; the value of the first proven one. `None` only when
/// every attempt was spoiled and `SMIARC_NOT_PROVEN_OK=1` (the claim is then on the "not
/// proven" list); without it, that panics.
pub fn attempts<T>(claim: &str, max: u32, attempt: impl FnMut(u32) -> Attempt<T>) -> Option<T> {
    attempts_with(&NotProven::from_env(), claim, max, attempt)
}

/// [`attempts`], with the list's place and rule given.
pub fn attempts_with<T>(
    list: &NotProven,
    claim: &str,
    max: u32,
    mut attempt: impl FnMut(u32) -> Attempt<T>,
) -> Option<T> {
    let mut evidence = vec![];
    for i in 1..=max {
        match attempt(i) {
            Attempt::Proven(t) => {
                if i > 1 {
                    eprintln!("PROVEN: {claim}: on attempt {i} of {max}");
                }
                return Some(t);
            }
            Attempt::Spoiled(e) => {
                eprintln!("SPOILED: {claim}: attempt {i} of {max}: {e}");
                evidence.push(e);
            }
        }
    }
    not_proven(list, claim, &evidence);
    None
}

/// The "not proven" list's file.
pub fn not_proven_file() -> std::path::PathBuf {
    match std::env::var_os("SMIARC_NOT_PROVEN_FILE") {
        Some(p) if !p.is_empty() => p.into(),
        _ => std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target").join("not-proven.txt"),
    }
}

/// One line of the list: the claim, the number of attempts and each one's evidence.
pub fn not_proven_line(claim: &str, evidence: &[String]) -> String {
    let each: Vec<String> = evidence.iter().enumerate().map(|(i, e)| format!("#{}: {e}", i + 1)).collect();
    format!("{claim} | {} attempt(s), all spoiled | {}", evidence.len(), each.join(" ; ").replace('\n', " "))
}

/// Appends the claim to the list and fails, unless the list's rule lets it pass.
pub fn not_proven(list: &NotProven, claim: &str, evidence: &[String]) {
    let line = not_proven_line(claim, evidence);
    let file = &list.file;
    if let Some(dir) = file.parent() {
        let _ = std::fs::create_dir_all(dir);
    }
    let written =
        std::fs::OpenOptions::new().create(true).append(true).open(file).and_then(|mut f| writeln!(f, "{line}"));
    if let Err(e) = written {
        panic!("NOT PROVEN: {line}\n(and the list {} could not be written: {e})", file.display());
    }
    eprintln!("NOT PROVEN: {line}\n(listed in {})", file.display());
    assert!(
        list.ok,
        "NOT PROVEN on this host: {line}\n(SMIARC_NOT_PROVEN_OK=1 lets it pass; listed in {})",
        file.display()
    );
}

fn u(v: &serde_json::Value, k: &str) -> u64 {
    v[k].as_u64().unwrap_or(0)
}

/// A run's safe stops that a host stall explains, by the plant's own counters: the run
/// ended `ok` (a failed or faulted run's silence has its own cause: a controller lost or
/// stale is the stack's failure), at least one stop of the supervision (budget, horizon or
/// miss counter; not a plant fault's), and a silence longer than the budget
/// (`max_consecutive_misses` > `supervision_budget_periods`) or miss-counter trips.
/// `None`: no safe stop, or one the host does not explain.
pub fn supervision_stall(s: &serde_json::Value) -> Option<String> {
    if s["status"] != "ok" {
        return None;
    }
    let stops = u(s, "safe_stops");
    let (budget, horizon, counter) = (u(s, "budget_exhaustions"), u(s, "horizon_exhaustions"), u(s, "counter_trips"));
    let (silence, limit) = (u(s, "max_consecutive_misses"), u(s, "supervision_budget_periods"));
    let host = budget + horizon + counter >= 1 && (silence > limit || counter >= 1);
    (stops > 0 && host).then(|| {
        format!(
            "{stops} safe stops by the supervision (budget {budget}, horizon {horizon}, miss counter {counter}), longest silence {silence} periods > budget {limit}"
        )
    })
}

/// The drive's watchdog tripped because the host held the bridge past it: the emulator
/// (`e`) counted a watchdog fault and the bridge (`p`, plant.json) reported 0x8130, and no
/// other code besides the `expected` ones.
pub fn watchdog_stall(p: &serde_json::Value, e: &serde_json::Value, expected: &[&str]) -> Option<String> {
    let codes: Vec<&str> =
        p["error_codes"].as_array().map(|a| a.iter().filter_map(|c| c.as_str()).collect()).unwrap_or_default();
    let faults = u(e, "watchdog_faults");
    let watchdog = faults >= 1 && codes.contains(&"0x8130");
    let only = codes.iter().all(|c| *c == "0x8130" || expected.contains(c));
    (watchdog && only).then(|| {
        format!("the drive's watchdog: {faults} faults in the emulator's report, the bridge's codes {codes:?}")
    })
}

/// A run ended by the controller taking the plant for dead (`plant_stale`) where the plant
/// itself measured the silence: it woke at least half the controller's dead limit late
/// (`latency_ns.plant_wake_late.max`; the limit is `--dead-s`, 2 s by default). A stale
/// plant that woke on time is the stack's failure, not the host's.
pub fn plant_stale_stall(s: &serde_json::Value, dead_s: f64) -> Option<String> {
    let late = s["latency_ns"]["plant_wake_late"]["max"].as_u64().unwrap_or(0);
    let held = late as f64 >= 0.5 * dead_s * 1e9;
    (s["plant_stale"] == true && held)
        .then(|| format!("plant stale at the controller, the plant itself woke {:.0} ms late", late as f64 / 1e6))
}
