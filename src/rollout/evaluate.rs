//! Batched evaluation: N envs step together (the plugin's `step_batch`, split over the cores),
//! one batched `act` call per step, episodes handed out until the requested count is done.
//! States and goals reach the model through [`ContextBuffer`], normalised with
//! [`EvalOptions::normalization`] when the model's config says `state_normalization: "mean_std"`.

use super::context::ContextBuffer;
use super::episode::{Episode, goal_distance};
use super::goal::GoalProjection;
use crate::data::normalize::{Normalization, StateNormalization};
use crate::plugin_host::{CallError, EnvInstance, ModelInstance, StepOutcome};
use augur_plugin::spec::EnvSpec;
use serde::Serialize;
use serde_json::Value;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// The rollout goal reaches an env as the reset option `{"goal": [...]}` (the plugin contract);
/// an env that ignores it would silently use its own goal and every score would be wrong, so
/// the goal it reports after the reset must be the one asked for.
pub fn check_goal_taken(env: &EnvInstance, options: &Value, env_goal: &[f32]) -> Result<(), String> {
    let Some(asked) = options.get("goal").and_then(Value::as_array) else { return Ok(()) };
    let asked: Vec<f64> = asked.iter().filter_map(Value::as_f64).collect();
    let taken = asked.len() == env_goal.len()
        && asked.iter().zip(env_goal).all(|(a, g)| (a - *g as f64).abs() <= 1e-4 * (1.0 + a.abs()));
    if taken {
        Ok(())
    } else {
        Err(format!(
            "{} ignored the reset option goal {asked:?}: after the reset its goal is {env_goal:?}; an env must take \
             the rollout goal from reset's options.goal",
            env.target()
        ))
    }
}

#[derive(Clone, Debug)]
pub struct EvalOptions {
    pub episodes: usize,
    /// Seed of episode e is `seed + e`.
    pub seed: u64,
    /// Reset options JSON passed to every reset (e.g. a fixed goal).
    pub reset_options: Value,
    pub goal: GoalProjection,
    /// Return-to-go at the start of each episode (DT_R); 1 for sparse goal reaching.
    pub target_return: f32,
    /// The statistics the model was trained with; required when its config says
    /// `state_normalization: "mean_std"`, refused when it says `"none"`.
    pub normalization: Option<Arc<Normalization>>,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            episodes: 10,
            seed: 0,
            reset_options: Value::Null,
            goal: GoalProjection::EnvGoal,
            target_return: 1.0,
            normalization: None,
        }
    }
}

