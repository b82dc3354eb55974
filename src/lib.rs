//! augur's host application.
//!
//! - [`plugin_host`]: loading plugins through the C ABI, safe handles to env and model
//!   instances, and the conformance validator.
//! - [`rollout`]: models acting in envs: rolling contexts, batched evaluation.
//! - [`checkpoint`]: one-file checkpoints (safetensors + augur's JSON header).
//! - [`cli`]: the `augur` command line.
//! - [`data`]: D4RL/Minari dataset readers, the D4RL writer, episode segmentation and the
//!   trajectory sampler.

pub mod checkpoint;
pub mod cli;
pub mod data;
pub mod plugin_host;
pub mod rollout;
