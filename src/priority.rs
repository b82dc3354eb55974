//! Background priority for training, so that the workbench's interactive work (rollouts' `act`,
//! drawing, the REPL) preempts it on a small machine instead of sharing the cores evenly.
//!
//! A training job's thread (and, for an isolated model, the plugin server's thread that runs its
//! train steps) is niced by `AUGUR_TRAIN_NICE` (default 10; 0 turns it off), as the model
//! plugins built on augur-nn nice their training pools' workers. Measured with
//! `cargo bench -p augur-model-pcdt --bench train_throughput -- --phase act --background-train`.

pub use augur_plugin::priority::{current_nice, train_nice};

/// candle's environment variable for the size of its own process-wide worker pool.
pub const CANDLE_POOL_ENV: &str = "CANDLE_NUM_THREADS";

/// Leaves candle's own worker pool without workers (`CANDLE_NUM_THREADS=1`, unless the user set
/// it), for this process and the plugin servers it starts. Call first in `main`, before any
/// thread exists (setting the environment is only sound then).
///
/// Why: the model plugins built on augur-nn split their kernels over augur-nn's per-lane pools
/// (training niced, rollouts not). candle's pool, which its elementwise ops on ≥ 64K elements
/// use (the gradient sums of every backward pass), adds a worker that spins at normal priority
/// beside them: three busy threads on two cores, and one a rollout cannot preempt. Without it
/// the Kitchen recipe's policy phase trains about 1.25× faster and its autoencoder about 1.3×
/// (`cargo bench -p augur-model-pcdt --bench train_throughput`, README Benchmarks).
pub fn keep_candle_pool_serial() {
    if std::env::var_os(CANDLE_POOL_ENV).is_none() {
        // SAFETY: called before any other thread starts (see above), so nothing reads the
        // environment concurrently.
        unsafe { std::env::set_var(CANDLE_POOL_ENV, "1") };
    }
}

/// Lowers the calling thread's priority by [`train_nice`]: for threads that train from then on.
pub fn lower_for_training() {
    augur_plugin::priority::lower_thread_priority(train_nice());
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

    /// Under `nice augur ...` the training threads go lower still, never back up to the default.
    #[test]
    fn lowering_is_relative_to_the_threads_own_priority() {
        if !cfg!(target_os = "linux") {
            return;
        }
        let (outer, trained) = std::thread::scope(|s| {
            s.spawn(|| {
                augur_plugin::priority::lower_thread_priority(5);
                let outer = super::current_nice();
                augur_plugin::priority::lower_thread_priority(3);
                (outer, super::current_nice())
            })
            .join()
            .unwrap()
        });
        assert_eq!(trained, (outer + 3).min(19));
    }
}
