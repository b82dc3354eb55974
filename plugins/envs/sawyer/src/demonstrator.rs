//! The Sawyer demonstrator (ABI 1.1, for `augur collect sawyer-reach-v0`): the paper's Sawyer
//! protocol (paper §V and Fig. 7), in the style of AntMaze-large "play" data.
//!
//! - **play** episodes (110 of 120): from a hand-picked start to a different hand-picked goal,
//!   both drawn from [`LANDMARKS`] (pairs uniform over all ordered pairs of distinct landmarks),
//!   each with Gaussian noise N(0, [`START_NOISE`]²) / N(0, [`GOAL_NOISE`]²) per axis, kept
//!   [`EDGE`] inside the env's workspace box. The landmarks sit around the workspace and none
//!   lies in the evaluation goal region or near the robot's initial position, so play data
//!   alone never shows the evaluation task (collection goals differ from evaluation goals).
//! - **completed** episodes (10 of 120): from the robot's initial position (a reset without
//!   `start`, exactly as evaluation starts) to the task goal: a point drawn uniformly from the
//!   evaluation region (reach-v3's goal_low–goal_high, which is how the env samples its
//!   evaluation goals).
//! - **policy**: proportional in end-effector space, a = clip(K · (goal − ee) / 0.05) with
//!   K = [`GAIN`] (0.05 m is the env's action scale), plus N(0, [`ACTION_NOISE`]²) per axis,
//!   clipped to [−1, 1]. It reads only the observation (ee = obs[0..3]) and the env's goal.
//! - every episode runs the env's full 20 steps (the env never terminates early).
//!
//! Variants: `paper` (the 110 : 10 mix; with N episodes, round(N/12) completed ones at the
//! end), `play` (play only), `completed` (completed only).

use crate::{ACTION_SCALE, GOAL_HIGH, GOAL_LOW, WORKSPACE_HIGH, WORKSPACE_LOW};
use augur_plugin::serde_json::{Value, json};
use augur_plugin::{
    Demonstrator, DemonstratorConfig, DemonstratorInfo, DemonstratorOffer, DemonstratorRegistration, EpisodePlan,
    Error, Result, Rng,
};

pub const VARIANTS: &[&str] = &["paper", "play", "completed"];
/// Episode kinds (`infos/episode_kind`).
pub const KINDS: &[&str] = &["play", "completed"];
pub const PLAY: usize = 0;
pub const COMPLETED: usize = 1;

/// The paper's dataset: 110 play + 10 completed trajectories.
pub const PLAY_EPISODES: usize = 110;
pub const COMPLETED_EPISODES: usize = 10;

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

/// The registration the env's `EnvRegistration` offers.
pub static REGISTRATION: DemonstratorRegistration = DemonstratorRegistration { offer, create };

fn offer(_env_id: &str) -> DemonstratorOffer {
    DemonstratorOffer {
        variants: VARIANTS.iter().map(|v| v.to_string()).collect(),
        default_variant: "paper".into(),
        description:
            "scripted proportional reacher: 110 play + 10 completed trajectories of 20 steps (the paper's protocol)"
                .into(),
        env_config: json!({}),
    }
}

fn create(_env_id: &str, config: &DemonstratorConfig) -> Result<Box<dyn Demonstrator>> {
    let variant = VARIANTS
        .iter()
        .copied()
        .find(|v| *v == config.variant)
        .ok_or_else(|| Error::invalid(format!("unknown variant '{}'", config.variant)))?;
    Ok(Box::new(SawyerDemonstrator { variant, goal: [0.0; 3], rng: Rng::new(config.seed) }))
}

pub struct SawyerDemonstrator {
    variant: &'static str,
    goal: [f64; 3],
    rng: Rng,
}

impl Demonstrator for SawyerDemonstrator {
    fn info(&self) -> DemonstratorInfo {
        DemonstratorInfo {
            variant: self.variant.into(),
            description: format!(
                "scripted proportional reacher (gain {GAIN}, action noise σ {ACTION_NOISE}); play: landmark → landmark (noise σ {START_NOISE} m / {GOAL_NOISE} m), completed: initial position → evaluation region"
            ),
            kinds: KINDS.iter().map(|k| k.to_string()).collect(),
            reset_options: vec![("start".into(), 3), ("goal".into(), 3)],
            extra_infos: vec![],
            default_episodes: Some(PLAY_EPISODES + COMPLETED_EPISODES),
            default_obs_noise: 0.0,
            relabel: None,
            continue_after_terminal: false,
            relabel_source: None,
            independent_episodes: false,
        }
    }

    fn plan(&mut self, index: usize, planned: usize) -> Result<EpisodePlan> {
        let kind = kind_of(self.variant, index, planned);
        let rng = &mut self.rng;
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

    fn begin(&mut self, _obs: &[f32], goal: &[f32], _info: &Value) -> Result<()> {
        self.goal = [goal[0] as f64, goal[1] as f64, goal[2] as f64];
        Ok(())
    }

    fn act(
        &mut self,
        obs: &[f32],
        _clean: &[f32],
        _step: usize,
        action: &mut [f32],
        _extras: &mut [f32],
    ) -> Result<()> {
        for k in 0..3 {
            let p = GAIN * (self.goal[k] - obs[k] as f64) / ACTION_SCALE;
            action[k] = (p.clamp(-1.0, 1.0) + ACTION_NOISE * self.rng.normal()).clamp(-1.0, 1.0) as f32;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_ratio_and_play_plans_between_distinct_landmarks() {
        assert_eq!(completed_count(120), 10);
        assert_eq!(completed_count(1), 0);
        assert_eq!(kind_of("paper", 119, 120), COMPLETED);
        assert_eq!(kind_of("paper", 109, 120), PLAY);
        let mut d = SawyerDemonstrator { variant: "play", goal: [0.0; 3], rng: Rng::new(3) };
        for i in 0..50 {
            let plan = d.plan(i, 50).unwrap();
            let near = |p: &[f64]| {
                (0..LANDMARKS.len())
                    .map(|k| (k, (0..3).map(|a| (p[a] - LANDMARKS[k][a]).powi(2)).sum::<f64>().sqrt()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap()
            };
            let (s, ds) = near(&plan.options[0].1);
            let (g, dg) = near(&plan.options[1].1);
            assert!(ds < 0.1 && dg < 0.1 && s != g, "episode {i}: {plan:?}");
        }
    }
}
