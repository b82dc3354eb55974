//! augur's host application.
//!
//! - [`plugin_host`]: loading plugins through the C ABI, safe handles to env and model
//!   instances, and the conformance validator.
//! - [`checkpoint`]: one-file checkpoints (safetensors + augur's JSON header).
//! - [`cli`]: the `augur` command line.

pub mod checkpoint;
pub mod cli;
pub mod plugin_host;
