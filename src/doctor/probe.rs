//! What `smiarc doctor` measures and reads: the stall probe (one thread pinned per core,
//! reading CLOCK_MONOTONIC back to back) and the /proc, /sys and rlimit readers.
//!
//! The probe threads run under the default scheduler (SCHED_OTHER, nice as inherited):
//! a SCHED_FIFO thread that never sleeps on every core would stall the machine and be
//! stopped by RT throttling anyway. So a probe sees the stalls of the machine (hypervisor,
//! interrupts, kernel threads) and those of other load sharing the cores; the controller
//! of `smiarc run`, at SCHED_FIFO, is preempted by the former only.

use serde::Serialize;
use smiarc_ipc::clock::now_ns;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Barrier};

/// Gaps shorter than this are not recorded (ns), unless a clock read itself costs more
/// (then 4× a read's cost, see [`record_threshold_ns`]).
pub const MIN_RECORD_NS: u64 = 1_000;

/// One core's probe.
#[derive(Debug, Clone)]
pub struct CoreRun {
    pub core: usize,
    /// Whether the thread could be pinned to the core (and ran there).
    pub pinned: bool,
    /// Clock reads made.
    pub reads: u64,
    /// The probe time actually covered, ns.
    pub duration_ns: u64,
    /// Every gap between consecutive reads at or above the recording threshold, ns.
    pub gaps_ns: Vec<u64>,
    /// Involuntary context switches of the probe thread during the probe (other tasks
    /// that took its core).
    pub preemptions: u64,
    /// Steal time of the core during the probe (the hypervisor ran something else), % of
    /// the probe time; `None` without /proc/stat.
    pub steal_pct: Option<f64>,
}

/// Involuntary context switches of the calling thread so far.
fn involuntary_switches() -> u64 {
    // SAFETY: a zeroed rusage is valid; RUSAGE_THREAD reports the calling thread.
    unsafe {
        let mut u: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_THREAD, &mut u);
        u.ru_nivcsw as u64
    }
}

/// The steal time of each core of a /proc/stat text, in clock ticks (the 8th number of
/// the `cpuN` lines).
pub fn steal_ticks(stat: &str) -> BTreeMap<usize, u64> {
    stat.lines()
        .filter_map(|l| {
            let mut w = l.split_whitespace();
            let core = w.next()?.strip_prefix("cpu")?.parse().ok()?;
            Some((core, w.nth(7)?.parse().ok()?))
        })
        .collect()
}

fn read_steal() -> Option<BTreeMap<usize, u64>> {
    read_trimmed("/proc/stat").map(|s| steal_ticks(&s))
}

/// Steal between two /proc/stat readings, % of `duration_ns`.
fn steal_pct(
    before: &Option<BTreeMap<usize, u64>>,
    after: &Option<BTreeMap<usize, u64>>,
    core: usize,
    duration_ns: u64,
) -> Option<f64> {
    let (b, a) = (before.as_ref()?.get(&core)?, after.as_ref()?.get(&core)?);
    // SAFETY: sysconf has no preconditions.
    let tick_ns = 1e9 / unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    let pct = 100.0 * a.saturating_sub(*b) as f64 * tick_ns / duration_ns.max(1) as f64;
    Some(pct.min(100.0))
}

/// Parses a kernel CPU list ("0-3,8,10-11"); an empty string is no CPU.
pub fn parse_cpulist(s: &str) -> Option<Vec<usize>> {
    let mut out = vec![];
    for part in s.trim().split(',').filter(|p| !p.is_empty()) {
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (usize, usize) = (a.trim().parse().ok()?, b.trim().parse().ok()?);
                out.extend(a..=b);
            }
            None => out.push(part.trim().parse().ok()?),
        }
    }
    Some(out)
}

fn read_trimmed(p: impl AsRef<Path>) -> Option<String> {
    std::fs::read_to_string(p).ok().map(|s| s.trim().to_string())
}

/// The online cores (/sys/devices/system/cpu/online; else 0 … n−1 by sysconf).
pub fn online_cores() -> Vec<usize> {
    read_trimmed("/sys/devices/system/cpu/online")
        .and_then(|s| parse_cpulist(&s))
        .filter(|c| !c.is_empty())
        .unwrap_or_else(smiarc_ipc::rt::all_cores)
}

/// The median cost of one clock read, ns (from 20 000 back-to-back reads).
pub fn read_cost_ns() -> u64 {
    let mut d: Vec<u64> = Vec::with_capacity(20_000);
    let mut prev = now_ns();
    for _ in 0..20_000 {
        let t = now_ns();
        d.push(t - prev);
        prev = t;
    }
    d.sort_unstable();
    d[d.len() / 2]
}

/// Gaps at or above this are recorded: [`MIN_RECORD_NS`], or 4× a read where reads are slow.
pub fn record_threshold_ns(read_cost_ns: u64) -> u64 {
    MIN_RECORD_NS.max(4 * read_cost_ns)
}

