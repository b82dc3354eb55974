//! The workbench's defaults for a fresh model on an env (small and fast enough to train in
//! seconds on a laptop CPU), the model's goal space, and a scripted demonstration set for envs
//! that ship no dataset.

use crate::data::{Dataset, DatasetBuilder, SegmentOptions};
use crate::plugin_host::{EnvInstance, ModelFactory, ModelInstance};
use crate::rollout::model_goal_dim;
use augur_plugin::Rng;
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

/// A demonstration dataset for envs whose goal is a position reached by position-delta
/// actions (Sawyer, point masses): a noisy proportional controller; random actions otherwise.
pub fn collect_demos(env: &mut EnvInstance, episodes: u64, seed: u64) -> Result<Dataset, String> {
    let spec = env.spec().clone();
    let (od, ad) = (spec.observation.dim, spec.action.dim);
    let mut b = DatasetBuilder::new(od, ad);
    let mut rng = Rng::new(seed);
    let p = spec.position_indices.clone();
    let controllable = p.len() == spec.goal.dim && ad >= p.len();
    for ep in 0..episodes {
        let (mut obs, _) = env.reset(seed + ep, &Value::Null).map_err(|e| e.to_string())?;
        let goal = env.goal().map_err(|e| e.to_string())?;
        for _ in 0..spec.max_steps.min(200) {
            let a: Vec<f32> = (0..ad)
                .map(|i| {
                    let u = if controllable && i < p.len() { 8.0 * (goal[i] - obs[p[i]]) } else { 0.0 };
                    (u + 0.3 * rng.normal() as f32).clamp(spec.action.low(i).max(-1.0), spec.action.high(i).min(1.0))
                })
                .collect();
            let t = env.step(&a).map_err(|e| e.to_string())?;
            b.push(&obs, &a, t.reward, t.terminated, t.truncated, &[]);
            obs = t.observation;
            if t.terminated || t.truncated {
                break;
            }
        }
        b.end_episode();
    }
    Ok(b.finish(&SegmentOptions::default()))
}