/// Checks that `norm` is what `model`'s config asks for (statistics present exactly when it
/// says `mean_std`); the error names the model and what to do.
pub fn check_normalization(model_id: &str, config: &Value, norm: Option<&Normalization>) -> Result<(), String> {
    match (StateNormalization::from_config(model_id, config)?, norm) {
        (StateNormalization::MeanStd, None) => Err(format!(
            "model '{model_id}' normalises its states (state_normalization = \"mean_std\") but no statistics were given: pass the dataset mean/std it was trained with (a checkpoint's header carries them)"
        )),
        (StateNormalization::None, Some(_)) => Err(format!(
            "model '{model_id}' has state_normalization = \"none\" but normalisation statistics were given; they would be applied to a model that expects raw states"
        )),
        _ => Ok(()),
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EpisodeResult {
    pub episode: usize,
    pub seed: u64,
    pub success: bool,
    #[serde(rename = "return")]
    pub episode_return: f64,
    pub length: u32,
    /// The D4RL-style normalised score of this episode (× 100).
    pub score: f64,
    /// ‖position − goal‖ at the end (null when the env goal is not a position).
    pub final_distance: Option<f64>,
    pub min_distance: Option<f64>,
    /// The env's goal for the episode.
    pub goal: Vec<f32>,
    /// Positions (the spec's `position_indices`) from the first observation to the last.
    pub path: Vec<Vec<f32>>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalReport {
    pub env_id: String,
    pub episodes: Vec<EpisodeResult>,
    pub mean_score: f64,
    pub std_score: f64,
    pub success_rate: f64,
}

/// The normalised score (× 100) of an episode, by the env's success metric: goal reaching is
/// success × 100; task completion is return / max_return × 100 (max_return from the spec's
/// `extra.max_return`, else the number of `extra.tasks`, else 1).
pub fn episode_score(spec: &EnvSpec, episode_return: f64, success: bool) -> f64 {
    match spec.success.kind.as_str() {
        "goal_distance" => 100.0 * success as u8 as f64,
        "tasks_completed" => {
            let max = spec
                .extra
                .get("max_return")
                .and_then(Value::as_f64)
                .or_else(|| spec.extra.get("tasks").and_then(Value::as_array).map(|t| t.len() as f64))
                .filter(|m| *m > 0.0)
                .unwrap_or(1.0);
            100.0 * (episode_return / max).clamp(0.0, 1.0)
        }
        _ => episode_return,
    }
}

pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (0.0, 0.0);
    }
    let m = xs.iter().sum::<f64>() / xs.len() as f64;
    let v = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / xs.len() as f64;
    (m, v.sqrt())
}

/// Distance from the agent's position (`position_indices`) to a goal of the same size.
#[derive(Clone, Default)]
struct Running {
    episode: usize,
    seed: u64,
    tally: Episode,
    active: bool,
    goal: Vec<f32>,
    path: Vec<Vec<f32>>,
    min_d: Option<f64>,
    last_d: Option<f64>,
}

/// Runs `opts.episodes` episodes of `model` in `envs` (all of one factory), `envs.len()` at a
/// time. `progress(done, total)` is called as episodes finish; returning false cancels.
pub fn evaluate(
    model: &mut ModelInstance,
    envs: &mut [EnvInstance],
    opts: &EvalOptions,
    progress: impl FnMut(usize, usize) -> bool,
) -> Result<EvalReport, String> {
    evaluate_cancellable(model, envs, opts, progress, &AtomicBool::new(false))
}

/// As [`evaluate`], also stopping between steps once `cancel` is set (Ctrl-C, the TUI).
pub fn evaluate_cancellable(
    model: &mut ModelInstance,
    envs: &mut [EnvInstance],
    opts: &EvalOptions,
    mut progress: impl FnMut(usize, usize) -> bool,
    cancel: &AtomicBool,
) -> Result<EvalReport, String> {
    let n = envs.len();
    if n == 0 {
        return Err("evaluation needs at least one env".into());
    }
    let spec = envs[0].spec().clone();
    let desc = model.description().clone();
    if desc.action_dim != spec.action.dim {
        return Err(format!("the model acts in {} dims, env '{}' takes {}", desc.action_dim, spec.id, spec.action.dim));
    }
    let k = desc.context_length();
    let goal_dim = desc.config.get("goal_dim").and_then(Value::as_u64).map(|g| g as usize).unwrap_or(spec.goal.dim);
    let (od, ad) = (spec.observation.dim, spec.action.dim);
    check_normalization(&desc.id, &desc.config, opts.normalization.as_deref())?;
    let mut ctx = ContextBuffer::new(n, k, od, ad, goal_dim).with_normalization(opts.normalization.clone())?;
    let mut run = vec![Running::default(); n];
    let mut results = Vec::with_capacity(opts.episodes);
    let mut next_episode = 0usize;
    let call = |e: CallError| e.to_string();
    let position = |obs: &[f32]| -> Vec<f32> { spec.position_indices.iter().map(|&j| obs[j]).collect() };

    let start = |i: usize,
                 env: &mut EnvInstance,
                 ctx: &mut ContextBuffer,
                 run: &mut Running,
                 next: &mut usize|
     -> Result<(), String> {
        if *next >= opts.episodes {
            run.active = false;
            return Ok(());
        }
        let seed = opts.seed + *next as u64;
        let (obs, _) = env.reset(seed, &opts.reset_options).map_err(call)?;
        let env_goal = env.goal().map_err(call)?;
        check_goal_taken(env, &opts.reset_options, &env_goal)?;
        let goal = opts.goal.project(&env_goal);
        if goal.len() != goal_dim {
            return Err(format!(
                "the goal has {} dims, the model wants {goal_dim} (pick a goal projection)",
                goal.len()
            ));
        }
        ctx.reset(i, &obs, &goal, opts.target_return);
        let d = goal_distance(&spec, &obs, &env_goal);
        *run = Running {
            episode: *next,
            seed,
            active: true,
            path: vec![position(&obs)],
            goal: env_goal,
            min_d: d,
            last_d: d,
            ..Default::default()
        };
        *next += 1;
        Ok(())
    };
    for (i, env) in envs.iter_mut().enumerate() {
        start(i, env, &mut ctx, &mut run[i], &mut next_episode)?;
    }

    let mut obs = vec![0.0f32; n * od];
    let mut outcomes = vec![StepOutcome::default(); n];
    while run.iter().any(|r| r.active) {
        if cancel.load(Ordering::Relaxed) {
            return Err(format!("evaluation cancelled after {} of {} episodes", results.len(), opts.episodes));
        }
        let fields = ctx.fields(&desc.context)?;
        let actions = model.act(&fields, n).map_err(call)?;
        if run.iter().all(|r| r.active) {
            EnvInstance::step_batch(envs, &actions, &mut obs, &mut outcomes).map_err(call)?;
        } else {
            for i in (0..n).filter(|&i| run[i].active) {
                outcomes[i] =
                    envs[i].step_into(&actions[i * ad..(i + 1) * ad], &mut obs[i * od..(i + 1) * od]).map_err(call)?;
            }
        }
        for i in 0..n {
            if !run[i].active {
                continue;
            }
            let s = outcomes[i];
            let o = &obs[i * od..(i + 1) * od];
            let r = &mut run[i];
            let over = r.tally.record(&spec, &s);
            r.path.push(position(o));
            let d = goal_distance(&spec, o, &r.goal);
            r.last_d = d;
            r.min_d = match (r.min_d, d) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
            ctx.record_step(i, &actions[i * ad..(i + 1) * ad], s.reward, o);
            if over {
                let Episode { t, ret, success, .. } = r.tally;
                results.push(EpisodeResult {
                    episode: r.episode,
                    seed: r.seed,
                    success,
                    episode_return: ret,
                    length: t,
                    score: episode_score(&spec, ret, success),
                    final_distance: r.last_d,
                    min_distance: r.min_d,
                    goal: std::mem::take(&mut r.goal),
                    path: std::mem::take(&mut r.path),
                });
                if !progress(results.len(), opts.episodes) {
                    return Err(format!("evaluation cancelled after {} of {} episodes", results.len(), opts.episodes));
                }
                start(i, &mut envs[i], &mut ctx, &mut run[i], &mut next_episode)?;
            }
        }
    }
    results.sort_by_key(|r| r.episode);
    let scores: Vec<f64> = results.iter().map(|r| r.score).collect();
    let (mean_score, std_score) = mean_std(&scores);
    let success_rate = results.iter().filter(|r| r.success).count() as f64 / results.len().max(1) as f64;
    Ok(EvalReport { env_id: spec.id.clone(), episodes: results, mean_score, std_score, success_rate })
}
