//! The generic demonstrator: what `augur collect`, rhai `collect()` and the workbench use for an
//! env whose plugin offers no demonstrator of its own. It knows the env only through its spec:
//!
//! - **goal-directed** (where the goal is the agent's position, i.e. `position_indices` has the
//!   goal's length, and the first actions move those coordinates, as in point masses and
//!   Sawyer-style reachers): a = clip(8 · (goal − position) + N(0, 0.3²)) per coordinate, the
//!   other action dims N(0, 0.3²); clipped to the action box and to [−1, 1].
//! - **random**: every action dim uniform in the action box where it is bounded, N(0, 0.3²)
//!   clipped to [−1, 1] where it is not.
//!
//! `auto` (the default) picks goal-directed where the spec allows it, random otherwise. Episodes
//! run until the env ends them (its spec's `max_steps` at most).

use super::Demonstrator;
use anyhow::{Result, bail};
use augur_plugin::spec::EnvSpec;
use augur_plugin::{DemonstratorInfo, DemonstratorOffer, EpisodePlan, Observed, Rng};
use serde_json::{Value, json};

/// Proportional gain and noise σ of the goal-directed controller (action units).
const GAIN: f32 = 8.0;
const NOISE: f64 = 0.3;
/// Episodes collected when no amount is given.
const DEFAULT_EPISODES: usize = 100;

pub const VARIANTS: &[&str] = &["auto", "goal-directed", "random"];

/// The generic fallback's offer.
pub fn offer() -> DemonstratorOffer {
    DemonstratorOffer {
        variants: VARIANTS.iter().map(|v| v.to_string()).collect(),
        default_variant: "auto".into(),
        description: "generic fallback (the env offers no demonstrator): a noisy proportional controller toward the goal where the goal is the agent's position, random actions otherwise".into(),
        env_config: json!({}),
    }
}

/// Whether the spec allows the goal-directed controller.
pub fn goal_directed_fits(spec: &EnvSpec) -> bool {
    let p = &spec.position_indices;
    !p.is_empty() && p.len() == spec.goal.dim && spec.action.dim >= p.len()
}

pub struct GenericDemonstrator {
    info: DemonstratorInfo,
    goal_directed: bool,
    position: Vec<usize>,
    low: Vec<f32>,
    high: Vec<f32>,
    goal: Vec<f32>,
    rng: Rng,
}

impl GenericDemonstrator {
    pub fn new(variant: &str, seed: u64, spec: &EnvSpec) -> Result<Self> {
        let fits = goal_directed_fits(spec);
        let goal_directed = match variant {
            "auto" => fits,
            "goal-directed" if fits => true,
            "goal-directed" => bail!(
                "{}: the goal-directed generic demonstrator needs the goal to be the agent's position (position_indices of the goal's length {}, got {:?})",
                spec.id,
                spec.goal.dim,
                spec.position_indices
            ),
            "random" => false,
            other => bail!("unknown variant '{other}' for the generic demonstrator (known: {})", VARIANTS.join(", ")),
        };
        let kind = if goal_directed { "goal-directed" } else { "random" };
        let description = if goal_directed {
            format!(
                "generic fallback, goal-directed: a = clip({GAIN} · (goal − position) + N(0, {NOISE}²)); the env offers no demonstrator"
            )
        } else {
            format!(
                "generic fallback, random: uniform actions in the action box (N(0, {NOISE}²) where unbounded); the env offers no demonstrator"
            )
        };
        let bound = |b: f32, default: f32| if b.is_finite() { b } else { default };
        Ok(Self {
            info: DemonstratorInfo {
                variant: variant.to_string(),
                description,
                kinds: vec![kind.to_string()],
                reset_options: vec![],
                extra_infos: vec![],
                default_episodes: Some(DEFAULT_EPISODES),
                default_obs_noise: 0.0,
                relabel: None,
                continue_after_terminal: false,
                relabel_source: None,
                independent_episodes: false,
            },
            goal_directed,
            position: spec.position_indices.clone(),
            low: (0..spec.action.dim).map(|i| bound(spec.action.low(i), f32::NEG_INFINITY)).collect(),
            high: (0..spec.action.dim).map(|i| bound(spec.action.high(i), f32::INFINITY)).collect(),
            goal: vec![0.0; spec.goal.dim],
            rng: Rng::new(seed),
        })
    }
}

impl Demonstrator for GenericDemonstrator {
    fn info(&self) -> &DemonstratorInfo {
        &self.info
    }
    fn plan(&mut self, _index: usize, _planned: usize) -> Result<EpisodePlan> {
        Ok(EpisodePlan::default())
    }
    fn begin(&mut self, _obs: &[f32], goal: &[f32], _info: &Value) -> Result<()> {
        self.goal = goal.to_vec();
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
        for (i, a) in action.iter_mut().enumerate() {
            let (lo, hi) = (self.low[i], self.high[i]);
            *a = if self.goal_directed {
                let u = match self.position.get(i) {
                    Some(&p) => GAIN * (self.goal[i] - obs[p]),
                    None => 0.0,
                };
                (u + (NOISE * self.rng.normal()) as f32).clamp(lo.max(-1.0), hi.min(1.0))
            } else if lo.is_finite() && hi.is_finite() {
                self.rng.uniform(lo as f64, hi as f64) as f32
            } else {
                ((NOISE * self.rng.normal()) as f32).clamp(lo.max(-1.0), hi.min(1.0))
            };
        }
        Ok(())
    }
    fn observe(&mut self, _next_obs: &[f32], _ended: bool) -> Result<Observed> {
        Ok(Observed::default())
    }
    fn end_episode(&mut self) -> Result<Option<bool>> {
        Ok(None)
    }
}
