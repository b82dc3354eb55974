//! The `sawyer-reach-v0` collector: the paper's Sawyer protocol (paper §V and Fig. 7), in the
//! style of AntMaze-large "play" data.
//!
//! - **play** episodes (110 of 120): from a hand-picked start to a different hand-picked goal,
//!   both drawn from [`LANDMARKS`] (pairs uniform over all ordered pairs of distinct landmarks),
//!   each with Gaussian noise N(0, [`START_NOISE`]²) / N(0, [`GOAL_NOISE`]²) per axis, kept
//!   [`EDGE`] inside the env's workspace box. The landmarks sit around the workspace and none
//!   lies in the evaluation goal region or near the robot's initial position, so play data
//!   alone never shows the evaluation task (collection goals differ from evaluation goals).
//! - **completed** episodes (10 of 120): from the robot's initial position (a reset without
//!   `start`, exactly as evaluation starts) to the task goal: a point drawn uniformly from the
//!   evaluation region (reach-v3's goal_low–goal_high, the region centre plus uniform noise over
//!   its extent, which is how the env samples its evaluation goals).
//! - **policy**: proportional in end-effector space, a = clip(K · (goal − ee) / 0.05) with
//!   K = [`GAIN`] (0.05 m is the env's action scale), plus N(0, [`ACTION_NOISE`]²) per axis,
//!   clipped to [−1, 1]. It reads only the observation (ee = obs[0..3]) and the env's goal.
//! - every episode runs the env's full 20 steps (the env never terminates early).
//!
//! Variants: `paper` (the 110 : 10 mix; with N episodes, round(N/12) completed ones at the
//! end), `play` (play only), `completed` (completed only).

use super::{Collector, EpisodeContext, EpisodePlan};
use crate::plugin_host::EnvInstance;
use anyhow::{Result, anyhow, bail};
use augur_plugin::Rng;
use serde_json::Value;

pub const ENV_ID: &str = "sawyer-reach-v0";
pub const VARIANTS: &[&str] = &["paper", "play", "completed"];
/// Episode kinds (`infos/episode_kind`).
pub const KINDS: &[&str] = &["play", "completed"];
pub const PLAY: usize = 0;
pub const COMPLETED: usize = 1;

/// The paper's dataset: 110 play + 10 completed trajectories.
pub const PLAY_EPISODES: usize = 110;
pub const COMPLETED_EPISODES: usize = 10;

/// The env's workspace box (plugins/envs/sawyer: WORKSPACE_LOW/HIGH): starts and goals must lie
/// in it.
pub const WORKSPACE_LOW: [f64; 3] = [-0.2, 0.45, 0.04];
pub const WORKSPACE_HIGH: [f64; 3] = [0.2, 0.9, 0.35];
/// The evaluation goal region (metaworld reach-v3 goal_low / goal_high).
pub const GOAL_LOW: [f64; 3] = [-0.1, 0.8, 0.05];
pub const GOAL_HIGH: [f64; 3] = [0.1, 0.9, 0.3];
/// The env's action scale (m of mocap motion per unit action).
pub const ACTION_SCALE: f64 = 0.05;

/// Hand-picked start and goal points (x, y, z in metres, the env's world frame): the corners
/// and edges of the workspace around the initial end-effector position (≈ (0, 0.6, 0.15)),
/// low and high, near and far, the far ones flanking the evaluation region (x ±0.14, outside
/// its ±0.1).
pub const LANDMARKS: [[f64; 3]; 10] = [
    [-0.15, 0.50, 0.08], // near left, low
    [0.15, 0.50, 0.08],  // near right, low
    [-0.15, 0.55, 0.28], // near left, high
    [0.15, 0.55, 0.28],  // near right, high
    [-0.15, 0.72, 0.15], // middle left
    [0.15, 0.72, 0.15],  // middle right
    [0.00, 0.72, 0.30],  // middle, high
    [0.00, 0.70, 0.06],  // middle, low
    [-0.14, 0.86, 0.10], // far left, low (beside the evaluation region)
    [0.14, 0.86, 0.24],  // far right, high (beside the evaluation region)
];

/// σ (m) of the noise on play starts, and on play goals.
pub const START_NOISE: f64 = 0.02;
pub const GOAL_NOISE: f64 = 0.02;
/// Noisy points are kept this far inside the workspace box.
pub const EDGE: f64 = 0.005;
/// Proportional gain and action noise σ (action units; 0.2 = 1 cm of mocap motion).
pub const GAIN: f64 = 1.0;
pub const ACTION_NOISE: f64 = 0.2;

/// Number of completed episodes of a `paper` collection of `n` episodes (10 of 120).
pub fn completed_count(n: usize) -> usize {
    ((n * COMPLETED_EPISODES) as f64 / (PLAY_EPISODES + COMPLETED_EPISODES) as f64).round() as usize
}

/// The kind of episode `index` of `planned` in variant `variant`: completed episodes come last.
pub fn kind_of(variant: &str, index: usize, planned: usize) -> usize {
    match variant {
        "play" => PLAY,
        "completed" => COMPLETED,
        _ => {
            if index >= planned.saturating_sub(completed_count(planned)) {
                COMPLETED
            } else {
                PLAY
            }
        }
    }
}

fn noisy_point(p: [f64; 3], sigma: f64, rng: &mut Rng) -> [f64; 3] {
    [0, 1, 2].map(|k| (p[k] + sigma * rng.normal()).clamp(WORKSPACE_LOW[k] + EDGE, WORKSPACE_HIGH[k] - EDGE))
}

