//! The workbench core: what keys, REPL calls and headless scripts all act on, below any user
//! interface (the way gitui's asyncgit sits under its UI). Nothing here draws or reads a
//! terminal; the TUI ([`crate::tui`]) and the scripting API ([`crate::scripting`]) are two front
//! ends over it.
//!
//! - [`mailbox`]: the newest-value-wins slot workers publish their state through.
//! - [`jobs`]: background training jobs (the run-directory training loop of
//!   [`crate::runs::train`] on a thread of its own), the board that lists them and the view each
//!   one publishes.
//! - [`command`]: what a script asks of the workbench panes (show a model, use a dataset, ...).
//! - [`presets`]: the workbench's fresh-model configs, goal dims and demonstration data.
//! - [`data_paths`]: where shipped datasets are found, from any working directory.
//! - [`pretrained`]: the pretrained checkpoints in the box, per env.
//! - [`workbench`]: the state keys act on (dataset, mask, goal sampler, shown model) and the
//!   `t` key's training job.

pub mod command;
pub mod data_paths;
pub mod jobs;
pub mod mailbox;
pub mod presets;
pub mod pretrained;
pub mod workbench;

pub use command::{ShownModel, WorkbenchCmd};
pub use jobs::{Job, JobBoard, JobView};
pub use mailbox::Mailbox;
pub use workbench::Workbench;
