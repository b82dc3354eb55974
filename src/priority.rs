//! Background priority for training, so that the workbench's interactive work (rollouts' `act`,
//! drawing, the REPL) preempts it on a small machine instead of sharing the cores evenly.
//!
//! A training job's thread (and, for an isolated model, the plugin server's thread that runs its
//! train steps) is niced by `AUGUR_TRAIN_NICE` (default 10; 0 turns it off), as the model
//! plugins built on augur-nn nice their training pools' workers. Measured with
//! `cargo bench -p augur-model-pcdt --bench train_throughput -- --phase act --background-train`.

/// The nice increment for training threads: `AUGUR_TRAIN_NICE`, else 10.
pub fn train_nice() -> i32 {
    std::env::var("AUGUR_TRAIN_NICE").ok().and_then(|v| v.trim().parse().ok()).unwrap_or(10)
}

/// Lowers the calling thread's priority by [`train_nice`] (Linux: per thread; unprivileged
/// threads cannot raise it back, so call it only on threads that train from then on). Best
/// effort: a failure leaves the thread as it was.
pub fn lower_for_training() {
    let nice = train_nice();
    if nice <= 0 {
        return;
    }
    #[cfg(target_os = "linux")]
    // SAFETY: gettid and setpriority take no pointers; PRIO_PROCESS with a thread id changes only
    // that thread's nice value.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, nice);
    }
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

#[cfg(test)]
mod tests {
    #[test]
    fn a_training_thread_is_niced_and_others_are_not() {
        let before = super::current_nice();
        let (trained, other) = std::thread::scope(|s| {
            let t = s.spawn(|| {
                super::lower_for_training();
                super::current_nice()
            });
            let o = s.spawn(super::current_nice);
            (t.join().unwrap(), o.join().unwrap())
        });
        assert_eq!(other, before);
        if super::train_nice() > 0 && cfg!(target_os = "linux") {
            assert_eq!(trained, (before + super::train_nice()).min(19));
        }
        assert_eq!(super::current_nice(), before, "the calling thread keeps its priority");
    }
}
