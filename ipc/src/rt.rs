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

/// SCHED_FIFO at `priority` (1–99) and mlockall; warns once per failure.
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