/// Pins the calling thread to `core` and checks that it runs there.
fn pin_here(core: usize) -> bool {
    // SAFETY: a zeroed cpu_set_t is valid; CPU_SET writes within it; pid 0 = this thread.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
            && libc::sched_getcpu() == core as i32
    }
}

/// The loop of one probe thread: reads the clock back to back until `duration_ns` passed.
fn spin_and_record(duration_ns: u64, threshold_ns: u64, capacity: usize) -> (u64, u64, Vec<u64>) {
    // `vec![0; n]` would take zeroed pages that fault in while probing: write them now
    #[allow(clippy::slow_vector_initialization)]
    let mut gaps = {
        let mut v = Vec::with_capacity(capacity);
        v.resize(capacity, 0u64);
        v
    };
    gaps.clear();
    let mut reads = 0u64;
    let start = now_ns();
    let end = start + duration_ns;
    let mut prev = start;
    loop {
        let t = now_ns();
        let d = t - prev;
        if d >= threshold_ns {
            gaps.push(d);
        }
        reads += 1;
        prev = t;
        if t >= end {
            return (reads, t - start, gaps);
        }
    }
}

/// Probes every core of `cores` at the same time for `seconds`: one thread each, pinned,
/// started together.
pub fn probe(cores: &[usize], seconds: f64, threshold_ns: u64) -> Vec<CoreRun> {
    let duration_ns = (seconds * 1e9) as u64;
    let capacity = (seconds * 20_000.0).clamp(10_000.0, 4_000_000.0) as usize;
    let barrier = Arc::new(Barrier::new(cores.len()));
    let steal_before = read_steal();
    let handles: Vec<_> = cores
        .iter()
        .map(|&core| {
            let barrier = Arc::clone(&barrier);
            std::thread::spawn(move || {
                let pinned = pin_here(core);
                barrier.wait();
                let switches = involuntary_switches();
                let (reads, duration_ns, gaps_ns) = spin_and_record(duration_ns, threshold_ns, capacity);
                let preemptions = involuntary_switches() - switches;
                CoreRun { core, pinned, reads, duration_ns, gaps_ns, preemptions, steal_pct: None }
            })
        })
        .collect();
    let mut runs: Vec<CoreRun> = handles.into_iter().map(|h| h.join().expect("probe thread")).collect();
    let steal_after = read_steal();
    for r in &mut runs {
        r.steal_pct = steal_pct(&steal_before, &steal_after, r.core, r.duration_ns);
    }
    runs
}

/// An rlimit: soft and hard value, `None` = unlimited.
#[derive(Debug, Clone, Serialize)]
pub struct Rlimit {
    pub soft: Option<u64>,
    pub hard: Option<u64>,
}

fn rlimit(resource: libc::__rlimit_resource_t) -> Option<Rlimit> {
    let mut r = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: valid pointer to an rlimit.
    if unsafe { libc::getrlimit(resource, &mut r) } != 0 {
        return None;
    }
    let v = |x: libc::rlim_t| (x != libc::RLIM_INFINITY).then_some(x);
    Some(Rlimit { soft: v(r.rlim_cur), hard: v(r.rlim_max) })
}

/// The real-time limits of this machine and process.
#[derive(Debug, Clone, Serialize)]
pub struct RtLimits {
    /// /proc/sys/kernel/sched_rt_runtime_us (−1: no RT throttling).
    pub sched_rt_runtime_us: Option<i64>,
    /// /proc/sys/kernel/sched_rt_period_us.
    pub sched_rt_period_us: Option<i64>,
    pub rlimit_rtprio: Option<Rlimit>,
    /// Bytes.
    pub rlimit_memlock: Option<Rlimit>,
    /// Whether SCHED_FIFO could be set (priority 1, on a short-lived thread).
    pub sched_fifo: bool,
    /// Why not, if not.
    pub sched_fifo_error: Option<String>,
    /// Effective capabilities of this process (/proc/self/status CapEff): CAP_SYS_NICE
    /// lifts RLIMIT_RTPRIO, CAP_IPC_LOCK lifts RLIMIT_MEMLOCK.
    pub cap_sys_nice: bool,
    pub cap_ipc_lock: bool,
}

/// The effective capability bits of a /proc/<pid>/status text.
pub fn cap_eff(status: &str) -> Option<u64> {
    let line = status.lines().find_map(|l| l.strip_prefix("CapEff:"))?;
    u64::from_str_radix(line.trim(), 16).ok()
}

/// Tries SCHED_FIFO priority 1 on a thread of its own that ends at once.
fn try_sched_fifo() -> std::io::Result<()> {
    std::thread::spawn(|| {
        let param = libc::sched_param { sched_priority: 1 };
        // SAFETY: this thread's own handle and a valid sched_param.
        let r = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if r == 0 {
            Ok(())
        } else {
            Err(std::io::Error::from_raw_os_error(r))
        }
    })
    .join()
    .unwrap_or_else(|_| Err(std::io::Error::other("the test thread panicked")))
}

