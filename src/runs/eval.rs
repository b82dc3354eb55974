//! Batched evaluation over several seeds. The same loop as [`crate::rollout::evaluate`] (N envs
//! stepped together through the plugin's batched entry point, one batched `act` per step) that
//! also records each episode's final and minimum distance to the goal and its path (the env's
//! `position_indices`), for tables and plots.

use super::progress::Progress;
use crate::plugin_host::{CallError, EnvInstance, ModelInstance, StepOutcome};
use crate::rollout::ContextBuffer;
use crate::rollout::evaluate::{EvalOptions, episode_score};
use serde::Serialize;
use serde_json::Value;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

#[derive(Clone, Debug, Serialize)]
pub struct Episode {
    /// Index of the seed group in [`SeedsReport::per_seed`].
    pub seed_group: usize,
    pub episode: usize,
    pub seed: u64,
    pub success: bool,
    #[serde(rename = "return")]
    pub episode_return: f64,
    pub length: u32,
    pub score: f64,
    /// ‖position − goal‖ at the end (null when the goal is not a position).
    pub final_distance: Option<f64>,
    pub min_distance: Option<f64>,
    pub goal: Vec<f32>,
    /// Positions (`position_indices`) from the first observation to the last.
    pub path: Vec<Vec<f32>>,
}

#[derive(Clone, Debug, Serialize)]
pub struct SeedResult {
    pub seed: u64,
    pub mean_score: f64,
    pub success_rate: f64,
    pub mean_final_distance: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct SeedsReport {
    pub env_id: String,
    pub per_seed: Vec<SeedResult>,
    /// Mean ± std over seeds of the per-seed mean score.
    pub mean_score: f64,
    pub std_score: f64,
    pub success_rate: f64,
    pub success_std: f64,
    pub final_distance: Option<f64>,
    pub final_distance_std: Option<f64>,
    pub episodes: Vec<Episode>,
    pub wall_s: f64,
}

pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (0.0, 0.0);
    }
    let m = xs.iter().sum::<f64>() / xs.len() as f64;
    let v = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / xs.len() as f64;
    (m, v.sqrt())
}

fn distance(spec: &augur_plugin::spec::EnvSpec, obs: &[f32], goal: &[f32]) -> Option<f64> {
    let ix = &spec.position_indices;
    if ix.is_empty() || goal.len() != ix.len() {
        return None;
    }
    Some(ix.iter().zip(goal).map(|(&i, &g)| ((obs[i] - g) as f64).powi(2)).sum::<f64>().sqrt())
}

#[derive(Clone, Default)]
struct Running {
    episode: usize,
    seed: u64,
    ret: f64,
    length: u32,
    success: bool,
    active: bool,
    goal: Vec<f32>,
    path: Vec<Vec<f32>>,
    min_d: Option<f64>,
    last_d: Option<f64>,
}

