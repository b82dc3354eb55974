//! The `antmaze-*` collector: D4RL-style AntMaze data (D4RL, arXiv:2004.07219, §5 AntMaze) from the scripted
//! demonstrator of plugins/envs/antmaze/src/collector.rs (BFS waypoints over a steered trot,
//! N(0, 0.2²) action noise), in the env plugin through the ABI.
//!
//! - **Episodes**: 1000 env steps each on every maze (the env is created with
//!   `{"max_steps": 1000}`, D4RL's collection length; umaze's evaluation limit of 700 is not
//!   used for collection). 1000 episodes = D4RL's 1M transitions.
//! - **Start and goal** per variant ([`Variant`]): `fixed` (the default for `antmaze-umaze-v2`):
//!   the `R` cell to a target in the maze's goal cell; `play` (`*-play-v2`): a random free start
//!   cell to one of D4RL's hand-picked collection cells; `diverse` (`*-diverse-v2`,
//!   `antmaze-umaze-diverse-v2`): a random free start cell to a random free cell. They are
//!   passed as the reset options `start_cell` = [row, col] and `goal` = [x, y] (the target,
//!   drawn like the env's own `set_target`), recorded in `infos/reset_start_cell` and
//!   `infos/reset_goal`.
//! - **Retargeting**: when the torso comes within 0.5 m of the target (the env's reach), a new
//!   target is drawn per variant (in another cell) and set on the env with `set_goal`; the
//!   episode goes on to its 1000th step ([`Collector::continue_after_terminal`]). `infos/goal`
//!   holds the target in force at each row, so every reach starts a new goal segment.
//! - **Rewards and flags** (the env's, unchanged): reward 1 and `terminals` = 1 on each step
//!   that reaches the target in force, else 0. As in D4RL's AntMaze files, `terminals` are
//!   *not* episode ends: `timeouts` = 1 marks the last (1000th) step of every episode (and the
//!   cut with `--steps`), and the loader's AntMaze preset splits episodes on timeouts only.
//!   D4RL's own terminals mark proximity to the *evaluation* goal; here they mark reaches of
//!   the collection targets (relabel with `infos/goal` or any other goal as needed).
//! - **Determinism**: all randomness (plans, waypoint noise, action noise, retargets) comes from
//!   the framework's `Rng`, the env's reset noise from the episode seed; no observation noise
//!   by default, so the files pass `augur dataset verify`.

use super::{Collector, EpisodeContext, EpisodePlan};
use crate::plugin_host::EnvInstance;
use anyhow::{Result, anyhow, bail};
use augur_env_antmaze::collector::{Demonstrator, EPISODE_STEPS, Variant};
use augur_env_antmaze::maze::Maze;
use augur_plugin::Rng;
use serde_json::{Value, json};

/// The variants (`--variant`); the default comes from the env id ([`default_variant`]).
pub const VARIANTS: &[&str] = &["fixed", "play", "diverse"];
/// Episode kinds (`infos/episode_kind`): the variant of the episode, indexed as [`VARIANTS`].
pub const KINDS: &[&str] = VARIANTS;

/// `diverse` in the id → diverse, `play` → play, otherwise fixed (`antmaze-umaze-v2`).
pub fn default_variant(env_id: &str) -> &'static str {
    Variant::for_env_id(env_id).name()
}

fn kind_index(v: Variant) -> usize {
    VARIANTS.iter().position(|n| *n == v.name()).unwrap_or(0)
}

pub struct AntMazeCollector {
    env_id: String,
    variant: Variant,
    demo: Demonstrator,
    /// The goal read back from the env after the reset; the demonstrator starts on the first
    /// `act` (which has the random stream).
    pending: Option<[f64; 2]>,
    checked: bool,
}

pub fn create(env_id: &str, variant: &str) -> Result<Box<dyn Collector>> {
    let maze: Maze =
        augur_env_antmaze::builtin_maze(env_id).map_err(|e| anyhow!("no AntMaze collector for '{env_id}': {e}"))?;
    let variant = Variant::parse(variant)
        .ok_or_else(|| anyhow!("unknown variant '{variant}' for {env_id} (known: {})", VARIANTS.join(", ")))?;
    Ok(Box::new(AntMazeCollector {
        env_id: env_id.to_string(),
        variant,
        demo: Demonstrator::new(&maze, variant),
        pending: None,
        checked: false,
    }))
}

