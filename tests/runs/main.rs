//! Training, evaluation and run directories: the training loop end to end, batched evaluation, TensorBoard files, plots.
//!
//! One test binary per area (each links the whole host): the modules below were separate
//! binaries before.

#[path = "../support/mod.rs"]
mod support;

mod kill_tests;
mod plot_cli;
mod plot_render;
mod rollout_eval;
mod runs_layout;
mod tfevents_roundtrip;
mod train_e2e;
