//! SIGINT / SIGTERM → a flag the loops poll (one relaxed atomic load: cheap enough for a
//! hot loop, unlike a syscall per check). Nodes are created with iceoryx2's signal
//! handling disabled so that this is the only handler.

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);
static LAST: AtomicU32 = AtomicU32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    LAST.store(sig as u32, Ordering::Relaxed);
    STOP.store(true, Ordering::Release);
}

/// Installs the handler for SIGINT and SIGTERM (idempotent).
pub fn install() {
    // SAFETY: the handler only stores to atomics (async-signal-safe).
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_signal as *const () as usize;
        sa.sa_flags = 0;
        libc::sigemptyset(&mut sa.sa_mask);
        libc::sigaction(libc::SIGINT, &sa, std::ptr::null_mut());
        libc::sigaction(libc::SIGTERM, &sa, std::ptr::null_mut());
    }
}

/// Whether SIGINT or SIGTERM arrived.
#[inline]
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Acquire)
}

/// The last signal received (0 if none).
pub fn last_signal() -> u32 {
    LAST.load(Ordering::Relaxed)
}

/// Sets the flag as if a signal had arrived (for a process's own orderly stop).
pub fn request_stop() {
    STOP.store(true, Ordering::Release);
}
