//! The AntMaze demonstrator offered through the ABI (1.1, for `augur collect antmaze-*`):
//! D4RL-style AntMaze data (D4RL, arXiv:2004.07219, §5 AntMaze) from the scripted demonstrator
//! of [`crate::collector`] (BFS waypoints over a steered trot, N(0, 0.2²) action noise). It
//! follows D4RL's collection protocol (its `generate_ant_maze_datasets.py` and the v2
//! relabelling):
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
//!   episode's 1000th step (`continue_after_terminal`). The `*-retarget` variants
//!   (`fixed-retarget`, `play-retarget`, `diverse-retarget`) instead draw a new target (in
//!   another cell) each time the torso comes within 0.5 m; `infos/goal` holds the target in
//!   force at each row.
//! - **Rewards relabelled** against the evaluation goal, as in D4RL's v2 files: `rewards` =
//!   `terminals` = 1[‖next_xy − g_eval‖ ≤ 0.5] with g_eval the mean evaluation target (the goal
//!   cell's centre + (0.75, 0.75), the mean of the env's target draw); the env's reward for the
//!   commanded target is kept in `infos/env_reward` / `infos/env_terminal`. `terminals` are
//!   *not* episode ends: `timeouts` = 1 marks the last (1000th) step of every episode.
//! - **`infos/qpos` (15) and `infos/qvel` (14)**, as D4RL records them (the observation is
//!   exactly `qpos ++ qvel`).
//! - **Determinism**: all randomness of episode i (its plan, offsets, waypoint noise, action
//!   noise, retargets) comes from its own stream, `Rng::for_episode(seed, i)`, the env's reset
//!   noise from the episode seed; so the episodes are independent (`independent_episodes`) and
//!   the suite collects each dataset's halves on both cores (`--first-episode`), writing the
//!   file one process would. The legacy `*-committed`, `*-exact-cells` and `*-clock` variants
//!   keep the earlier single collection-wide stream, so they still reproduce their files. No
//!   observation noise by default, so the files pass `augur dataset verify`.

use crate::collector::{
    Demonstrator as Walker, DemonstratorConfig as WalkerConfig, EPISODE_STEPS, GaitParams, PhaseSource, Retarget,
    Variant, WaypointRule,
};
use crate::{GOAL_THRESHOLD, builtin_maze};
use augur_plugin::serde_json::{Value, json};
use augur_plugin::{
    Demonstrator, DemonstratorConfig, DemonstratorInfo, DemonstratorOffer, DemonstratorRegistration, EpisodePlan,
    Error, Observed, RelabelRule, Result, Rng,
};

/// The variants (`--variant`); the default comes from the env id ([`Variant::for_env_id`]).
pub const VARIANTS: &[&str] = &[
    "fixed",
    "play",
    "diverse",
    "fixed-retarget",
    "play-retarget",
    "diverse-retarget",
    "fixed-committed",
    "play-committed",
    "diverse-committed",
    "fixed-retarget-committed",
    "play-retarget-committed",
    "diverse-retarget-committed",
    "fixed-exact-cells",
    "play-exact-cells",
    "diverse-exact-cells",
    "fixed-retarget-exact-cells",
    "play-retarget-exact-cells",
    "diverse-retarget-exact-cells",
    "fixed-clock",
    "play-clock",
    "diverse-clock",
    "fixed-retarget-clock",
    "play-retarget-clock",
    "diverse-retarget-clock",
    "fixed-wall-safe",
    "play-wall-safe",
    "diverse-wall-safe",
    "fixed-retarget-wall-safe",
    "play-retarget-wall-safe",
    "diverse-retarget-wall-safe",
];
/// Episode kinds (`infos/episode_kind`): the start/goal scheme of the episode.
pub const KINDS: &[&str] = &["fixed", "play", "diverse"];
/// The suffix of the variants that draw a new target after each reach.
const RETARGET_SUFFIX: &str = "-retarget";
/// The suffix of the variants with the committed waypoints of augur's earlier collector.
const COMMITTED_SUFFIX: &str = "-committed";
/// The suffix of the variants whose planner finds the torso's cell by the exact inverse of the
/// cell centres (augur's earlier default) instead of D4RL's half-cell-shifted lookup.
const EXACT_CELLS_SUFFIX: &str = "-exact-cells";
/// The suffix of the variants whose gait keeps its phase on an internal clock (augur's earlier
/// gait; the `*-committed` and `*-exact-cells` variants use it too, so they reproduce the
/// earlier files) instead of reading it from the observed legs.
const CLOCK_SUFFIX: &str = "-clock";
/// The suffix of the variants whose planner uses the torso's own cell where D4RL's shifted
/// lookup puts it in a wall cell (`WaypointRule::D4rlWallSafe`); the gait as the default's.
const WALL_SAFE_SUFFIX: &str = "-wall-safe";

