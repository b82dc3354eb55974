//! Shared candle building blocks for augur's model plugins.
//!
//! One job per module, candle-transformers style: every module is built from a
//! [`VarBuilder`](candle_nn::VarBuilder) and takes its train/eval mode explicitly through a
//! [`Ctx`]; there are no hidden globals (dropout draws from the [`Ctx`]'s seeded
//! [`augur_plugin::Rng`] on CPU).
//!
//! - [`init`]: a seeded `VarMap` backend, so parameter initialisation is reproducible.
//! - [`layers`]: [`Ctx`], [`linear`], [`LayerNorm`], [`Dropout`].
//! - [`pos`]: sinusoidal positional encodings (interleaved sin/cos, or `[sin | cos]` halves).
//! - [`attention`]: multi-head self-attention with additive masks (causal, key-padding).
//! - [`transformer`]: pre-/post-LN blocks with a GELU MLP and a stack with optional final LN.
//! - [`mixture`]: a mixture-of-Gaussians action head's outputs (density, most probable mean).
//! - [`optim`]: Adam/AdamW with global-norm clipping and state that saves as tensors.
//! - [`alloc`]: the model plugins' caching allocator (feature `mimalloc`).
//! - [`model`]: the [`Net`] trait and [`CandleModel`], which turns a `Net` into an
//!   [`augur_plugin::Model`] (device, batch → tensors, safetensors checkpoints).
//!
//! See `API.md` next to this crate's `Cargo.toml` for a short guide.

pub mod alloc;
pub mod attention;
mod fused;
pub mod init;
pub mod layers;
pub mod mixture;
pub mod model;
pub mod optim;
pub mod pool;
pub mod pos;
pub mod transformer;

pub use attention::{MASK_VALUE, MultiHeadAttention, causal_mask, key_padding_mask};
/// `x Wᵀ + b` for a `candle_nn::Linear` as one fused graph node (forward and backward) on the
/// CPU; the layer's own `forward` elsewhere. Every model's linear layers should go through it.
pub use fused::linear as linear_forward;
pub use fused::matmul_backend;
pub use init::seeded_var_builder;
pub use layers::{Activation, Ctx, Dropout, LayerNorm, LinearInit, linear, linear_init, linear_params};
pub use mixture::GaussianMixture;
pub use model::{CandleModel, Inputs, Loss, Net, PhaseOptimizer, device_from_name, parse_config};
pub use optim::{OptimConfig, OptimKind, Optimizer, StepStats};
pub use pos::{PeKind, sinusoidal};
pub use transformer::{Block, NormPlacement, Transformer, TransformerConfig, WeightInit};

pub use candle_core;
pub use candle_nn;

/// Converts a candle error into the SDK's error type (kind `Failed`) with context.
pub fn cerr(what: &str) -> impl FnOnce(candle_core::Error) -> augur_plugin::Error + '_ {
    move |e| augur_plugin::Error::failed(format!("{what}: {e}"))
}

/// Defines the functions `#[serde(default = "…")]` needs, one line per default, so a config's
/// defaults read as a table: `augur_nn::serde_defaults! { d_k: usize = 20; d_lr: f64 = 1e-4; }`.
#[macro_export]
macro_rules! serde_defaults {
    ($($name:ident: $t:ty = $v:expr;)*) => {
        $(fn $name() -> $t {
            $v
        })*
    };
}
