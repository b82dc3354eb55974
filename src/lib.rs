//! augur's host application.
//!
//! - [`plugin_host`]: loading plugins through the C ABI, safe handles to env and model
//!   instances, and the conformance validator.
//! - [`rollout`]: models acting in envs: rolling contexts, batched evaluation.
//! - [`checkpoint`]: one-file checkpoints (safetensors + augur's JSON header).
//! - [`cli`]: the `augur` command line.
//! - [`core`]: the workbench core under keys, REPL and headless scripts: training jobs and
//!   their board, the workbench state, what scripts ask of the panes.
//! - [`collect`]: scripted data collection in the real envs (the `Collector` trait, the Sawyer
//!   collector) and the replay consistency check of collected files.
//! - [`data`]: D4RL/Minari dataset readers, the D4RL writer, episode segmentation and the
//!   trajectory sampler.
//! - [`scripting`]: the rhai scripting API and its sandboxed [`scripting::Session`].
//! - [`plot`]: PNG plots of runs (loss curves, evaluation scores, maze trajectories) and the
//!   small raster library behind them.
//! - [`runs`]: run directories (metrics, checkpoints, evaluation results), the training loop.
//! - [`tui`]: the interactive workbench (`augur` alone): panes, workers, themes, keys.

pub mod checkpoint;
pub mod cli;
pub mod collect;
pub mod core;
pub mod data;
pub mod plot;
pub mod plugin_host;
pub mod priority;
pub mod rollout;
pub mod runs;
pub mod scripting;
pub mod tui;
pub mod xdg;
