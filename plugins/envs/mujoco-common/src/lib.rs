//! Shared pieces of augur's MuJoCo env plugins (AntMaze, Kitchen, Sawyer, point mass):
//! - [`state`]: a versioned binary codec for `get_state`/`set_state` payloads;
//! - [`canvas`]: a character grid for `render_text`, with world → cell projection and overlays;
//! - [`assets`]: where the vendored model assets are found at run time;
//! - [`config`]: reading an env's JSON config with the same checks and messages.

pub mod assets;
pub mod canvas;
pub mod config;
pub mod state;

pub use canvas::{Canvas, Projection};
pub use state::{StateReader, StateWriter};
