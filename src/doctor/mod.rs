//! `smiarc doctor`: measures this machine for real-time work in about `--seconds` (10 s).
//!
//! * the per-core stall profile: one thread pinned per online core, all at once, reading
//!   CLOCK_MONOTONIC back to back and recording every gap (time lost in %, gaps over
//!   50 µs / 100 µs / 1 ms per second, the longest) ([`probe`]);
//! * the RT limits (sched_rt_runtime_us / sched_rt_period_us, RLIMIT_RTPRIO,
//!   RLIMIT_MEMLOCK, whether SCHED_FIFO can be set), CPU isolation (isolcpus, nohz_full,
//!   /proc/cmdline), the clocksource and the cpufreq governor;
//! * the verdict: expected late periods at 1, 2, 4 and 10 kHz and the longest stall
//!   against 5, 10 and 20 ms horizons, with the `controller.horizon_s` to set
//!   ([`analysis`], which documents the rules).
//!
//! `--json` prints the [`Report`] as one JSON object on stdout; rlimits there are
//! `null` where unlimited.

pub mod analysis;
pub mod probe;

use analysis::{CoreGaps, HorizonVerdict, Profile, RateVerdict};
use probe::{Isolation, RtLimits};
use serde::Serialize;

/// A core that lost more of the probe than this (%) was busy with other tasks (a note says so).
pub const BUSY_LOST_PCT: f64 = 5.0;

/// The longest probe `--seconds` accepts.
pub const MAX_SECONDS: f64 = 600.0;

/// Options of `smiarc doctor`.
#[derive(clap::Args, Clone, Debug)]
pub struct DoctorArgs {
    /// Probe time in seconds (the whole command takes about that); at most 600.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Print the report as one JSON object on stdout (nothing else on stdout).
    #[arg(long)]
    pub json: bool,
}

/// How the probe ran.
#[derive(Debug, Clone, Serialize)]
pub struct ProbeInfo {
    pub seconds: f64,
    /// Median cost of one clock read, ns.
    pub read_cost_ns: u64,
    /// Gaps at or above this were recorded, ns.
    pub record_threshold_ns: u64,
    pub scheduler: &'static str,
}

/// One core's row.
#[derive(Debug, Clone, Serialize)]
pub struct CoreReport {
    pub core: usize,
    pub pinned: bool,
    pub governor: String,
    pub reads: u64,
    /// Involuntary context switches of the probe thread: other tasks that took the core.
    pub preemptions: u64,
    /// Steal time of the core during the probe (the hypervisor), %; null without /proc/stat.
    pub steal_pct: Option<f64>,
    #[serde(flatten)]
    pub profile: Profile,
}

/// Everything `smiarc doctor` found.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub probe: ProbeInfo,
    pub cores: Vec<CoreReport>,
    pub rt: RtLimits,
    pub isolation: Isolation,
    pub clocksource: Option<String>,
    /// The governors of the cores, distinct, joined by "/" (`none` without cpufreq).
    pub governor: String,
    pub rates: Vec<RateVerdict>,
    pub horizon: HorizonVerdict,
    /// The verdict as text, one line each (what the human output prints).
    pub verdict: Vec<String>,
    /// What else limits real-time work here, one line each.
    pub notes: Vec<String>,
}

/// A `--seconds` outside (0, 600].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("--seconds must be finite, > 0 and ≤ {MAX_SECONDS} (got {0})")]
pub struct BadSeconds(pub f64);

/// `--seconds` must be finite, > 0 and ≤ 600.
pub fn check_seconds(s: f64) -> Result<f64, BadSeconds> {
    if s.is_finite() && s > 0.0 && s <= MAX_SECONDS {
        Ok(s)
    } else {
        Err(BadSeconds(s))
    }
}

/// The command: measure, judge, print.
pub fn run(a: &DoctorArgs) -> Result<(), crate::Error> {
    let seconds = check_seconds(a.seconds)?;
    let report = measure(seconds);
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print!("{}", human(&report));
    }
    Ok(())
}

