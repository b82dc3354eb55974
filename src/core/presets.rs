//! The workbench's defaults for a fresh model on an env (the model's own `workbench` preset), the
//! model's goal space, and a scripted demonstration set for envs
//! that ship no dataset.

use crate::data::Dataset;
use crate::plugin_host::{EnvFactory, ModelFactory, ModelInstance};
use crate::rollout::model_goal_dim;
use augur_plugin::spec::EnvSpec;
use serde_json::{Value, json};

/// The model config the workbench uses for a fresh model on an env: the dims, a seed, and the
/// model's own `workbench` preset (small, fast hyperparameters it declares in its description;
/// none for a model without one).
pub fn model_config(factory: &ModelFactory, spec: &EnvSpec) -> Value {
    let goal_dim = model_goal_dim(spec);
    let mut c = json!({
        "observation_dim": spec.observation.dim, "action_dim": spec.action.dim, "goal_dim": goal_dim, "seed": 1,
    });
    let unit = json!({"observation_dim": 1, "action_dim": 1, "goal_dim": 1});
    let preset =
        ModelInstance::create(factory, &unit).ok().and_then(|m| m.description().presets.get("workbench").cloned());
    for (k, v) in preset.as_ref().and_then(Value::as_object).into_iter().flatten() {
        c[k] = v.clone();
    }
    c
}

/// The agent's position in an observation (x, y and z when the env names three indices).
pub fn position(spec: &EnvSpec, obs: &[f32]) -> Option<[f32; 3]> {
    let p = &spec.position_indices;
    if p.len() < 2 {
        return None;
    }
    Some([obs[p[0]], obs[p[1]], p.get(2).map(|&i| obs[i]).unwrap_or(0.0)])
}

/// Creates a model from `config`, retrying with only the dims when the plugin rejects the
/// extras (a third-party model that knows none of the preset's keys).
pub fn create_model(factory: &ModelFactory, spec: &EnvSpec, config: &Value) -> Result<ModelInstance, String> {
    match ModelInstance::create(factory, config) {
        Ok(m) => Ok(m),
        Err(first) => {
            let dims = json!({"observation_dim": spec.observation.dim, "action_dim": spec.action.dim, "goal_dim": model_goal_dim(spec)});
            ModelInstance::create(factory, &dims).map_err(|_| first.to_string())
        }
    }
}

/// A demonstration dataset for envs that ship none: `episodes` episodes from the env's own
/// demonstrator (its default variant), else the generic fallback, through the collection
/// framework (src/collect).
pub fn collect_demos(factory: &EnvFactory, episodes: u64, seed: u64) -> Result<Dataset, String> {
    let crate::collect::Setup { mut env, mut demonstrator } =
        crate::collect::setup(factory, None, seed).map_err(|e| format!("{e:#}"))?;
    let opts = crate::collect::CollectOptions {
        amount: crate::collect::Amount::Episodes(episodes.max(1) as usize),
        seed,
        ..Default::default()
    };
    crate::collect::collect(&mut env, demonstrator.as_mut(), &opts, &mut |_| {})
        .map(|c| c.dataset)
        .map_err(|e| format!("collecting demonstrations in {}: {e:#}", factory.id))
}