/// Checks that the env's spec still has the workspace, goal region and action scale these
/// constants copy (its `extra` facts), so the landmarks stay valid.
pub fn check_spec(spec: &augur_plugin::spec::EnvSpec) -> Result<()> {
    let x = &spec.extra;
    let arr = |v: &Value| -> Option<Vec<f64>> { v.as_array()?.iter().map(Value::as_f64).collect() };
    let facts = [
        ("workspace.low", arr(&x["workspace"]["low"]), WORKSPACE_LOW.to_vec()),
        ("workspace.high", arr(&x["workspace"]["high"]), WORKSPACE_HIGH.to_vec()),
        ("goal_region.low", arr(&x["goal_region"]["low"]), GOAL_LOW.to_vec()),
        ("goal_region.high", arr(&x["goal_region"]["high"]), GOAL_HIGH.to_vec()),
        ("action_scale", x["action_scale"].as_f64().map(|v| vec![v]), vec![ACTION_SCALE]),
    ];
    for (name, have, want) in facts {
        if have.as_deref() != Some(want.as_slice()) {
            bail!(
                "the {} spec's {name} is {have:?}, but the collector was written for {want:?} (update src/collect/sawyer.rs)",
                spec.id
            );
        }
    }
    if spec.observation.dim != 6 || spec.action.dim != 3 || spec.goal.dim != 3 {
        bail!(
            "the {} spec has obs/action/goal dims {}/{}/{}, the collector expects 6/3/3",
            spec.id,
            spec.observation.dim,
            spec.action.dim,
            spec.goal.dim
        );
    }
    Ok(())
}

pub struct SawyerCollector {
    variant: &'static str,
    goal: [f64; 3],
    checked: bool,
}

pub fn create(env_id: &str, variant: &str) -> Result<Box<dyn Collector>> {
    if env_id != ENV_ID {
        bail!("no collector for '{env_id}' (the Sawyer collector drives {ENV_ID})");
    }
    let variant = VARIANTS
        .iter()
        .copied()
        .find(|v| *v == variant)
        .ok_or_else(|| anyhow!("unknown variant '{variant}' for {ENV_ID} (known: {})", VARIANTS.join(", ")))?;
    Ok(Box::new(SawyerCollector { variant, goal: [0.0; 3], checked: false }))
}

impl Collector for SawyerCollector {
    fn env_id(&self) -> &str {
        ENV_ID
    }
    fn variant(&self) -> &str {
        self.variant
    }
    fn describe(&self) -> String {
        format!(
            "scripted proportional reacher (gain {GAIN}, action noise σ {ACTION_NOISE}); play: landmark → landmark (noise σ {START_NOISE} m / {GOAL_NOISE} m), completed: initial position → evaluation region"
        )
    }
    fn kinds(&self) -> &'static [&'static str] {
        KINDS
    }
    fn reset_options(&self) -> &'static [(&'static str, usize)] {
        &[("start", 3), ("goal", 3)]
    }
    fn default_episodes(&self) -> Option<usize> {
        Some(PLAY_EPISODES + COMPLETED_EPISODES)
    }

    fn plan(&mut self, ctx: &EpisodeContext, rng: &mut Rng) -> Result<EpisodePlan> {
        if !self.checked {
            check_spec(ctx.spec)?;
            self.checked = true;
        }
        let kind = kind_of(self.variant, ctx.index, ctx.planned);
        let options = if kind == PLAY {
            let n = LANDMARKS.len() as u64;
            let s = rng.below(n) as usize;
            let g = {
                let j = rng.below(n - 1) as usize;
                if j >= s { j + 1 } else { j }
            };
            let start = noisy_point(LANDMARKS[s], START_NOISE, rng);
            let goal = noisy_point(LANDMARKS[g], GOAL_NOISE, rng);
            vec![("start".to_string(), start.to_vec()), ("goal".to_string(), goal.to_vec())]
        } else {
            let goal: Vec<f64> = (0..3).map(|k| rng.uniform(GOAL_LOW[k], GOAL_HIGH[k])).collect();
            vec![("goal".to_string(), goal)]
        };
        Ok(EpisodePlan { kind, options })
    }

    fn begin(&mut self, env: &mut EnvInstance, _obs: &[f32], _info: &Value) -> Result<()> {
        let g = env.goal().map_err(|e| anyhow!("{e}"))?;
        if g.len() != 3 {
            bail!("the Sawyer env's goal has {} values, expected 3", g.len());
        }
        self.goal = [g[0] as f64, g[1] as f64, g[2] as f64];
        Ok(())
    }

    fn act(
        &mut self,
        _env: &mut EnvInstance,
        obs: &[f32],
        _step: usize,
        rng: &mut Rng,
        action: &mut [f32],
    ) -> Result<()> {
        if obs.len() < 3 || action.len() != 3 {
            bail!(
                "the Sawyer collector needs a ≥3-D observation and a 3-D action (got {} and {})",
                obs.len(),
                action.len()
            );
        }
        for k in 0..3 {
            let p = GAIN * (self.goal[k] - obs[k] as f64) / ACTION_SCALE;
            action[k] = (p.clamp(-1.0, 1.0) + ACTION_NOISE * rng.normal()).clamp(-1.0, 1.0) as f32;
        }
        Ok(())
    }
}