/// Reads the limits, runs the probe for `seconds` and judges it.
pub fn measure(seconds: f64) -> Report {
    let rt = probe::rt_limits();
    let isolation = probe::isolation();
    let clocksource = probe::clocksource();
    let read_cost_ns = probe::read_cost_ns();
    let record_threshold_ns = probe::record_threshold_ns(read_cost_ns);
    let runs = probe::probe(&probe::online_cores(), seconds, record_threshold_ns);
    let cores: Vec<CoreReport> = runs
        .iter()
        .map(|r| CoreReport {
            core: r.core,
            pinned: r.pinned,
            governor: probe::governor(r.core),
            reads: r.reads,
            preemptions: r.preemptions,
            steal_pct: r.steal_pct,
            profile: analysis::profile(&r.gaps_ns, r.duration_ns),
        })
        .collect();
    let gaps: Vec<CoreGaps> =
        runs.iter().map(|r| CoreGaps { core: r.core, gaps_ns: &r.gaps_ns, duration_ns: r.duration_ns }).collect();
    let rates = analysis::rate_verdicts(&gaps);
    let longest_us = cores.iter().map(|c| c.profile.longest_us).fold(0.0, f64::max);
    let horizon = analysis::horizon_verdict(longest_us);
    let verdict = analysis::verdict_lines(&rates, &horizon);
    let mut governors: Vec<String> = cores.iter().map(|c| c.governor.clone()).collect();
    governors.sort();
    governors.dedup();
    let probe = ProbeInfo { seconds, read_cost_ns, record_threshold_ns, scheduler: "SCHED_OTHER" };
    let mut report = Report {
        probe,
        cores,
        rt,
        isolation,
        clocksource,
        governor: governors.join("/"),
        rates,
        horizon,
        verdict,
        notes: vec![],
    };
    report.notes = notes(&report);
    report
}

/// What else limits real-time work on this machine (pure: from the report).
pub fn notes(r: &Report) -> Vec<String> {
    let mut n = vec![];
    if let (Some(run), Some(per)) = (r.rt.sched_rt_runtime_us, r.rt.sched_rt_period_us) {
        if run >= 0 && run < per {
            n.push(format!(
                "RT throttling is on: a SCHED_FIFO task that never sleeps is stopped for {} ms of every {} ms",
                (per - run) / 1000,
                per / 1000
            ));
        }
    }
    if let Some(e) = &r.rt.sched_fifo_error {
        n.push(format!(
            "SCHED_FIFO cannot be set ({e}): the controller runs under the default scheduler; \
             raise RLIMIT_RTPRIO (rtprio in /etc/security/limits.conf) or grant CAP_SYS_NICE"
        ));
    }
    if let Some(b) = r.rt.rlimit_memlock.as_ref().and_then(|l| l.soft).filter(|_| !r.rt.cap_ipc_lock) {
        n.push(format!(
            "RLIMIT_MEMLOCK is {} without CAP_IPC_LOCK: the controller's mlockall may fail (memory may page); \
             set memlock unlimited in /etc/security/limits.conf",
            bytes(Some(b))
        ));
    }
    if !matches!(&r.isolation.isolated, Some(c) if !c.is_empty()) {
        n.push(
            "no isolated cores: the controller's core also runs other work (isolcpus= and nohz_full= \
             on the kernel command line reserve one)"
                .into(),
        );
    }
    if let Some(cs) = r.clocksource.as_deref().filter(|c| *c != "tsc") {
        n.push(format!("clocksource {cs}: a clock read costs {} ns (tsc is the fast one)", r.probe.read_cost_ns));
    }
    for g in r.governor.split('/').filter(|g| !["none", "performance"].contains(g)) {
        n.push(format!("governor {g}: frequency changes add latency (`performance` avoids them)"));
    }
    if let Some(c) = r
        .cores
        .iter()
        .filter(|c| c.profile.lost_pct > BUSY_LOST_PCT)
        .max_by(|a, b| a.profile.lost_pct.total_cmp(&b.profile.lost_pct))
    {
        n.push(format!(
            "core {} lost {:.1} % of the probe ({} preemptions by other tasks, steal {}): the cores are busy. \
             The probe shares them under the default scheduler; a SCHED_FIFO controller preempts such load, \
             not the machine's own stalls: run doctor on an idle machine for those",
            c.core,
            c.profile.lost_pct,
            c.preemptions,
            c.steal_pct.map_or("unknown".into(), |v| format!("{v:.1} %"))
        ));
    }
    for c in r.cores.iter().filter(|c| !c.pinned) {
        n.push(format!("core {} could not be pinned: its row is of whichever core the thread ran on", c.core));
    }
    n
}

/// "8 MiB", "64 KiB", "512 B", "unlimited".
fn bytes(v: Option<u64>) -> String {
    match v {
        None => "unlimited".into(),
        Some(b) if b >= 1 << 30 && b % (1 << 30) == 0 => format!("{} GiB", b >> 30),
        Some(b) if b >= 1 << 20 => format!("{:.0} MiB", b as f64 / (1u64 << 20) as f64),
        Some(b) if b >= 1 << 10 => format!("{:.0} KiB", b as f64 / 1024.0),
        Some(b) => format!("{b} B"),
    }
}

fn plain(v: Option<u64>) -> String {
    v.map_or("unlimited".into(), |x| x.to_string())
}

/// "6.41 ms" or "83.2 µs".
fn duration_us(us: f64) -> String {
    if us >= 1000.0 {
        format!("{:.2} ms", us * 1e-3)
    } else {
        format!("{us:.1} µs")
    }
}

