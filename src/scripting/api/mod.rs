//! The typed script API: objects (`Env`, `Dataset`, `Model`, `Mask`, `Goal`, `GoalSampler`,
//! `Trajectory`, `Rollout`, `Record`) and the functions that make and use them. Property access
//! goes through one indexer per type, so an unknown field is an error that lists the valid ones.
//!
//! State normalisation: a model whose config says `state_normalization: "mean_std"` gets the
//! training dataset's statistics on its first `train` (kept across resumes, saved in its
//! checkpoints, restored by `load`), and every `evaluate`, `rollout` and `predictions` applies
//! them through [`crate::rollout::ContextBuffer`] (predicted states come back in raw units).
//!
//! One file per API object, each registering its own functions: [`env`], [`dataset`],
//! [`model`], [`goal`] (masks and goals), [`rollout`], [`evaluate`], [`collect`]; the session's
//! shared state is [`host`], results are [`record`], option parsing is [`options`], and
//! [`misc`] holds help, sweeps and tables. Training jobs and `show` live beside this module
//! ([`super::jobs`], [`super::show`]).

pub mod collect;
pub mod dataset;
pub mod env;
pub mod evaluate;
pub mod goal;
pub mod host;
pub mod misc;
pub mod model;
pub mod options;
pub mod record;
pub mod rollout;

pub use dataset::{DS_FIELDS, Ds, DsObj};
pub use env::{ENV_FIELDS, ENV_METHODS, Env, EnvObj};
pub use goal::{Goal, RNG_METHODS};
pub(crate) use host::Host;
pub use host::{Reaped, RunRow};
pub use misc::FUNCTIONS;
pub use model::{MODEL_FIELDS, Model, ModelObj, Pending};
pub use record::Record;

/// Every API function that takes an options map, with the keys it accepts (for `help`, and for
/// the fuzzer, which calls each with random maps).
pub fn option_maps() -> Vec<(&'static str, Vec<&'static str>)> {
    vec![
        ("train", crate::scripting::jobs::TRAIN_OPTIONS.iter().map(|(k, _)| *k).collect()),
        ("start", crate::scripting::jobs::TRAIN_OPTIONS.iter().map(|(k, _)| *k).collect()),
        ("evaluate", evaluate::EVAL_OPTS.to_vec()),
        ("collect", collect::COLLECT_OPTS.to_vec()),
        ("rollout", rollout::ROLLOUT_OPTS.to_vec()),
        ("dataset", vec!["env"]),
    ]
}
pub use rollout::{ROLLOUT_FIELDS, ROLLOUT_METHODS, Rollout, RolloutObj};

use super::goals::{GoalSampler, Trajectory};
use super::masks::{Mask, ScriptRng};
use rhai::Engine;
use std::rc::Rc;

pub(crate) fn register(engine: &mut Engine, host: Rc<Host>) {
    engine
        .register_type_with_name::<Env>("Env")
        .register_type_with_name::<Ds>("Dataset")
        .register_type_with_name::<Model>("Model")
        .register_type_with_name::<Mask>("Mask")
        .register_type_with_name::<Goal>("Goal")
        .register_type_with_name::<GoalSampler>("GoalSampler")
        .register_type_with_name::<Trajectory>("Trajectory")
        .register_type_with_name::<Record>("Record")
        .register_type_with_name::<Rollout>("Rollout")
        .register_type_with_name::<super::jobs::JobRef>("Job")
        .register_type_with_name::<ScriptRng>("Rng");
    env::register_env(engine, host.clone());
    dataset::register_dataset(engine, host.clone());
    model::register_model(engine, host.clone());
    goal::register_masks_goals(engine, host.clone());
    super::jobs::register(engine, host.clone());
    super::show::register(engine, host.clone());
    evaluate::register_eval(engine, host.clone());
    rollout::register_rollout(engine, host.clone());
    collect::register_collect(engine, host.clone());
    misc::register_misc(engine, host);
}
