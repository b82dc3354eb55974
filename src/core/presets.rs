//! The workbench's defaults for a fresh model on an env (small and fast enough to train in
//! seconds on a laptop CPU), the model's goal space, and a scripted demonstration set for envs
//! that ship no dataset.

use crate::data::Dataset;
use crate::plugin_host::{EnvFactory, ModelFactory, ModelInstance};
use crate::rollout::model_goal_dim;
use augur_plugin::spec::EnvSpec;
use serde_json::{Value, json};

/// The model config the workbench uses for a fresh model on an env: the dims, plus small,
/// fast hyperparameters for PCDT (k and L from the paper's Sawyer setting; inputs scaled by the
/// data's mean/std, which decides whether a small budget learns: see scripts/tutorial.rhai) and the DTs (the same 3-step context; a
/// 20-step warm-up instead of DT's 10,000, since workbench training runs a few hundred steps).
pub fn model_config(model_id: &str, spec: &EnvSpec) -> Value {
    let goal_dim = model_goal_dim(spec);
    let mut c = json!({
        "observation_dim": spec.observation.dim, "action_dim": spec.action.dim, "goal_dim": goal_dim, "seed": 1,
    });
    let extra = match model_id {
        "pcdt" => json!({"k": 3, "L": 8, "hidden": 32, "encoder_layers": 1, "decoder_layers": 1, "ae_heads": 2,
            "policy_layers": 1, "ae_dropout": 0.0, "policy_dropout": 0.0, "ae_lr": 3e-3, "policy_lr": 3e-3,
            "state_normalization": "mean_std"}),
        "dt-return" | "dt-goal" => {
            json!({"k": 3, "hidden": 32, "layers": 1, "heads": 1, "dropout": 0.0, "lr": 3e-3, "warmup_steps": 20})
        }
        _ => json!({}),
    };
    for (k, v) in extra.as_object().into_iter().flatten() {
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
        obs_noise: None,
    };
    crate::collect::collect(&mut env, demonstrator.as_mut(), &opts, &mut |_| {})
        .map(|c| c.dataset)
        .map_err(|e| format!("collecting demonstrations in {}: {e:#}", factory.id))
}
