//! Real-time set-up of a process: core pinning, SCHED_FIFO priority, mlockall.
//! Where the OS does not permit something, it says so once (on stderr) and goes on.

/// The last core id (the controller's default).
pub fn last_core() -> Option<usize> {
    core_affinity::get_core_ids().and_then(|ids| ids.iter().map(|c| c.id).max())
}

/// The other cores than `core` (where plant and identifier go).
pub fn other_cores(core: usize) -> Vec<usize> {
    core_affinity::get_core_ids()
        .map(|ids| ids.iter().map(|c| c.id).filter(|c| *c != core).collect())
        .unwrap_or_default()
}

/// Pins the calling thread to `core`; returns whether it worked (warns if not).
pub fn pin_to_core(core: usize) -> bool {
    let ids = core_affinity::get_core_ids().unwrap_or_default();
    let ok = ids.iter().find(|c| c.id == core).map(|c| core_affinity::set_for_current(*c)).unwrap_or(false);
    if !ok {
        eprintln!(
            "warning: could not pin to core {core} (available: {:?}); running unpinned",
            ids.iter().map(|c| c.id).collect::<Vec<_>>()
        );
    }
    ok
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
    let mut ok = true;
    // SAFETY: plain syscalls with valid arguments.
    unsafe {
        let param = libc::sched_param { sched_priority: priority };
        if libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) != 0 {
            eprintln!(
                "warning: SCHED_FIFO priority {priority} not permitted ({}); running with the default scheduler",
                std::io::Error::last_os_error()
            );
            ok = false;
        }
        if libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) != 0 {
            eprintln!("warning: mlockall not permitted ({}); memory may page", std::io::Error::last_os_error());
            ok = false;
        }
    }
    ok
}

/// Sets this thread's timer slack (ns). The default 50 µs would make every short sleep of
/// a 10 kHz loop 50 µs late.
pub fn set_timer_slack_ns(ns: u64) {
    // SAFETY: prctl(PR_SET_TIMERSLACK) takes an unsigned long.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, ns as libc::c_ulong, 0, 0, 0);
    }
}
