//! The PCDT paper's baselines (plugins/models/pcdt/METHOD.md §8) as augur model plugins, in candle on [`augur_nn`].
//! One cdylib, five model ids:
//!
//! | id | model | file |
//! |---|---|---|
//! | `dt-return` | DT_R: Decision Transformer on (R̂_t, s_t, a_t) | [`dt`] |
//! | `dt-goal` | DT_G: the same with a goal token Linear(g) in place of R̂_t | [`dt`] |
//! | `wt` | Waypoint Transformer: waypoint MLP, then a minGPT Gaussian policy | [`wt`] |
//! | `gcbc` | RvS-G: MLP over concat(s, g), Gaussian head | [`gcbc`] |
//! | `bc` | the same MLP without the goal | [`gcbc`] |
//!
//! # Config keys (defaults; `observation_dim`, `action_dim`, `goal_dim` are required, and
//! every model accepts `device` ("cpu"), `seed` (0) and `env_spec` (ignored))
//!
//! **dt-return / dt-goal**: `k` 20, `hidden` 128, `layers` 3, `heads` 1, `ff` null (= 4·hidden),
//! `activation` "relu" ("gelu", "gelu_tanh"), `dropout` 0.1, `max_timestep` 1000,
//! `return_scale` 1.0 (DT_R), `action_tanh` true, `optimizer` "adamw", `lr` 1e-4,
//! `weight_decay` 1e-4, `warmup_steps` 10000, `grad_clip` 0.25.
//!
//! **wt**: `k` 20, `K` 30, `goal_indices` null (= 0..goal_dim), `waypoint_hidden`
//! [1024, 1024, 1024, 1024], `waypoint_lr` 1e-3, `waypoint_grad_clip` null,
//! `waypoint_loss_on_padding` false (released: true), `hidden` 128, `layers` 2, `heads` 16,
//! `ff` null (= 4·hidden), `activation` "gelu", `dropout` 0.15, `embed_dropout` null (= dropout),
//! `padding_mask` false (released), `head_hidden` 512, `head_mlp` [1024], `log_std_init` 0,
//! `optimizer` "adam", `lr` 1e-3, `weight_decay` 0, `grad_clip` null.
//!
//! **gcbc / bc**: `k` 1, `hidden` [1024, 1024], `dropout` 0 (Kitchen 0.1), `log_std_init` 0,
//! `optimizer` "adam", `lr` 1e-3, `weight_decay` 0, `grad_clip` null.
//!
//! **every model**: `state_normalization` — `"mean_std"` for dt-return and dt-goal (the
//! original DT normalises states by the dataset mean and std, plugins/models/pcdt/METHOD.md §8), `"none"` for wt, gcbc
//! and bc (their released code uses raw states). The host reads it from `describe().config`,
//! normalises states and state-valued goals itself and keeps the statistics in the checkpoint;
//! the networks only ever see what the host hands them.
//!
//! Goal / window sampling are the host's job too.

pub mod common;
pub mod dt;
pub mod gcbc;
pub mod wt;

// The caching allocator (and its tuning) is `augur_nn::alloc`, shared with the PCDT plugin.

pub use common::Warmup;
pub use dt::{DT_GOAL_ID, DT_RETURN_ID, DecisionTransformer, DtConditioning, DtConfig};
pub use gcbc::{BC_ID, GCBC_ID, Gcbc, GcbcConfig};
pub use wt::{WT_ID, WaypointTransformer, WtConfig};

use augur_plugin::serde_json::Value;
use augur_plugin::{Model, ModelRegistration, Result};

fn create_dt(id: &str, config: &Value) -> Result<Box<dyn Model>> {
    augur_nn::alloc::tune_allocator();
    Ok(Box::new(dt::build(id, config)?))
}

fn create_wt(_id: &str, config: &Value) -> Result<Box<dyn Model>> {
    augur_nn::alloc::tune_allocator();
    Ok(Box::new(wt::build(config)?))
}

fn create_gcbc(id: &str, config: &Value) -> Result<Box<dyn Model>> {
    augur_nn::alloc::tune_allocator();
    Ok(Box::new(gcbc::build(id, config)?))
}

/// Builds any of the five ids (for Rust callers and tests).
pub fn create(id: &str, config: &Value) -> Result<Box<dyn Model>> {
    match id {
        DT_RETURN_ID | DT_GOAL_ID => create_dt(id, config),
        WT_ID => create_wt(id, config),
        GCBC_ID | BC_ID => create_gcbc(id, config),
        other => {
            Err(augur_plugin::Error::invalid(format!("unknown model id '{other}' (this plugin has {:?})", MODEL_IDS)))
        }
    }
}

pub const MODEL_IDS: [&str; 5] = [DT_RETURN_ID, DT_GOAL_ID, WT_ID, GCBC_ID, BC_ID];

augur_plugin::export_plugin! {
    name: "augur-model-baselines",
    version: env!("CARGO_PKG_VERSION"),
    envs: [],
    models: [
        ModelRegistration::new(DT_RETURN_ID, "DT_R: Decision Transformer on (return-to-go, state, action) tokens (Chen et al. 2021)", create_dt),
        ModelRegistration::new(DT_GOAL_ID, "DT_G: Decision Transformer with a goal token in place of the return-to-go", create_dt),
        ModelRegistration::new(WT_ID, "Waypoint Transformer: waypoint network + minGPT Gaussian policy (Badrinath et al. 2023)", create_wt),
        ModelRegistration::new(GCBC_ID, "GCBC (RvS-G): goal-conditioned MLP with a diagonal Gaussian head", create_gcbc),
        ModelRegistration::new(BC_ID, "BC: MLP with a diagonal Gaussian head (no goal)", create_gcbc),
    ],
}
