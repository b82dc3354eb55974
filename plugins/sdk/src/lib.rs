//! augur's plugin interface.
//!
//! - [`abi`]: the raw, versioned C ABI (`include/augur_plugin.h` is its C twin).
//! - [`spec`]: the JSON documents that cross it (env spec, model description).
//! - [`Env`], [`Model`] and [`export_plugin!`]: the safe side for Rust plugin authors; the macro
//!   generates the `extern "C"` thunks, which catch panics and poison the instance.
//! - [`buffers`]: host-owned writers/readers/sinks, shared by the host and the thunks.
//! - [`Rng`]: a small seeded generator whose state serialises, for deterministic envs.

#![warn(clippy::undocumented_unsafe_blocks)]

pub mod abi;
pub mod buffers;
mod demonstrator;
mod env;
mod error;
mod export;
pub mod fields;
mod guard;
mod model;
pub mod priority;
mod rng;
pub mod spec;
mod tensor;
pub mod testing;

pub use demonstrator::{
    Demonstrator, DemonstratorConfig, DemonstratorRegistration, Observed, RelabelEpisode, Relabelled,
};
pub use env::{Env, EnvRegistration, Step};
pub use error::{Error, Result, expect_len};
pub use export::{__entry_impl, Plugin};
pub use model::{Model, ModelRegistration};
pub use rng::Rng;
pub use spec::{
    BoxSpace, DemonstratorInfo, DemonstratorOffer, Dim, EnvSpec, EpisodePlan, FieldSpec, ModelDescription, PhaseSpec,
    RelabelRule, RelabelSource, StateNormalization, SuccessMetric, SuccessRule, TrainingGoal,
};
pub use tensor::{Batch, Tensor, TensorData, TensorRef, named_views};

/// Re-exported so plugin crates need no direct serde_json dependency.
pub use serde_json;