pub fn rt_limits() -> RtLimits {
    let num = |p: &str| read_trimmed(p).and_then(|s| s.parse().ok());
    let fifo = try_sched_fifo();
    let caps = cap_eff(&read_trimmed("/proc/self/status").unwrap_or_default()).unwrap_or(0);
    // linux/capability.h: CAP_IPC_LOCK 14, CAP_SYS_NICE 23
    let has = |bit: u32| caps & (1 << bit) != 0;
    RtLimits {
        sched_rt_runtime_us: num("/proc/sys/kernel/sched_rt_runtime_us"),
        sched_rt_period_us: num("/proc/sys/kernel/sched_rt_period_us"),
        rlimit_rtprio: rlimit(libc::RLIMIT_RTPRIO),
        rlimit_memlock: rlimit(libc::RLIMIT_MEMLOCK),
        sched_fifo: fifo.is_ok(),
        sched_fifo_error: fifo.err().map(|e| e.to_string()),
        cap_sys_nice: has(23),
        cap_ipc_lock: has(14),
    }
}

/// CPU isolation: what the kernel reports and what its command line asks for.
#[derive(Debug, Clone, Serialize)]
pub struct Isolation {
    /// /sys/devices/system/cpu/isolated (isolcpus), as a CPU list; empty = none.
    pub isolated: Option<Vec<usize>>,
    /// /sys/devices/system/cpu/nohz_full; `None` where the kernel has no such file.
    pub nohz_full: Option<Vec<usize>>,
    /// The isolation parameters of /proc/cmdline (isolcpus, nohz_full, rcu_nocbs, irqaffinity).
    pub cmdline: BTreeMap<String, String>,
}

/// The kernel's own parameters of a command line (before a `--`) that concern isolation.
pub fn isolation_params(cmdline: &str) -> BTreeMap<String, String> {
    const KEYS: [&str; 4] = ["isolcpus", "nohz_full", "rcu_nocbs", "irqaffinity"];
    cmdline
        .split_whitespace()
        .take_while(|w| *w != "--")
        .filter_map(|w| w.split_once('='))
        .filter(|(k, _)| KEYS.contains(k))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

pub fn isolation() -> Isolation {
    let list = |p: &str| read_trimmed(p).and_then(|s| parse_cpulist(&s));
    Isolation {
        isolated: list("/sys/devices/system/cpu/isolated"),
        nohz_full: list("/sys/devices/system/cpu/nohz_full"),
        cmdline: isolation_params(&read_trimmed("/proc/cmdline").unwrap_or_default()),
    }
}

/// The current clocksource (`tsc`, `kvm-clock`, `hpet`, …).
pub fn clocksource() -> Option<String> {
    read_trimmed("/sys/devices/system/clocksource/clocksource0/current_clocksource")
}

/// A core's cpufreq governor; `none` where there is no cpufreq.
pub fn governor(core: usize) -> String {
    read_trimmed(format!("/sys/devices/system/cpu/cpu{core}/cpufreq/scaling_governor"))
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "none".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpulists() {
        assert_eq!(parse_cpulist("0-1"), Some(vec![0, 1]));
        assert_eq!(parse_cpulist("0-2,5,7-8\n"), Some(vec![0, 1, 2, 5, 7, 8]));
        assert_eq!(parse_cpulist(""), Some(vec![]));
        assert_eq!(parse_cpulist("x"), None);
    }

    #[test]
    fn isolation_params_stop_at_the_init_arguments() {
        let c = "quiet isolcpus=nohz,domain,1 nohz_full=1 rcu_nocbs=1 psi=1 -- --irqaffinity=0 isolcpus=3";
        let p = isolation_params(c);
        assert_eq!(p.len(), 3);
        assert_eq!(p["isolcpus"], "nohz,domain,1");
        assert_eq!(p["nohz_full"], "1");
        assert!(isolation_params("console=ttyS0 quiet").is_empty());
    }

    #[test]
    fn steal_of_a_proc_stat_text() {
        let stat = "cpu  141354 77583 15850 12191 194 0 101 755 0 0\n\
                    cpu0 71484 37402 8354 6298 63 0 7 381 0 0\n\
                    cpu1 69870 40181 7495 5893 130 0 94 374 0 0\nintr 1 2 3\n";
        let s = steal_ticks(stat);
        assert_eq!(s.len(), 2);
        assert_eq!((s[&0], s[&1]), (381, 374));
    }

    #[test]
    fn capabilities_of_a_status_text() {
        assert_eq!(cap_eff("Name:\tx\nCapPrm:\t0\nCapEff:\t000001ffffffffff\n"), Some(0x1ff_ffff_ffff));
        assert_eq!(cap_eff("CapEff:\t0000000000004000"), Some(1 << 14));
        assert_eq!(cap_eff("Name: x"), None);
    }

    #[test]
    fn record_threshold_follows_slow_clocks() {
        assert_eq!(record_threshold_ns(25), MIN_RECORD_NS);
        assert_eq!(record_threshold_ns(700), 2_800);
    }
}
