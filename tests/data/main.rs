//! Datasets: the D4RL/Minari readers and writer, normalisation, the sampler, and scripted collection.
//!
//! One test binary per area (each links the whole host): the modules below were separate
//! binaries before.

#[path = "../support/mod.rs"]
mod support;

mod collect_antmaze;
mod collect_cli;
mod collect_kitchen;
mod collect_plugins;
mod collect_sawyer;
mod collect_shipped;
mod data_d4rl;
mod data_errors;
mod data_minari;
mod data_normalize;
mod data_sampler;