/// Runs `base.episodes` episodes for each seed in `seeds` (episode e of seed s uses env seed
/// `s * 1_000_000 + e`). `progress` gets (done, total) episodes; `cancel` stops between steps.
pub fn evaluate_seeds(
    model: &mut ModelInstance,
    envs: &mut [EnvInstance],
    base: &EvalOptions,
    seeds: &[u64],
    progress: &mut dyn FnMut(&Progress),
    cancel: &AtomicBool,
) -> Result<SeedsReport, String> {
    let started = Instant::now();
    let n = envs.len();
    if n == 0 {
        return Err("evaluation needs at least one env".into());
    }
    let spec = envs[0].spec().clone();
    let desc = model.description().clone();
    if desc.action_dim != spec.action.dim {
        return Err(format!("the model acts in {} dims, env '{}' takes {}", desc.action_dim, spec.id, spec.action.dim));
    }
    let k = desc.config.get("k").and_then(Value::as_u64).unwrap_or(1).max(1) as usize;
    let goal_dim = desc.config.get("goal_dim").and_then(Value::as_u64).map(|g| g as usize).unwrap_or(spec.goal.dim);
    let (od, ad) = (spec.observation.dim, spec.action.dim);
    let total = (base.episodes * seeds.len()) as u64;
    let label = format!("evaluate {} on {}", desc.id, spec.id);
    let call = |e: CallError| e.to_string();
    let mut episodes = Vec::new();
    let mut per_seed = Vec::new();
    for (group, &seed) in seeds.iter().enumerate() {
        let mut ctx = ContextBuffer::new(n, k, od, ad, goal_dim);
        let mut run = vec![Running::default(); n];
        let mut next = 0usize;
        let mut results: Vec<Episode> = Vec::new();
        let start = |i: usize, env: &mut EnvInstance, ctx: &mut ContextBuffer, run: &mut Running, next: &mut usize| -> Result<(), String> {
            if *next >= base.episodes {
                run.active = false;
                return Ok(());
            }
            let s = seed * 1_000_000 + *next as u64;
            let (obs, _) = env.reset(s, &base.reset_options).map_err(call)?;
            let env_goal = env.goal().map_err(call)?;
            let goal = base.goal.project(&env_goal);
            if goal.len() != goal_dim {
                return Err(format!("the goal has {} dims, the model wants {goal_dim}", goal.len()));
            }
            ctx.reset(i, &obs, &goal, base.target_return);
            let pos: Vec<f32> = spec.position_indices.iter().map(|&j| obs[j]).collect();
            let d = distance(&spec, &obs, &env_goal);
            *run = Running { episode: *next, seed: s, active: true, goal: env_goal, path: vec![pos], min_d: d, last_d: d, ..Default::default() };
            *next += 1;
            Ok(())
        };
        for (i, env) in envs.iter_mut().enumerate() {
            start(i, env, &mut ctx, &mut run[i], &mut next)?;
        }
        let mut obs = vec![0.0f32; n * od];
        let mut outcomes = vec![StepOutcome::default(); n];
        while run.iter().any(|r| r.active) {
            if cancel.load(Ordering::Relaxed) {
                return Err(format!("evaluation cancelled after {} of {total} episodes", episodes.len() + results.len()));
            }
            let fields = ctx.fields(&desc.context)?;
            let actions = model.act(&fields, n).map_err(call)?;
            if run.iter().all(|r| r.active) {
                EnvInstance::step_batch(envs, &actions, &mut obs, &mut outcomes).map_err(call)?;
            } else {
                for i in (0..n).filter(|&i| run[i].active) {
                    outcomes[i] = envs[i].step_into(&actions[i * ad..(i + 1) * ad], &mut obs[i * od..(i + 1) * od]).map_err(call)?;
                }
            }
            for i in 0..n {
                if !run[i].active {
                    continue;
                }
                let s = outcomes[i];
                let o = &obs[i * od..(i + 1) * od];
                let r = &mut run[i];
                r.ret += s.reward;
                r.length += 1;
                r.success |= s.reward > 0.0 && spec.success.kind == "goal_distance";
                r.path.push(spec.position_indices.iter().map(|&j| o[j]).collect());
                let d = distance(&spec, o, &r.goal);
                r.last_d = d;
                r.min_d = match (r.min_d, d) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    (a, b) => a.or(b),
                };
                ctx.record_step(i, &actions[i * ad..(i + 1) * ad], s.reward, o);
                if s.terminated || s.truncated || r.length >= spec.max_steps {
                    let success = r.success || (spec.success.kind != "goal_distance" && s.terminated);
                    results.push(Episode {
                        seed_group: group,
                        episode: r.episode,
                        seed: r.seed,
                        success,
                        episode_return: r.ret,
                        length: r.length,
                        score: episode_score(&spec, r.ret, success),
                        final_distance: r.last_d,
                        min_distance: r.min_d,
                        goal: std::mem::take(&mut r.goal),
                        path: std::mem::take(&mut r.path),
                    });
                    let done = (episodes.len() + results.len()) as u64;
                    progress(&Progress { label: label.clone(), done, total, elapsed: started.elapsed(), metrics: vec![], finished: done == total });
                    start(i, &mut envs[i], &mut ctx, &mut run[i], &mut next)?;
                }
            }
        }
        results.sort_by_key(|r| r.episode);
        let scores: Vec<f64> = results.iter().map(|r| r.score).collect();
        let dists: Vec<f64> = results.iter().filter_map(|r| r.final_distance).collect();
        per_seed.push(SeedResult {
            seed,
            mean_score: mean_std(&scores).0,
            success_rate: results.iter().filter(|r| r.success).count() as f64 / results.len().max(1) as f64,
            mean_final_distance: (!dists.is_empty()).then(|| mean_std(&dists).0),
        });
        episodes.extend(results);
    }
    let (mean_score, std_score) = mean_std(&per_seed.iter().map(|s| s.mean_score).collect::<Vec<_>>());
    let (success_rate, success_std) = mean_std(&per_seed.iter().map(|s| s.success_rate).collect::<Vec<_>>());
    let d: Vec<f64> = per_seed.iter().filter_map(|s| s.mean_final_distance).collect();
    let (fd, fds) = if d.len() == per_seed.len() && !d.is_empty() {
        let (m, s) = mean_std(&d);
        (Some(m), Some(s))
    } else {
        (None, None)
    };
    Ok(SeedsReport {
        env_id: spec.id.clone(),
        per_seed,
        mean_score,
        std_score,
        success_rate,
        success_std,
        final_distance: fd,
        final_distance_std: fds,
        episodes,
        wall_s: started.elapsed().as_secs_f64(),
    })
}