fn cpus(c: &Option<Vec<usize>>, missing: &str) -> String {
    match c {
        None => missing.into(),
        Some(v) if v.is_empty() => "none".into(),
        Some(v) => v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(","),
    }
}

fn human_cores(r: &Report) -> String {
    let mut s = String::from(
        "core  pinned  governor     lost %   >50µs/s  >100µs/s    >1ms/s    longest  preempted  steal %\n",
    );
    for c in &r.cores {
        let p = &c.profile;
        s.push_str(&format!(
            "{:>4}  {:<6}  {:<11} {:>7.3} {:>9.2} {:>9.2} {:>9.2} {:>10} {:>10} {:>8}\n",
            c.core,
            if c.pinned { "yes" } else { "no" },
            c.governor,
            p.lost_pct,
            p.over_50us_per_s,
            p.over_100us_per_s,
            p.over_1ms_per_s,
            duration_us(p.longest_us),
            c.preemptions,
            c.steal_pct.map_or("?".into(), |v| format!("{v:.2}"))
        ));
    }
    s
}

fn human_limits(r: &Report) -> String {
    let rt = &r.rt;
    let num = |v: Option<i64>| v.map_or("?".into(), |x| x.to_string());
    let rtprio =
        rt.rlimit_rtprio.as_ref().map_or("?".into(), |l| format!("{} (hard {})", plain(l.soft), plain(l.hard)));
    let memlock =
        rt.rlimit_memlock.as_ref().map_or("?".into(), |l| format!("{} (hard {})", bytes(l.soft), bytes(l.hard)));
    let fifo = match &rt.sched_fifo_error {
        None => "can be set".to_string(),
        Some(e) => format!("cannot be set: {e}"),
    };
    let iso = &r.isolation;
    let cmdline = if iso.cmdline.is_empty() {
        "no isolcpus=, nohz_full=, rcu_nocbs=, irqaffinity=".to_string()
    } else {
        iso.cmdline.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ")
    };
    let mut s = String::from("real-time limits\n");
    s.push_str(&format!(
        "  sched_rt_runtime_us / sched_rt_period_us  {} / {}\n",
        num(rt.sched_rt_runtime_us),
        num(rt.sched_rt_period_us)
    ));
    s.push_str(&format!("  RLIMIT_RTPRIO   {rtprio}\n  RLIMIT_MEMLOCK  {memlock}\n  SCHED_FIFO      {fifo}\n"));
    let yes = |b: bool| if b { "yes" } else { "no" };
    s.push_str(&format!(
        "  capabilities    CAP_SYS_NICE {} (lifts RLIMIT_RTPRIO), CAP_IPC_LOCK {} (lifts RLIMIT_MEMLOCK)\n",
        yes(rt.cap_sys_nice),
        yes(rt.cap_ipc_lock)
    ));
    s.push_str("CPU isolation\n");
    s.push_str(&format!(
        "  isolcpus        {}\n",
        cpus(&iso.isolated, "unknown (no /sys/devices/system/cpu/isolated)")
    ));
    s.push_str(&format!("  nohz_full       {}\n", cpus(&iso.nohz_full, "not in this kernel")));
    s.push_str(&format!("  /proc/cmdline   {cmdline}\n"));
    s.push_str(&format!("clocksource       {}\n", r.clocksource.as_deref().unwrap_or("unknown")));
    let gov = if r.governor == "none" { "none (no cpufreq)".to_string() } else { r.governor.clone() };
    s.push_str(&format!("governor          {gov}\n"));
    s
}

