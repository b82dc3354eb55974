//! The plugin host: loading, instances through the ABI, and the plugin CLI.
//!
//! One test binary per area (each links the whole host): the modules below were separate
//! binaries before.

#[path = "../support/mod.rs"]
mod support;

mod plugin_cli;
mod plugin_instances;
mod plugin_isolation;
mod plugin_loading;
