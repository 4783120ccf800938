//! Real-time set-up of a process: core pinning, SCHED_FIFO priority, mlockall.
//! Where the OS does not permit something, it says so once (on stderr) and goes on.

/// The machine's online cores (0 … n−1), independent of this process's current affinity
/// mask (a child inherits its parent's mask; the controller must still find its core).
pub fn all_cores() -> Vec<usize> {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    (0..n.max(1) as usize).collect()
}

/// The last core id (the controller's default).
pub fn last_core() -> Option<usize> {
    all_cores().last().copied()
}

/// The other cores than `core` (where plant, identifier and launcher go).
pub fn other_cores(core: usize) -> Vec<usize> {
    all_cores().into_iter().filter(|c| *c != core).collect()
}

/// `--core`'s value parser: a core of this machine (0 … n−1 of its online cores), else an
/// error that names the valid range (clap prefixes the option).
pub fn parse_core(s: &str) -> Result<usize, String> {
    let c: usize = s.trim().parse().map_err(|_| format!("not a core number (valid: {})", core_range()))?;
    check_core(c)?;
    Ok(c)
}

/// `Err` with the valid range when `core` is not one of this machine's online cores.
pub fn check_core(core: usize) -> Result<(), String> {
    if all_cores().contains(&core) {
        Ok(())
    } else {
        Err(format!("core {core} is not on this machine (valid: {})", core_range()))
    }
}

fn core_range() -> String {
    let n = all_cores().len();
    if n == 1 {
        "0, its only online core".into()
    } else {
        format!("0..={}, its {n} online cores", n - 1)
    }
}

/// SCHED_FIFO's priorities on this machine (sched_get_priority_min/max; Linux: 1–99).
pub fn fifo_range() -> (i32, i32) {
    // SAFETY: plain syscalls with a valid policy.
    let (lo, hi) =
        unsafe { (libc::sched_get_priority_min(libc::SCHED_FIFO), libc::sched_get_priority_max(libc::SCHED_FIFO)) };
    if lo < 0 || hi < lo {
        (1, 99)
    } else {
        (lo, hi)
    }
}

/// `--rt-priority`'s value parser: 0 (the default scheduler) or a SCHED_FIFO priority of
/// [`fifo_range`], else an error that names the valid range.
pub fn parse_rt_priority(s: &str) -> Result<i32, String> {
    let (lo, hi) = fifo_range();
    let range = format!("0 for the default scheduler, or a SCHED_FIFO priority {lo}..={hi}");
    match s.trim().parse::<i32>() {
        Ok(p) if p == 0 || (lo..=hi).contains(&p) => Ok(p),
        Ok(p) => Err(format!("{p} is out of range (valid: {range})")),
        Err(_) => Err(format!("not a priority (valid: {range})")),
    }
}

/// Pins the calling thread to `core` (core_affinity); returns whether it worked (warns if not).
pub fn pin_to_core(core: usize) -> bool {
    let ok = all_cores().contains(&core) && core_affinity::set_for_current(core_affinity::CoreId { id: core });
    if !ok {
        eprintln!("warning: could not pin to core {core} (online: {:?}); running unpinned", all_cores());
    }
    ok
}

/// Restricts the calling process to `cores`, or, if none are given, to the cores the
/// controller does not use by default (all but the last): where plant, identifier and
/// launcher run.
pub fn restrict_to_shared_cores(cores: &[usize]) {
    let cores = if cores.is_empty() { last_core().map(other_cores).unwrap_or_default() } else { cores.to_vec() };
    if !cores.is_empty() {
        restrict_to_cores(&cores);
    }
}

/// Restricts the calling process (all its threads) to `cores` (sched_setaffinity).
pub fn restrict_to_cores(cores: &[usize]) -> bool {
    if cores.is_empty() {
        return false;
    }
    // SAFETY: a zeroed cpu_set_t is valid; CPU_SET writes within it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for c in cores {
            libc::CPU_SET(*c, &mut set);
        }
        let ok = libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0;
        if !ok {
            eprintln!("warning: could not restrict to cores {cores:?}: {}", std::io::Error::last_os_error());
        }
        ok
    }
}

/// SCHED_FIFO at `priority` (of [`fifo_range`]) and mlockall; warns once per failure.
pub fn realtime(priority: i32) -> bool {
    let mut ok = fifo(priority);
    // SAFETY: a plain syscall with valid flags.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        eprintln!("warning: mlockall not permitted ({}); memory may page", std::io::Error::last_os_error());
        ok = false;
    }
    ok
}

/// SCHED_FIFO at `priority` for the calling thread only (no memory locking); a refusal is
/// a warning on stderr and `false`: the thread goes on at the default scheduler.
pub fn fifo(priority: i32) -> bool {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: a plain syscall with a valid argument.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        eprintln!(
            "warning: SCHED_FIFO priority {priority} not permitted ({}); running with the default scheduler",
            std::io::Error::last_os_error()
        );
        return false;
    }
    true
}

/// Sets this thread's timer slack (ns). The default 50 µs would make every short sleep of
/// a 10 kHz loop 50 µs late.
pub fn set_timer_slack_ns(ns: u64) {
    // SAFETY: prctl(PR_SET_TIMERSLACK) takes an unsigned long.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, ns as libc::c_ulong, 0, 0, 0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_core_must_be_online() {
        let n = all_cores().len();
        assert_eq!(parse_core("0"), Ok(0));
        assert_eq!(parse_core(&(n - 1).to_string()), Ok(n - 1));
        let e = parse_core(&n.to_string()).unwrap_err();
        assert!(e.contains(&format!("core {n} is not on this machine")), "{e}");
        assert!(e.contains(&format!("{n} online core")) || n == 1, "{e}");
        assert!(parse_core("-1").unwrap_err().starts_with("not a core number (valid: 0"));
    }

    #[test]
    fn a_priority_is_zero_or_in_the_fifo_range() {
        let (lo, hi) = fifo_range();
        assert!(lo >= 1 && hi >= lo, "{lo}..{hi}");
        for ok in [0, lo, hi] {
            assert_eq!(parse_rt_priority(&ok.to_string()), Ok(ok));
        }
        let e = parse_rt_priority(&(hi + 1).to_string()).unwrap_err();
        assert_eq!(
            e,
            format!(
                "{} is out of range (valid: 0 for the default scheduler, or a SCHED_FIFO priority {lo}..={hi})",
                hi + 1
            )
        );
        assert!(parse_rt_priority("-5").unwrap_err().starts_with("-5 is out of range"));
        assert!(parse_rt_priority("high").unwrap_err().starts_with("not a priority"));
    }
}
