//! The plugin host: finds plugin files, loads them through the versioned C ABI (never
//! unloading them), and wraps their env and model instances in safe handles.

#![warn(clippy::undocumented_unsafe_blocks)]

mod call;
mod demonstrator;
pub mod discovery;
mod env;
pub mod fatal;
pub mod isolation;
mod loader;
mod model;
mod registry;
pub mod validate;

pub use call::CallError;
pub use demonstrator::{DemonstratorInstance, RelabelArrays};
pub use env::{EnvInstance, StepOutcome, Transition};
pub use isolation::Isolation;
pub use loader::{EnvFactory, LoadError, ModelFactory, PluginLibrary, fuzz_descriptor, load_plugin, load_plugin_as};
pub use model::ModelInstance;
pub use registry::{Registry, RegistryProblem, UnknownFactory};