/// The registration every AntMaze `EnvRegistration` offers.
pub static REGISTRATION: DemonstratorRegistration = DemonstratorRegistration { offer, create };

fn offer(env_id: &str) -> DemonstratorOffer {
    DemonstratorOffer {
        variants: VARIANTS.iter().map(|v| v.to_string()).collect(),
        default_variant: Variant::for_env_id(env_id).name().into(),
        description: "BFS waypoint planner over a steered trot: D4RL's protocol, 1000-step episodes with one target each (or `*-retarget`), rewards relabelled against the evaluation goal".into(),
        env_config: json!({ "max_steps": EPISODE_STEPS }),
    }
}

fn create(env_id: &str, config: &DemonstratorConfig) -> Result<Box<dyn Demonstrator>> {
    let maze = builtin_maze(env_id)?;
    let name = VARIANTS
        .iter()
        .copied()
        .find(|v| *v == config.variant)
        .ok_or_else(|| Error::invalid(format!("unknown variant '{}'", config.variant)))?;
    let want = json!(maze.to_strings());
    if config.spec.extra["maze"] != want {
        return Err(Error::invalid(format!(
            "the {env_id} env's maze {} is not the built-in one the demonstrator plans in ({want}); collect with the env's default maze",
            config.spec.extra["maze"]
        )));
    }
    let committed = name.ends_with(COMMITTED_SUFFIX);
    let exact_cells = name.ends_with(EXACT_CELLS_SUFFIX);
    let wall_safe = name.ends_with(WALL_SAFE_SUFFIX);
    // The earlier collectors' variants: the clock gait and one collection-wide stream.
    let legacy = committed || exact_cells || name.ends_with(CLOCK_SUFFIX);
    let base = [COMMITTED_SUFFIX, EXACT_CELLS_SUFFIX, CLOCK_SUFFIX, WALL_SAFE_SUFFIX]
        .iter()
        .fold(name, |n, suffix| n.trim_end_matches(suffix));
    let retarget = base.ends_with(RETARGET_SUFFIX);
    let variant = Variant::parse(base.trim_end_matches(RETARGET_SUFFIX)).expect("every name in VARIANTS parses");
    let walker_config = WalkerConfig {
        retarget: if retarget { Retarget::AfterReach } else { Retarget::Never },
        waypoint_rule: if committed {
            WaypointRule::Committed
        } else if exact_cells {
            WaypointRule::ExactCells
        } else if wall_safe {
            WaypointRule::D4rlWallSafe
        } else {
            WaypointRule::D4rl
        },
        gait: if legacy {
            GaitParams { phase: PhaseSource::Clock, ..GaitParams::default() }
        } else {
            GaitParams::default()
        },
        ..WalkerConfig::default()
    };
    Ok(Box::new(AntMazeDemonstrator {
        name,
        variant,
        retarget,
        walker: Walker::with_config(&maze, variant, walker_config),
        seed: config.seed,
        streams: if legacy { Streams::Collection } else { Streams::PerEpisode },
        rng: Rng::new(config.seed),
        pending: None,
    }))
}

/// Where the demonstrator's random draws come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Streams {
    /// One stream for the whole collection (the legacy variants, as their files were made).
    Collection,
    /// Episode i's own stream, `Rng::for_episode(seed, i)`.
    PerEpisode,
}

pub struct AntMazeDemonstrator {
    /// The `--variant` name (one of [`VARIANTS`]).
    name: &'static str,
    variant: Variant,
    retarget: bool,
    walker: Walker,
    seed: u64,
    streams: Streams,
    rng: Rng,
    /// The goal read at `begin`; the walker starts on the first `act` (as the host's first
    /// framework did, so the random stream is the same).
    pending: Option<[f64; 2]>,
}