/// The human report: the per-core table, the limits, the verdict and the notes.
pub fn human(r: &Report) -> String {
    let p = &r.probe;
    let mut s = format!(
        "smiarc doctor: {} s probe, one thread per core ({}, pinned) reading CLOCK_MONOTONIC back to back \
         (a read costs {} ns; every gap ≥ {} µs recorded)\n\n",
        p.seconds,
        p.scheduler,
        p.read_cost_ns,
        p.record_threshold_ns as f64 * 1e-3
    );
    s.push_str(&human_cores(r));
    s.push('\n');
    s.push_str(&human_limits(r));
    s.push_str(&format!(
        "\nverdict (each rate on its worst core; slack = {}·h − {} µs; ok ≤ {} % late, marginal ≤ {} %)\n",
        analysis::DEADLINE_FRACTION,
        analysis::NOMINAL_COMPUTE_NS / 1000,
        analysis::OK_LATE_PCT,
        analysis::MARGINAL_LATE_PCT
    ));
    for l in &r.verdict {
        s.push_str(&format!("  {l}\n"));
    }
    if !r.notes.is_empty() {
        s.push_str("notes\n");
        for l in &r.notes {
            s.push_str(&format!("  {l}\n"));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn report(gaps: &[u64]) -> Report {
        let d = 1_000_000_000;
        let profile = analysis::profile(gaps, d);
        let rates = analysis::rate_verdicts(&[CoreGaps { core: 0, gaps_ns: gaps, duration_ns: d }]);
        let horizon = analysis::horizon_verdict(profile.longest_us);
        Report {
            probe: ProbeInfo { seconds: 1.0, read_cost_ns: 20, record_threshold_ns: 1000, scheduler: "SCHED_OTHER" },
            cores: vec![CoreReport {
                core: 0,
                pinned: true,
                governor: "none".into(),
                reads: 1,
                preemptions: 0,
                steal_pct: Some(0.0),
                profile,
            }],
            rt: RtLimits {
                sched_rt_runtime_us: Some(950_000),
                sched_rt_period_us: Some(1_000_000),
                rlimit_rtprio: Some(probe::Rlimit { soft: Some(0), hard: Some(0) }),
                rlimit_memlock: Some(probe::Rlimit { soft: Some(8 << 20), hard: None }),
                sched_fifo: true,
                sched_fifo_error: None,
                cap_sys_nice: true,
                cap_ipc_lock: true,
            },
            isolation: Isolation { isolated: Some(vec![]), nohz_full: None, cmdline: BTreeMap::new() },
            clocksource: Some("tsc".into()),
            governor: "none".into(),
            verdict: analysis::verdict_lines(&rates, &horizon),
            rates,
            horizon,
            notes: vec![],
        }
    }

    #[test]
    fn seconds_are_checked() {
        assert_eq!(check_seconds(10.0), Ok(10.0));
        assert_eq!(check_seconds(600.0), Ok(600.0));
        for bad in [0.0, -1.0, 600.5, f64::NAN, f64::INFINITY] {
            let e = check_seconds(bad).unwrap_err().to_string();
            assert!(e.starts_with("--seconds ") && !e.contains('\n'), "{e}");
        }
    }

    #[test]
    fn notes_name_what_limits_the_machine() {
        let mut r = report(&[2_000]);
        let n = notes(&r);
        assert_eq!(n.len(), 2, "{n:?}");
        assert!(n[0].contains("stopped for 50 ms of every 1000 ms"), "{}", n[0]);
        assert!(n[1].starts_with("no isolated cores"), "{}", n[1]);
        r.rt.sched_rt_runtime_us = Some(-1);
        r.isolation.isolated = Some(vec![1]);
        assert!(notes(&r).is_empty());
        r.rt.sched_fifo_error = Some("Operation not permitted (os error 1)".into());
        r.clocksource = Some("hpet".into());
        r.governor = "powersave".into();
        r.cores[0].pinned = false;
        r.rt.cap_ipc_lock = false;
        let n = notes(&r);
        assert_eq!(n.len(), 5, "{n:?}");
        assert!(n[0].starts_with("SCHED_FIFO cannot be set (Operation not permitted"));
        assert!(n[1].starts_with("RLIMIT_MEMLOCK is 8 MiB without CAP_IPC_LOCK"), "{}", n[1]);
        assert!(n[2].starts_with("clocksource hpet"));
        assert!(n[3].starts_with("governor powersave"));
        assert!(n[4].starts_with("core 0 could not be pinned"));
        r.cores[0].profile.lost_pct = 40.0;
        r.cores[0].preemptions = 120;
        let n = notes(&r);
        assert!(
            n[4].starts_with("core 0 lost 40.0 % of the probe (120 preemptions by other tasks, steal 0.0 %)"),
            "{}",
            n[4]
        );
    }

    #[test]
    fn human_report_has_the_table_limits_and_verdict() {
        let r = report(&[2_000, 6_400_000]);
        let h = human(&r);
        assert!(h.contains("core  pinned"), "{h}");
        assert!(h.contains("6.40 ms"), "{h}");
        assert!(h.contains("RLIMIT_MEMLOCK  8 MiB (hard unlimited)"), "{h}");
        assert!(h.contains("nohz_full       not in this kernel"), "{h}");
        assert!(h.contains("governor          none (no cpufreq)"), "{h}");
        assert!(h.contains("  10 kHz: "), "{h}");
        assert!(h.contains("controller.horizon_s = 0.02"), "{h}");
    }

    #[test]
    fn json_has_the_documented_fields() {
        let v = serde_json::to_value(report(&[2_000])).unwrap();
        for k in
            ["probe", "cores", "rt", "isolation", "clocksource", "governor", "rates", "horizon", "verdict", "notes"]
        {
            assert!(v.get(k).is_some(), "{k} missing");
        }
        let c = &v["cores"][0];
        for k in ["core", "pinned", "lost_pct", "over_50us_per_s", "over_1ms", "longest_us"] {
            assert!(c.get(k).is_some(), "cores[0].{k} missing");
        }
        assert!(v["rt"]["rlimit_memlock"]["hard"].is_null(), "unlimited is null");
    }
}
