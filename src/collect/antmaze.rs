//! The `antmaze-*` collector: D4RL-style AntMaze data (D4RL, arXiv:2004.07219, §5 AntMaze) from the scripted
//! demonstrator of plugins/envs/antmaze/src/collector.rs (BFS waypoints over a steered trot,
//! N(0, 0.2²) action noise), in the env plugin through the ABI. It follows D4RL's collection
//! protocol (its `generate_ant_maze_datasets.py` and the v2 relabelling):
//!
//! - **Episodes**: 1000 env steps each on every maze (the env is created with
//!   `{"max_steps": 1000}`, D4RL's collection length; umaze's evaluation limit of 700 is not
//!   used for collection). 1000 episodes = D4RL's 1M transitions.
//! - **Start and goal** per variant ([`Variant`]): `fixed` (the default for `antmaze-umaze-v2`):
//!   the `R` cell to a target in the maze's goal cell; `play` (`*-play-v2`): a random start
//!   cell (any free cell but the evaluation goal cells) plus a U(0, 1)² offset from its centre
//!   (D4RL's `non_zero_reset`) to one of D4RL's hand-picked collection cells; `diverse`
//!   (`*-diverse-v2`, `antmaze-umaze-diverse-v2`): such a start to a random free cell. They are
//!   passed as the reset options `start_cell` = [row, col], `start_offset` = [dx, dy] and
//!   `goal` = [x, y] (the target, drawn like the env's own `set_target`), recorded in
//!   `infos/reset_*`.
//! - **One target per episode**, as D4RL: once reached, the ant stays near it until the
//!   episode's 1000th step ([`Collector::continue_after_terminal`]). The `*-retarget` variants
//!   (`fixed-retarget`, `play-retarget`, `diverse-retarget`) instead draw a new target (in
//!   another cell) each time the torso comes within 0.5 m, and `set_goal` the env; `infos/goal`
//!   holds the target in force at each row.
//! - **Rewards relabelled** against the evaluation goal, as in D4RL's v2 files: `rewards` =
//!   `terminals` = 1[‖next_xy − g_eval‖ ≤ 0.5] with g_eval the mean evaluation target (the goal
//!   cell's centre + (0.75, 0.75), the mean of the env's target draw); the env's reward for the
//!   commanded target is kept in `infos/env_reward` / `infos/env_terminal`. `terminals` are
//!   *not* episode ends: `timeouts` = 1 marks the last (1000th) step of every episode (and the
//!   cut with `--steps`), and the loader's AntMaze preset splits episodes on timeouts only.
//! - **`infos/qpos` (15) and `infos/qvel` (14)**, as D4RL records them (the observation is
//!   exactly `qpos ++ qvel`).
//! - **Determinism**: all randomness (plans, offsets, waypoint noise, action noise, retargets)
//!   comes from the framework's `Rng`, the env's reset noise from the episode seed; no
//!   observation noise by default, so the files pass `augur dataset verify`.

use super::{Collector, EpisodeContext, EpisodePlan, RelabelRule};
use crate::plugin_host::EnvInstance;
use anyhow::{Result, anyhow, bail};
use augur_env_antmaze::collector::{Demonstrator, DemonstratorConfig, EPISODE_STEPS, Retarget, Variant};
use augur_env_antmaze::maze::Maze;
use augur_plugin::Rng;
use serde_json::{Value, json};

/// The variants (`--variant`); the default comes from the env id ([`default_variant`]).
pub const VARIANTS: &[&str] = &["fixed", "play", "diverse", "fixed-retarget", "play-retarget", "diverse-retarget"];
/// Episode kinds (`infos/episode_kind`): the start/goal scheme of the episode.
pub const KINDS: &[&str] = &["fixed", "play", "diverse"];
/// The suffix of the variants that draw a new target after each reach.
const RETARGET_SUFFIX: &str = "-retarget";

/// `diverse` in the id → diverse, `play` → play, otherwise fixed (`antmaze-umaze-v2`).
pub fn default_variant(env_id: &str) -> &'static str {
    Variant::for_env_id(env_id).name()
}

fn kind_index(v: Variant) -> usize {
    KINDS.iter().position(|n| *n == v.name()).unwrap_or(0)
}

pub struct AntMazeCollector {
    env_id: String,
    /// The `--variant` name (one of [`VARIANTS`]).
    name: &'static str,
    variant: Variant,
    retarget: bool,
    demo: Demonstrator,
    /// The goal read back from the env after the reset; the demonstrator starts on the first
    /// `act` (which has the random stream).
    pending: Option<[f64; 2]>,
    checked: bool,
}

pub fn create(env_id: &str, variant: &str) -> Result<Box<dyn Collector>> {
    let maze: Maze =
        augur_env_antmaze::builtin_maze(env_id).map_err(|e| anyhow!("no AntMaze collector for '{env_id}': {e}"))?;
    let name = VARIANTS
        .iter()
        .copied()
        .find(|v| *v == variant)
        .ok_or_else(|| anyhow!("unknown variant '{variant}' for {env_id} (known: {})", VARIANTS.join(", ")))?;
    let retarget = name.ends_with(RETARGET_SUFFIX);
    let variant = Variant::parse(name.trim_end_matches(RETARGET_SUFFIX)).expect("every name in VARIANTS parses");
    let config = DemonstratorConfig {
        retarget: if retarget { Retarget::AfterReach } else { Retarget::Never },
        ..DemonstratorConfig::default()
    };
    Ok(Box::new(AntMazeCollector {
        env_id: env_id.to_string(),
        name,
        variant,
        retarget,
        demo: Demonstrator::with_config(&maze, variant, config),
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
        self.name
    }
    fn describe(&self) -> String {
        let c = self.demo.config();
        format!(
            "BFS waypoint planner (waypoint noise U(0, {} m)) over a steered trot with PD joint control, action noise N(0, {}²); {} starts/goals; {EPISODE_STEPS}-step episodes, {}; rewards relabelled against the evaluation goal",
            c.waypoint_noise,
            c.action_noise,
            self.variant.name(),
            if self.retarget { "a new target after each reach" } else { "one target per episode (D4RL)" }
        )
    }
    fn kinds(&self) -> &'static [&'static str] {
        KINDS
    }
    fn reset_options(&self) -> &'static [(&'static str, usize)] {
        &[("start_cell", 2), ("start_offset", 2), ("goal", 2)]
    }
    fn extra_infos(&self) -> &'static [(&'static str, usize)] {
        &[("qpos", 15), ("qvel", 14)]
    }
    fn record(&mut self, _env: &mut EnvInstance, obs: &[f32], out: &mut [Vec<f32>]) -> Result<()> {
        // The observation is qpos[0..15] ++ qvel[0..14] (the env's spec says so).
        out[0].copy_from_slice(&obs[..15]);
        out[1].copy_from_slice(&obs[15..29]);
        Ok(())
    }
    fn relabel(&self) -> Option<RelabelRule> {
        let maze = self.demo.maze();
        let &(r, c) = maze.goal_cells().first()?;
        let [x, y] = maze.cell_to_xy(r, c);
        Some(RelabelRule {
            dims: vec![0, 1],
            goal: vec![(x + 0.75) as f32, (y + 0.75) as f32],
            radius: augur_env_antmaze::GOAL_THRESHOLD,
            goal_is: format!("the mean evaluation target: goal cell ({r}, {c})'s centre + (0.75, 0.75)"),
        })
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