impl AntMazeCollector {
    /// The spec must describe the maze the demonstrator plans in, with the dims it drives.
    fn check_spec(&self, spec: &augur_plugin::spec::EnvSpec) -> Result<()> {
        let (od, ad, gd) = (augur_env_antmaze::OBS_DIM, augur_env_antmaze::ACT_DIM, augur_env_antmaze::GOAL_DIM);
        if spec.observation.dim != od || spec.action.dim != ad || spec.goal.dim != gd {
            bail!(
                "the {} spec has obs/action/goal dims {}/{}/{}, the AntMaze collector expects {od}/{ad}/{gd}",
                spec.id,
                spec.observation.dim,
                spec.action.dim,
                spec.goal.dim
            );
        }
        let want = json!(self.demo.maze().to_strings());
        if spec.extra["maze"] != want {
            bail!(
                "the {} env's maze {} is not the built-in one the collector plans in ({want}); collect with the env's default maze",
                spec.id,
                spec.extra["maze"]
            );
        }
        Ok(())
    }
}

impl Collector for AntMazeCollector {
    fn env_id(&self) -> &str {
        &self.env_id
    }
    fn variant(&self) -> &str {
        self.variant.name()
    }
    fn describe(&self) -> String {
        let c = self.demo.config();
        format!(
            "BFS waypoint planner (waypoint noise U(0, {} m)) over a steered trot with PD joint control, action noise N(0, {}²); {} starts/goals; {EPISODE_STEPS}-step episodes, a new target after each reach",
            c.waypoint_noise,
            c.action_noise,
            self.variant.name()
        )
    }
    fn kinds(&self) -> &'static [&'static str] {
        KINDS
    }
    fn reset_options(&self) -> &'static [(&'static str, usize)] {
        &[("start_cell", 2), ("goal", 2)]
    }
    fn env_config(&self) -> Value {
        json!({ "max_steps": EPISODE_STEPS })
    }
    /// D4RL's size: 1000 episodes × 1000 steps = 1M transitions.
    fn default_episodes(&self) -> Option<usize> {
        Some(1000)
    }
    fn continue_after_terminal(&self) -> bool {
        true
    }

    fn plan(&mut self, ctx: &EpisodeContext, rng: &mut Rng) -> Result<EpisodePlan> {
        if !self.checked {
            self.check_spec(ctx.spec)?;
            self.checked = true;
        }
        let plan = self.demo.plan_episode(rng);
        let options = plan.option_pairs().into_iter().map(|(k, v)| (k.to_string(), v)).collect();
        Ok(EpisodePlan { kind: kind_index(self.variant), options })
    }

    fn begin(&mut self, env: &mut EnvInstance, _obs: &[f32], _info: &Value) -> Result<()> {
        let g = env.goal().map_err(|e| anyhow!("{e}"))?;
        if g.len() != 2 {
            bail!("the AntMaze env's goal has {} values, expected 2", g.len());
        }
        self.pending = Some([g[0] as f64, g[1] as f64]);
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
        if obs.len() != augur_env_antmaze::OBS_DIM || action.len() != augur_env_antmaze::ACT_DIM {
            bail!(
                "the AntMaze collector needs a 29-D observation and an 8-D action (got {} and {})",
                obs.len(),
                action.len()
            );
        }
        if let Some(goal) = self.pending.take() {
            self.demo.begin_episode(obs, goal, rng);
        }
        action.copy_from_slice(&self.demo.action(obs, rng));
        Ok(())
    }

    fn after_step(&mut self, _env: &mut EnvInstance, next_obs: &[f32], rng: &mut Rng) -> Result<Option<Vec<f32>>> {
        Ok(self.demo.after_step(next_obs, rng).map(|g| {
            // The env stores f32: plan toward exactly the goal it will report.
            let g32 = [g[0] as f32, g[1] as f32];
            self.demo.set_goal([g32[0] as f64, g32[1] as f64]);
            g32.to_vec()
        }))
    }
}
