//! Background priority for training threads, shared by the host (its job threads) and model
//! plugins (their training pools' workers), so both read one setting: `AUGUR_TRAIN_NICE`
//! (default 10; 0 turns it off). On a small machine interactive work (act, drawing) then
//! preempts training instead of sharing the cores evenly.

/// The nice increment for training threads: `AUGUR_TRAIN_NICE`, else 10.
pub fn train_nice() -> i32 {
    std::env::var("AUGUR_TRAIN_NICE").ok().and_then(|v| v.trim().parse().ok()).unwrap_or(10)
}

/// Lowers the calling thread's scheduling priority by `nice` (Linux: per thread; unprivileged
/// threads cannot raise it back, so call it only on threads that train from then on). Best
/// effort: a failure leaves the thread as it was.
pub fn lower_thread_priority(nice: i32) {
    if nice <= 0 {
        return;
    }
    // Relative to the thread's own value: under `nice augur ...` an absolute value would raise
    // a training thread's priority above the rest of the process (or fail without privilege).
    let target = (current_nice() + nice).min(19);
    #[cfg(target_os = "linux")]
    // SAFETY: gettid and setpriority take no pointers; PRIO_PROCESS with a thread id changes only
    // that thread's nice value.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, target);
    }
    #[cfg(not(target_os = "linux"))]
    let _ = target;
}

/// The calling thread's nice value (for tests and reports).
pub fn current_nice() -> i32 {
    #[cfg(target_os = "linux")]
    // SAFETY: as above; getpriority reads only.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::getpriority(libc::PRIO_PROCESS, tid)
    }
    #[cfg(not(target_os = "linux"))]
    0
}
