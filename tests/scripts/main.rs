//! The rhai API: objects and functions, goal functions, normalisation, and the shipped scripts end to end.
//!
//! One test binary per area (each links the whole host): the modules below were separate
//! binaries before.

#[path = "../support/mod.rs"]
mod support;

mod script_api;
mod script_experiments;
mod script_goal_fn;
mod script_normalization;
