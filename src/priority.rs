//! Background priority for training, so that the workbench's interactive work (rollouts' `act`,
//! drawing, the REPL) preempts it on a small machine instead of sharing the cores evenly.
//!
//! A training job's thread (and, for an isolated model, the plugin server's thread that runs its
//! train steps) is niced by `AUGUR_TRAIN_NICE` (default 10; 0 turns it off), as the model
//! plugins built on augur-nn nice their training pools' workers. Measured with
//! `cargo bench -p augur-model-pcdt --bench train_throughput -- --phase act --background-train`.

pub use augur_plugin::priority::{current_nice, train_nice};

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
}
