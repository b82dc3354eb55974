//! The workbench: the app with live workers, configuration, snapshots, and the binary driven in tmux.
//!
//! One test binary per area (each links the whole host): the modules below were separate
//! binaries before.

mod tui_app;
mod tui_config;
mod tui_snapshots;
mod tui_tmux;