impl Demonstrator for AntMazeDemonstrator {
    fn info(&self) -> DemonstratorInfo {
        let c = self.walker.config();
        let maze = self.walker.maze();
        let relabel = maze.goal_cells().first().map(|&(r, c)| {
            let [x, y] = maze.cell_to_xy(r, c);
            RelabelRule {
                dims: vec![0, 1],
                goal: vec![(x + 0.75) as f32, (y + 0.75) as f32],
                radius: GOAL_THRESHOLD,
                goal_is: format!("the mean evaluation target: goal cell ({r}, {c})'s centre + (0.75, 0.75)"),
            }
        });
        DemonstratorInfo {
            variant: self.name.into(),
            description: format!(
                "BFS waypoint planner ({}, waypoint noise U(0, {} m)) over a steered trot with PD joint control ({}), action noise N(0, {}²); {} starts/goals; {EPISODE_STEPS}-step episodes, {}; rewards relabelled against the evaluation goal",
                match c.waypoint_rule {
                    WaypointRule::D4rl => "D4RL's per-step waypoints from its half-cell-shifted cells",
                    WaypointRule::D4rlWallSafe =>
                        "D4RL's per-step waypoints from its half-cell-shifted cells, the torso's own cell where the shift lands in a wall",
                    WaypointRule::ExactCells => "per-step waypoints from the exact cells",
                    WaypointRule::Committed => "committed waypoints",
                },
                c.waypoint_noise,
                match c.gait.phase {
                    PhaseSource::Feedback { .. } => "gait phase read from the observed ankles",
                    PhaseSource::Clock => "gait phase from an internal clock",
                },
                c.action_noise,
                self.variant.name(),
                if self.retarget { "a new target after each reach" } else { "one target per episode (D4RL)" }
            ),
            kinds: KINDS.iter().map(|k| k.to_string()).collect(),
            reset_options: vec![("start_cell".into(), 2), ("start_offset".into(), 2), ("goal".into(), 2)],
            extra_infos: vec![("qpos".into(), 15), ("qvel".into(), 14)],
            // D4RL's size: 1000 episodes × 1000 steps = 1M transitions.
            default_episodes: Some(1000),
            default_obs_noise: 0.0,
            relabel,
            continue_after_terminal: true,
            relabel_source: None,
            independent_episodes: self.streams == Streams::PerEpisode,
        }
    }

    fn plan(&mut self, index: usize, _planned: usize) -> Result<EpisodePlan> {
        if self.streams == Streams::PerEpisode {
            self.rng = Rng::for_episode(self.seed, index);
        }
        let plan = self.walker.plan_episode(&mut self.rng);
        let options = plan.option_pairs().into_iter().map(|(k, v)| (k.to_string(), v)).collect();
        let kind = KINDS.iter().position(|n| *n == self.variant.name()).unwrap_or(0);
        Ok(EpisodePlan { kind, options })
    }

    fn begin(&mut self, _obs: &[f32], goal: &[f32], _info: &Value) -> Result<()> {
        self.pending = Some([goal[0] as f64, goal[1] as f64]);
        Ok(())
    }

    fn act(&mut self, obs: &[f32], clean: &[f32], _step: usize, action: &mut [f32], extras: &mut [f32]) -> Result<()> {
        if let Some(goal) = self.pending.take() {
            self.walker.begin_episode(obs, goal, &mut self.rng);
        }
        action.copy_from_slice(&self.walker.action(obs, &mut self.rng));
        // qpos ++ qvel: the observation is exactly that (the env's spec says so).
        extras.copy_from_slice(&clean[..29]);
        Ok(())
    }

    fn observe(&mut self, next_obs: &[f32], ended: bool) -> Result<Observed> {
        if ended {
            return Ok(Observed::default());
        }
        let new_goal = self.walker.after_step(next_obs, &mut self.rng).map(|g| {
            // The env stores f32: plan toward exactly the goal it will report.
            let g32 = [g[0] as f32, g[1] as f32];
            self.walker.set_goal([g32[0] as f64, g32[1] as f64]);
            g32.to_vec()
        });
        Ok(Observed { new_goal, episode_over: false })
    }
}
