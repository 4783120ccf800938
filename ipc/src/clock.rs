//! CLOCK_MONOTONIC time and absolute-deadline sleeping.
//!
//! A WaitSet interval is not a clock on this kind of machine (its timeouts round up to
//! whole milliseconds); the plant is paced with `clock_nanosleep(TIMER_ABSTIME)` to a
//! little before the deadline, then a short spin.

/// CLOCK_MONOTONIC now, ns.
#[inline]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: valid pointer to a timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The first sequence number of a publisher: CLOCK_MONOTONIC now (ns). Sequence numbers
/// are then counted up from it, so a restarted publisher (an identifier that rejoins, a
/// new controller) continues strictly above its predecessor on the same machine, and a
/// replayed old message is still rejected.
pub fn seq_base() -> u64 {
    now_ns()
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns`: an absolute `clock_nanosleep` to
/// `spin_ns` before it, then spinning. Returns how late it woke (ns, ≥ 0).
#[inline]
pub fn sleep_until(deadline_ns: u64, spin_ns: u64) -> u64 {
    let wake = deadline_ns.saturating_sub(spin_ns);
    if now_ns() < wake {
        let ts = libc::timespec {
            tv_sec: (wake / 1_000_000_000) as libc::time_t,
            tv_nsec: (wake % 1_000_000_000) as libc::c_long,
        };
        loop {
            // SAFETY: valid timespec; a null remainder is allowed with TIMER_ABSTIME.
            let r =
                unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
            if r != libc::EINTR {
                break;
            }
            if now_ns() >= wake {
                break;
            }
        }
    }
    loop {
        let n = now_ns();
        if n >= deadline_ns {
            return n - deadline_ns;
        }
        std::hint::spin_loop();
    }
}

/// Sleeps for `ns` (relative), without spinning.
pub fn nap(ns: u64) {
    let ts =
        libc::timespec { tv_sec: (ns / 1_000_000_000) as libc::time_t, tv_nsec: (ns % 1_000_000_000) as libc::c_long };
    // SAFETY: valid timespec.
    unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, 0, &ts, std::ptr::null_mut()) };
}
