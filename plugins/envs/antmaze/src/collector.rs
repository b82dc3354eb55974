//! The AntMaze demonstrator: a scripted data-collection policy in the style of D4RL's AntMaze
//! generator (D4RL's `scripts/generation/generate_ant_maze_datasets.py`), for `augur collect`.
//!
//! # What it does
//!
//! D4RL drove an (unpublished) SAC goal-reaching ant policy with a BFS waypoint planner and
//! added N(0, 0.2²) action noise. This module does the same with a hand-designed low-level
//! controller, so it needs no weights file:
//!
//! - **High level ([`WaypointPlanner`])**: D4RL's navigation ([`WaypointRule::D4rl`], the
//!   default): a breadth-first search over the maze cells ([`Maze::d4rl_next_cell`]) from the
//!   torso's cell to the target's, both found by D4RL's `_xy_to_rowcol`
//!   ([`Maze::d4rl_xy_to_rowcol`]). The waypoint is the next cell's centre plus U(0,
//!   `waypoint_noise`) per axis drawn every step (D4RL: U(0, 0.25·scale) = U(0, 1)), or the
//!   target itself once the next cell is the target's. So what the ant aims at is a function
//!   of where it is (plus i.i.d. noise), as in D4RL, and a policy that sees the state can
//!   imitate it. D4RL's lookup is shifted by half a cell (cell j spans the centres of j and
//!   j + 1), so a path turns only after it passes the centre of each cell it enters moving +x
//!   or +y, and with the positive noise it crosses the cell's [c, c + 1]² corner, where the
//!   evaluation targets ([c, c + 1.5]²) lie. On the medium maze the only way into the play
//!   target cell (6, 5) is through the evaluation cell (6, 6): with D4RL's lookup 152 of 1000
//!   medium-play episodes (196 with the clock gait) come within 0.5 m of the evaluation goal, with the exact inverse of
//!   the cell centres ([`WaypointRule::ExactCells`], the `*-exact-cells` variants, augur's
//!   earlier default) 0 of 60 (the paths cut the corner). [`WaypointRule::Committed`] (the
//!   `*-committed` variants; augur's first collector) draws the noise once per waypoint and at
//!   a turn keeps the waypoint until the torso is within `turn_radius` of it: fewer
//!   wall-corner contacts, but the aim then depends on the ant's history, and GCBC cloned from
//!   such data stalls at turns (medium-play, 300 episodes, 4 min of training: 0 % against 8 %
//!   with per-step waypoints).
//!   [`WaypointRule::D4rlWallSafe`] (the `*-wall-safe` variants) is D4RL's rule except where
//!   the shifted lookup puts the torso in a wall cell: there it plans from the torso's own
//!   cell. From a wall cell D4RL's search aims at the wall's free neighbour nearest the
//!   target, which can lie through the wall or back along the path; the trot then presses the
//!   wall or turns back until the noise frees it. On medium-play (1000 episodes, seed 0) the
//!   demonstrations stall (< 0.5 m in 100 steps before the reach) 123 times with D4RL's rule
//!   and 28 times wall-safe; 968 and 999 episodes reach their target.
//! - **Low level ([`GaitController`])**: a trot in the torso frame with PD joint control,
//!   steered in closed loop. Its phase is read from the legs each step ([`observed_phase`]:
//!   the ankles' mean deviation and rate give sin θ and cos θ) plus a lead of
//!   [`FEEDBACK_LEAD`], so the action is a function of the observation and the waypoint, as
//!   D4RL's SAC policy's was. The `*-clock` variants keep augur's earlier phase, an internal
//!   clock (a central pattern generator) that the observation does not show: GCBC cloned from
//!   such data must guess the phase from the legs, and on medium-play its gait lost its stride
//!   and stalled (3 % success at the cpu budget against 12 % with the phase read from the
//!   legs; scripts/README.md). Each step it rotates the direction to the
//!   waypoint into the torso frame (yaw from the quaternion), so heading drift never
//!   accumulates: the ant is 4-way symmetric and walks in any body-frame direction `u` by
//!   scaling each leg's hip swing by the tangential component `t_k·u` of its foot stroke
//!   (normalised so the largest leg swings `hip_amp`). Diagonal pairs (legs 1+3, 2+4) are in
//!   antiphase; leg k's canonical ankle angle (sign-corrected so larger presses the foot down)
//!   is `ankle_mid + ankle_amp·sin θ_k` and its hip target `A_k·cos(θ_k + hip_phase)`. Targets
//!   go through a PD law `τ = kp·(q* − q) − kd·q̇`, action = τ/30 clipped to [−1, 1] and
//!   written in ACTUATOR order (hip_4, ankle_4, hip_1, …; observation joints are hip_1,
//!   ankle_1, …). The gait constants ([`GaitParams::default`]) came from a random search on
//!   an open floor (mean progress toward far targets in 6 directions over 60 steps).
//! - **Noise**: N(0, `action_noise`²) per action entry (default 0.2), then clipped to [−1, 1].
//!
//! Measured (`collector_tests.rs`, MuJoCo 3 on CPU): on an open floor (7 × 7 free cells), from
//! the R cell with the env's reset noise, to targets 4 m away at seeded random angles, success
//! = within 0.5 m inside 150 steps: 40/40 with the N(0, 0.2²) action noise and 40/40 without
//! (the clock gait: mean 38 and 37 steps, i.e. ≈ 1.1 m/s; the feedback gait 20/20 in 40.5 and
//! 37.8 on `search_feedback_lead`'s trials); 1000-step noisy runs never tip the ant over. In
//! the mazes it covers ≈ 35 steps per 4 m cell of BFS path, corners included; U maze start to
//! goal: 12/12 within 700 steps (174–215 steps; 199–248 with the committed waypoints).
//!
//! # Episodes (D4RL style)
//!
//! Each episode is `EPISODE_STEPS` (1000) env steps from a fresh `reset`; [`episode_plan`]
//! picks its start cell and target per [`Variant`]:
//!
//! - [`Variant::Fixed`] (antmaze-umaze-v2): start at the `R` cell, goal in one of the maze's
//!   `E`/`G` cells.
//! - [`Variant::Play`] (`*-play-v2`): a random start cell (D4RL's `multistart`: any free cell
//!   but the evaluation goal cells, [`start_cells`], plus a U(0, 1)² offset from its centre),
//!   goal in one of the hand-picked collection cells marked `g` in D4RL's collection maps
//!   (`maze_env.py`; see [`play_goal_cells`] — for a custom maze the `E`/`G` cells), other than
//!   the start cell.
//! - [`Variant::Diverse`] (`*-diverse-v2`): a random start cell as for Play and a random free
//!   goal cell other than the start cell.
//!
//! The target inside the goal cell is drawn like the env's `set_target`
//! ([`Maze::sample_goal_in_cell`]). D4RL keeps one target per episode (the ant then loiters
//! near it). Here [`DemonstratorConfig::retarget`] chooses ([`Retarget`]):
//!
//! - `AfterReach` (default): once the torso is within 0.5 m — the step on which the env gives
//!   reward 1 and `terminated` — a new target is drawn per variant (avoiding the current cell)
//!   and [`Demonstrator::after_step`] returns it for the caller to `set_goal` the env. The
//!   caller must keep stepping past `terminated` (the env allows it) so the episode runs its
//!   1000 steps; the env then reports reward 1 / `terminated` at each reach.
//! - `BeforeReach(r)`: the same, but at distance `r` > 0.5 (e.g. [`DEFAULT_PREEMPT_RADIUS`]),
//!   so the env never terminates and a framework that ends episodes on `terminated` still
//!   gets full 1000-step episodes (all rewards 0; relabel goals afterwards).
//! - `Never`: one target per episode (D4RL's script); with the env's termination the episode
//!   ends at the first reach.
//!
//! # API
//!
//! ```ignore
//! use augur_env_antmaze::collector::{Demonstrator, Variant, EPISODE_STEPS};
//! let mut demo = Demonstrator::new(env.maze(), Variant::for_env_id(id));
//! let mut rng = Rng::new(seed);
//! for ep in 0..episodes {
//!     let plan = demo.plan_episode(&mut rng);               // start cell + goal
//!     env.reset(seed_ep, &plan.reset_options(), &mut obs)?;  // {"start_cell", "start_offset", "goal"}
//!     demo.begin_episode(&obs, plan.goal_xy, &mut rng);
//!     for t in 0..EPISODE_STEPS {
//!         let goal = demo.goal();                             // record with the transition
//!         let a = demo.action(&obs, &mut rng);                // noisy, clipped, [f32; 8]
//!         let step = env.step(&a, &mut next_obs)?;
//!         // record (obs, a, step.reward, goal, next_obs); timeout on the last step
//!         if let Some(g) = demo.after_step(&next_obs, &mut rng) {
//!             env.set_goal(&[g[0] as f32, g[1] as f32])?;     // a new target
//!         }
//!         obs = next_obs;
//!     }
//! }
//! ```
//!
//! [`run_episode`] is that loop for an in-process [`AntMazeEnv`] (no ABI). Everything is
//! deterministic given the `Rng` passed in (the demonstrator owns no randomness).

use crate::maze::{CellIndex, Maze};
use crate::{ACT_DIM, AntMazeEnv, GOAL_THRESHOLD, OBS_DIM};
use augur_plugin::serde_json::{Value, json};
use augur_plugin::{Env, Result, Rng};
use std::f64::consts::{FRAC_PI_4, PI, TAU};

/// Steps per collected episode (D4RL's `max_episode_steps` for medium/large collection).
pub const EPISODE_STEPS: usize = 1000;
/// D4RL's action noise standard deviation.
pub const DEFAULT_ACTION_NOISE: f64 = 0.2;
/// D4RL's waypoint noise: U(0, 0.25·scale) per axis, 1 m for 4 m cells.
pub const DEFAULT_WAYPOINT_NOISE: f64 = 1.0;
/// At a turn of the path, move on to the next cell once within this distance of the waypoint.
pub const DEFAULT_TURN_RADIUS: f64 = 1.0;
/// Motor torque per unit action (must match the env's `ACTION_SCALE`).
const TORQUE_SCALE: f64 = crate::ACTION_SCALE;

/// D4RL's data-collection maps (`locomotion/maze_env.py`): same walls as the `_TEST` maps, with
/// the hand-picked collection goals marked `g` (and `E` where it is also a collection goal).
pub const U_MAZE_COLLECT: [&str; 5] = ["#####", "#R..#", "###.#", "#g..#", "#####"];
pub const BIG_MAZE_COLLECT: [&str; 8] =
    ["########", "#R.##..#", "#..#..g#", "##...###", "#..#...#", "#g#..#.#", "#...#g.#", "########"];
pub const HARDEST_MAZE_COLLECT: [&str; 9] = [
    "############",
    "#R...#g....#",
    "#.##.#.#.#.#",
    "#....g.#..g#",
    "#.####.###.#",
    "#.g#.#.....#",
    "##.#.#.#.###",
    "#..#g.g#.g.#",
    "############",
];

// ---------------------------------------------------------------------------------------------
// Variants and episode plans
// ---------------------------------------------------------------------------------------------

/// Which D4RL dataset flavour to imitate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// Fixed start (the `R` cell), goal in an `E`/`G` cell (antmaze-umaze-v2).
    Fixed,
    /// Random start cell, goal in a hand-picked collection cell (`*-play-v2`).
    Play,
    /// Random start cell, random goal cell (`*-diverse-v2`).
    Diverse,
}

impl Variant {
    /// `diverse` in the id → Diverse, `play` → Play, otherwise Fixed (antmaze-umaze-v2).
    pub fn for_env_id(id: &str) -> Self {
        if id.contains("diverse") {
            Variant::Diverse
        } else if id.contains("play") {
            Variant::Play
        } else {
            Variant::Fixed
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Variant::Fixed => "fixed",
            Variant::Play => "play",
            Variant::Diverse => "diverse",
        }
    }

    /// Parses `fixed`, `play`, `diverse`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "fixed" => Some(Variant::Fixed),
            "play" => Some(Variant::Play),
            "diverse" => Some(Variant::Diverse),
            _ => None,
        }
    }
}

/// The walls of `lines` (true = wall), row-major.
fn wall_mask<S: AsRef<str>>(lines: &[S]) -> Vec<bool> {
    lines.iter().flat_map(|l| l.as_ref().chars().map(|c| c == '#').collect::<Vec<_>>()).collect()
}

/// The `g` cells of a collection map.
fn marked_cells(lines: &[&str]) -> Vec<CellIndex> {
    let mut out = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        for (j, c) in l.chars().enumerate() {
            if c == 'g' {
                out.push((i, j));
            }
        }
    }
    out
}

/// The "play" goal cells of `maze`: D4RL's hand-picked collection cells when the maze has the
/// walls and reset cell of one of the built-in maps, otherwise the maze's `E`/`G` cells.
pub fn play_goal_cells(maze: &Maze) -> Vec<CellIndex> {
    let walls = wall_mask(&maze.to_strings());
    let maps: [&[&str]; 3] = [&U_MAZE_COLLECT, &BIG_MAZE_COLLECT, &HARDEST_MAZE_COLLECT];
    for map in maps {
        if map.len() == maze.rows()
            && map[0].len() == maze.cols()
            && maze.reset_cell() == (1, 1)
            && wall_mask(map) == walls
        {
            return marked_cells(map);
        }
    }
    maze.goal_cells().to_vec()
}

/// One episode's start and target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodePlan {
    pub start_cell: CellIndex,
    /// Added to the start cell's centre (D4RL's `non_zero_reset`: U(0, 1) per axis for the
    /// multistart variants; [0, 0] for `Fixed`).
    pub start_offset: [f64; 2],
    pub goal_cell: CellIndex,
    /// The target in the D4RL frame (inside `goal_cell`).
    pub goal_xy: [f64; 2],
}

impl EpisodePlan {
    /// The env's reset options as key/value pairs: `start_cell` = [row, col], `start_offset` =
    /// [dx, dy], `goal` = [x, y].
    pub fn option_pairs(&self) -> Vec<(&'static str, Vec<f64>)> {
        vec![
            ("start_cell", vec![self.start_cell.0 as f64, self.start_cell.1 as f64]),
            ("start_offset", self.start_offset.to_vec()),
            ("goal", vec![self.goal_xy[0], self.goal_xy[1]]),
        ]
    }

    /// The env's reset options: `{"start_cell": [r, c], "start_offset": [dx, dy], "goal": [x, y]}`.
    pub fn reset_options(&self) -> Value {
        json!({
            "start_cell": [self.start_cell.0, self.start_cell.1],
            "start_offset": self.start_offset,
            "goal": [self.goal_xy[0], self.goal_xy[1]],
        })
    }
}

/// Uniform pick from `cells`, avoiding `avoid` when another choice exists.
fn pick_cell(cells: &[CellIndex], avoid: Option<CellIndex>, rng: &mut Rng) -> CellIndex {
    let others: Vec<CellIndex> = cells.iter().copied().filter(|&c| Some(c) != avoid).collect();
    let pool = if others.is_empty() { cells } else { &others };
    pool[rng.below(pool.len() as u64) as usize]
}

/// The goal cell candidates of `variant`.
fn goal_pool(maze: &Maze, variant: Variant) -> Vec<CellIndex> {
    match variant {
        Variant::Fixed => maze.goal_cells().to_vec(),
        Variant::Play => play_goal_cells(maze),
        Variant::Diverse => maze.free_cells(),
    }
}

/// A goal cell and target for `variant`, avoiding `from` (the start or current cell) when the
/// variant's pool has another cell. Draws the cell, then the target's 4 values.
pub fn pick_goal(maze: &Maze, variant: Variant, from: Option<CellIndex>, rng: &mut Rng) -> (CellIndex, [f64; 2]) {
    let pool = goal_pool(maze, variant);
    let pool = if pool.is_empty() { maze.goal_cells().to_vec() } else { pool };
    let cell = pick_cell(&pool, from, rng);
    (cell, maze.sample_goal_in_cell(cell.0, cell.1, rng))
}

/// The start cells of the multistart variants: the free cells other than the maze's
/// evaluation goal cells (`E`/`G`), so no episode begins at the evaluation goal.
pub fn start_cells(maze: &Maze) -> Vec<CellIndex> {
    let goals = maze.goal_cells();
    let cells: Vec<CellIndex> = maze.free_cells().into_iter().filter(|c| !goals.contains(c)).collect();
    if cells.is_empty() { maze.free_cells() } else { cells }
}

/// Picks an episode's start and target per `variant` (see the module docs). Play and Diverse
/// draw the start cell (not an evaluation goal cell) and its U(0, 1)² offset, as D4RL's
/// `non_zero_reset`; then every variant draws the goal cell and the target.
pub fn episode_plan(maze: &Maze, variant: Variant, rng: &mut Rng) -> EpisodePlan {
    let (start_cell, start_offset) = match variant {
        Variant::Fixed => (maze.reset_cell(), [0.0; 2]),
        Variant::Play | Variant::Diverse => {
            let cells = start_cells(maze);
            let cell = cells[rng.below(cells.len() as u64) as usize];
            (cell, [rng.uniform(0.0, 1.0), rng.uniform(0.0, 1.0)])
        }
    };
    let (goal_cell, goal_xy) = pick_goal(maze, variant, Some(start_cell), rng);
    EpisodePlan { start_cell, start_offset, goal_cell, goal_xy }
}

// ---------------------------------------------------------------------------------------------
// High level: BFS waypoints
// ---------------------------------------------------------------------------------------------

/// How the planner picks the waypoint (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WaypointRule {
    /// D4RL's navigation (`create_navigation_policy`, the default): every step, the next
    /// cell's centre plus fresh U(0, noise)², the cells found by D4RL's half-cell-shifted
    /// lookup ([`Maze::d4rl_xy_to_rowcol`], for the torso and the target) and its search
    /// ([`Maze::d4rl_next_cell`]). A function of the position alone (and i.i.d. noise), so a
    /// state-conditioned policy can imitate it. With the shift a path turns only after the
    /// centre of each cell it enters moving +x or +y, so with the noise it runs through the
    /// cell's corner where the evaluation target lies (see the module docs).
    D4rl,
    /// D4RL's rule, except where its shifted lookup puts the torso in a wall cell: there the
    /// torso's own cell ([`Maze::xy_to_cell`]) is used. D4RL's search from a wall cell aims at
    /// the wall's free neighbour nearest the target, which can lie through the wall or back
    /// along the path (medium maze, the lower-left quarter of cell (3, 4): back to (3, 3)), so
    /// the demonstrator presses a wall or turns back until the action noise frees it.
    D4rlWallSafe,
    /// The same per-step rule with the torso's cell found by the exact inverse of the cell
    /// centres ([`Maze::xy_to_cell`]) and a shortest path by [`Maze::bfs_path`]: paths cut the
    /// corners at the cell boundaries, and pass the evaluation target far less often.
    ExactCells,
    /// The noise drawn once per waypoint, and at a turn the waypoint kept until the torso is
    /// within `turn_radius` of it: fewer wall-corner contacts, but what the ant aims at depends
    /// on its history, which a cloned policy cannot see (it stalls at turns).
    Committed,
}

/// The BFS waypoint planner (see the module docs).
#[derive(Clone, Debug)]
pub struct WaypointPlanner {
    maze: Maze,
    goal_xy: [f64; 2],
    goal_cell: Option<CellIndex>,
    /// The cell the current waypoint lies in, its noisy point, and the cell before it.
    wp_cell: Option<CellIndex>,
    wp_xy: [f64; 2],
    prev_cell: Option<CellIndex>,
    pub waypoint_noise: f64,
    pub turn_radius: f64,
    pub rule: WaypointRule,
}

impl WaypointPlanner {
    pub fn new(maze: &Maze) -> Self {
        Self {
            maze: maze.clone(),
            goal_xy: [0.0; 2],
            goal_cell: None,
            wp_cell: None,
            wp_xy: [0.0; 2],
            prev_cell: None,
            waypoint_noise: DEFAULT_WAYPOINT_NOISE,
            turn_radius: DEFAULT_TURN_RADIUS,
            rule: WaypointRule::D4rl,
        }
    }

    /// Sets the target (and forgets the current waypoint).
    pub fn set_goal(&mut self, goal_xy: [f64; 2]) {
        self.goal_xy = goal_xy;
        self.goal_cell = self.maze.xy_to_cell(goal_xy[0], goal_xy[1]).filter(|&(r, c)| self.maze.is_free(r, c));
        self.wp_cell = None;
        self.prev_cell = None;
    }

    pub fn goal(&self) -> [f64; 2] {
        self.goal_xy
    }

    fn commit(&mut self, prev: CellIndex, cell: CellIndex, rng: &mut Rng) {
        let [cx, cy] = self.maze.cell_to_xy(cell.0, cell.1);
        let n = self.waypoint_noise;
        let (nx, ny) = if n > 0.0 { (rng.uniform(0.0, n), rng.uniform(0.0, n)) } else { (0.0, 0.0) };
        self.prev_cell = Some(prev);
        self.wp_cell = Some(cell);
        self.wp_xy = [cx + nx, cy + ny];
    }

    /// The waypoint for a torso at `xy` (may draw waypoint noise from `rng`).
    pub fn waypoint(&mut self, xy: [f64; 2], rng: &mut Rng) -> [f64; 2] {
        if matches!(self.rule, WaypointRule::D4rl | WaypointRule::D4rlWallSafe) {
            return self.d4rl_waypoint(xy, rng);
        }
        let Some(goal_cell) = self.goal_cell else { return self.goal_xy };
        let cell = match self.maze.xy_to_cell(xy[0], xy[1]) {
            Some((r, c)) if self.maze.is_free(r, c) => (r, c),
            // Not in a free cell (should not happen): keep the last waypoint, or go straight.
            _ => return if self.wp_cell.is_some() { self.wp_xy } else { self.goal_xy },
        };
        if cell == goal_cell {
            self.wp_cell = None;
            return self.goal_xy;
        }
        let Some(path) = self.maze.bfs_path(cell, goal_cell) else { return self.goal_xy };
        let next = path[1];
        if self.rule == WaypointRule::ExactCells {
            if next == goal_cell {
                return self.goal_xy;
            }
            self.commit(cell, next, rng);
            return self.wp_xy;
        }
        if self.wp_cell == Some(cell) {
            // In the waypoint's cell: move on when the path runs straight through it, or when
            // close enough to the waypoint at a turn.
            let straight = self.prev_cell.is_some_and(|p| {
                (cell.0 as isize - p.0 as isize, cell.1 as isize - p.1 as isize)
                    == (next.0 as isize - cell.0 as isize, next.1 as isize - cell.1 as isize)
            });
            let d = (xy[0] - self.wp_xy[0]).hypot(xy[1] - self.wp_xy[1]);
            if straight || d < self.turn_radius {
                self.commit(cell, next, rng);
            }
        } else if self.wp_cell != Some(next) {
            self.commit(cell, next, rng);
        }
        if self.wp_cell == Some(goal_cell) {
            // The next cell is the goal's: aim at the target itself.
            return self.goal_xy;
        }
        self.wp_xy
    }

    /// [`WaypointRule::D4rl`]: D4RL's `create_navigation_policy` (and its wall-safe form).
    fn d4rl_waypoint(&mut self, xy: [f64; 2], rng: &mut Rng) -> [f64; 2] {
        let mut cell = self.maze.d4rl_xy_to_rowcol(xy[0], xy[1]);
        if self.rule == WaypointRule::D4rlWallSafe
            && !self.maze.is_free(cell.0, cell.1)
            && let Some(own) = self.maze.xy_to_cell(xy[0], xy[1]).filter(|&(r, c)| self.maze.is_free(r, c))
        {
            cell = own;
        }
        let target = self.maze.d4rl_xy_to_rowcol(self.goal_xy[0], self.goal_xy[1]);
        match self.maze.d4rl_next_cell(cell, target) {
            Some(next) if next != target => {
                self.commit(cell, next, rng);
                self.wp_xy
            }
            // In the target's cell, next to it, or cut off from it: the target itself.
            _ => self.goal_xy,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Low level: the steered trot
// ---------------------------------------------------------------------------------------------

/// Ankle sign per leg (legs 1..4): canonical ankle angle = sign · joint angle, so that a
/// larger canonical angle presses the foot down on every leg (legs 2 and 3 have their ankle
/// axes flipped and ranges −70..−30°).
const ANKLE_SIGN: [f64; 4] = [1.0, -1.0, -1.0, 1.0];

/// Actuator index of leg k's hip (k = 0..3 for legs 1..4; actuator order hip_4, ankle_4,
/// hip_1, …); its ankle is the next index.
fn hip_actuator(k: usize) -> usize {
    2 * ((k + 1) % 4)
}

/// Observation index of leg k's hip angle (its ankle is the next); velocities are at +14.
fn hip_obs(k: usize) -> usize {
    7 + 2 * k
}

/// Parameters of [`GaitController`] (angles in rad, gains in N·m per rad and per rad/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaitParams {
    /// Env steps per gait cycle.
    pub period: f64,
    /// Hip swing amplitude of the leg whose stroke is most aligned with the motion.
    pub hip_amp: f64,
    /// Canonical ankle angle: centre and amplitude (larger = foot pressed down).
    pub ankle_mid: f64,
    pub ankle_amp: f64,
    /// Phase of the hip swing relative to the ankle's lift.
    pub hip_phase: f64,
    pub kp: f64,
    pub kd: f64,
    /// Where the gait phase comes from.
    pub phase: PhaseSource,
}

/// The feedback gait's phase lead (rad): open-floor reach trials (`search_feedback_lead`, 20
/// targets 4 m away, N(0, 0.2²) action noise) reach 20/20 from 0.8 to 1.35 rad, fastest at
/// 1.25–1.3 (40.5 steps on average; the clock's gait 38); 8/20 at π/2, 0/20 at 0.
pub const FEEDBACK_LEAD: f64 = 1.25;

/// Where [`GaitController`]'s phase comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PhaseSource {
    /// An internal clock advancing `2π / period` per step (augur's first collector): the
    /// action then depends on a variable the observation does not hold.
    Clock,
    /// Read from the observed ankles each step ([`observed_phase`]) plus `lead` rad: the action
    /// is a function of the observation and the waypoint, as D4RL's (Markov) SAC policy's was.
    Feedback { lead: f64 },
}

impl Default for GaitParams {
    fn default() -> Self {
        Self {
            period: 8.52,
            hip_amp: 0.572,
            ankle_mid: 0.554,
            ankle_amp: 0.179,
            hip_phase: 0.780,
            kp: 85.3,
            kd: 5.06,
            phase: PhaseSource::Feedback { lead: FEEDBACK_LEAD },
        }
    }
}

/// The gait phase the ankles show (rad): legs 1 and 3 swing in phase, 2 and 4 in antiphase,
/// and each ankle tracks `ankle_mid + ankle_amp·sin θ`, so the mean sign-corrected deviation
/// from `ankle_mid` is ∝ sin θ and its rate ∝ ω·cos θ (ω the cycle's angular speed in rad/s).
pub fn observed_phase(obs: &[f32], p: &GaitParams) -> f64 {
    let omega = TAU / p.period / crate::DT;
    let (mut s, mut c) = (0.0, 0.0);
    for (k, sign) in ANKLE_SIGN.iter().enumerate() {
        let o = hip_obs(k) + 1;
        let pair = if k % 2 == 1 { -1.0 } else { 1.0 };
        s += pair * (sign * obs[o] as f64 - p.ankle_mid);
        c += pair * sign * obs[o + 14] as f64 / omega;
    }
    s.atan2(c)
}

/// The torso's yaw (rad) from the observation's quaternion (w, x, y, z) at obs[3..7].
pub fn torso_yaw(obs: &[f32]) -> f64 {
    let (w, x, y, z) = (obs[3] as f64, obs[4] as f64, obs[5] as f64, obs[6] as f64);
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// The closed-loop gait controller (see the module docs): walks the torso toward a point.
#[derive(Clone, Debug)]
pub struct GaitController {
    pub params: GaitParams,
    phase: f64,
}

impl GaitController {
    pub fn new(params: GaitParams) -> Self {
        Self { params, phase: 0.0 }
    }

    /// Restarts the gait cycle.
    pub fn reset(&mut self) {
        self.phase = 0.0;
    }

    /// The noiseless action (in [−1, 1], actuator order) walking toward `target` (D4RL xy).
    /// Advances the gait phase by one step.
    pub fn action(&mut self, obs: &[f32], target: [f64; 2]) -> [f32; ACT_DIM] {
        assert!(obs.len() >= OBS_DIM, "the AntMaze observation has {OBS_DIM} entries");
        let p = self.params;
        let yaw = torso_yaw(obs);
        let (dx, dy) = (target[0] - obs[0] as f64, target[1] - obs[1] as f64);
        let n = dx.hypot(dy);
        // The direction to the target in the torso frame.
        let (c, s) = (yaw.cos(), yaw.sin());
        let u = if n > 1e-9 { [(c * dx + s * dy) / n, (-s * dx + c * dy) / n] } else { [0.0, 0.0] };
        // Leg k sits at 45° + 90°k; a positive hip angle moves its foot along the tangent t_k.
        let proj: [f64; 4] = std::array::from_fn(|k| {
            let a = FRAC_PI_4 + k as f64 * PI / 2.0;
            -a.sin() * u[0] + a.cos() * u[1]
        });
        let m = proj.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let phase = match p.phase {
            PhaseSource::Clock => self.phase,
            PhaseSource::Feedback { lead } => observed_phase(obs, &p) + lead,
        };
        let mut act = [0.0f32; ACT_DIM];
        for k in 0..4 {
            let th = phase + if k % 2 == 1 { PI } else { 0.0 };
            let amp = if m > 1e-9 { p.hip_amp * proj[k] / m } else { 0.0 };
            let hip_target = amp * (th + p.hip_phase).cos();
            let ankle_target = ANKLE_SIGN[k] * (p.ankle_mid + p.ankle_amp * th.sin());
            let o = hip_obs(k);
            let (qh, qa) = (obs[o] as f64, obs[o + 1] as f64);
            let (vh, va) = (obs[o + 14] as f64, obs[o + 15] as f64);
            let tau_h = p.kp * (hip_target - qh) - p.kd * vh;
            let tau_a = p.kp * (ankle_target - qa) - p.kd * va;
            let i = hip_actuator(k);
            act[i] = (tau_h / TORQUE_SCALE).clamp(-1.0, 1.0) as f32;
            act[i + 1] = (tau_a / TORQUE_SCALE).clamp(-1.0, 1.0) as f32;
        }
        self.phase = (self.phase + TAU / p.period) % TAU;
        act
    }
}

/// Adds N(0, std²) to each entry and clips to [−1, 1] (D4RL's collection noise). Draws one
/// normal per entry, in order; draws nothing when `std` is 0.
pub fn add_action_noise(action: &mut [f32], std: f64, rng: &mut Rng) {
    if std <= 0.0 {
        return;
    }
    for a in action.iter_mut() {
        *a = (*a as f64 + std * rng.normal()).clamp(-1.0, 1.0) as f32;
    }
}

// ---------------------------------------------------------------------------------------------
// The demonstrator
// ---------------------------------------------------------------------------------------------

/// When [`Demonstrator::after_step`] draws a new target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Retarget {
    /// Once the torso is within the env's success radius (0.5 m) — the step on which the env
    /// reported reward 1 and `terminated`; the caller must keep the episode going past it.
    AfterReach,
    /// Once the torso is within this radius (> 0.5 m, e.g. [`DEFAULT_PREEMPT_RADIUS`]): the new
    /// target is set before the env can see a reach, so the env never terminates and episodes
    /// run to their step limit (but every reward is 0).
    BeforeReach(f64),
    /// Never: one target per episode, as D4RL (the ant then circles near it; with the
    /// env's termination the episode ends at the first reach).
    Never,
}

/// A radius for [`Retarget::BeforeReach`]: the ant moves ≈ 0.11 m per step, so from outside
/// 1 m it cannot get within 0.5 m in one step.
pub const DEFAULT_PREEMPT_RADIUS: f64 = 1.0;

/// Settings of a [`Demonstrator`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DemonstratorConfig {
    /// Standard deviation of the Gaussian action noise (D4RL: 0.2); 0 for none.
    pub action_noise: f64,
    /// Waypoint noise U(0, this) per axis (D4RL: 1 m).
    pub waypoint_noise: f64,
    /// See [`DEFAULT_TURN_RADIUS`] (only with [`WaypointRule::Committed`]).
    pub turn_radius: f64,
    pub waypoint_rule: WaypointRule,
    /// What happens when the target is reached (see [`Retarget`]).
    pub retarget: Retarget,
    pub gait: GaitParams,
}

impl Default for DemonstratorConfig {
    fn default() -> Self {
        Self {
            action_noise: DEFAULT_ACTION_NOISE,
            waypoint_noise: DEFAULT_WAYPOINT_NOISE,
            turn_radius: DEFAULT_TURN_RADIUS,
            waypoint_rule: WaypointRule::D4rl,
            retarget: Retarget::AfterReach,
            gait: GaitParams::default(),
        }
    }
}

/// BFS waypoints + steered gait + action noise, for one maze and variant.
#[derive(Clone, Debug)]
pub struct Demonstrator {
    maze: Maze,
    variant: Variant,
    config: DemonstratorConfig,
    planner: WaypointPlanner,
    gait: GaitController,
    waypoint: [f64; 2],
    reached: usize,
}

impl Demonstrator {
    pub fn new(maze: &Maze, variant: Variant) -> Self {
        Self::with_config(maze, variant, DemonstratorConfig::default())
    }

    pub fn with_config(maze: &Maze, variant: Variant, config: DemonstratorConfig) -> Self {
        let mut planner = WaypointPlanner::new(maze);
        planner.waypoint_noise = config.waypoint_noise;
        planner.turn_radius = config.turn_radius;
        planner.rule = config.waypoint_rule;
        Self {
            maze: maze.clone(),
            variant,
            config,
            planner,
            gait: GaitController::new(config.gait),
            waypoint: [0.0; 2],
            reached: 0,
        }
    }

    pub fn maze(&self) -> &Maze {
        &self.maze
    }
    pub fn variant(&self) -> Variant {
        self.variant
    }
    pub fn config(&self) -> &DemonstratorConfig {
        &self.config
    }

    /// [`episode_plan`] for this maze and variant.
    pub fn plan_episode(&self, rng: &mut Rng) -> EpisodePlan {
        episode_plan(&self.maze, self.variant, rng)
    }

    /// Starts an episode from the reset observation toward `goal_xy`.
    pub fn begin_episode(&mut self, obs: &[f32], goal_xy: [f64; 2], rng: &mut Rng) {
        self.gait.reset();
        self.reached = 0;
        self.planner.set_goal(goal_xy);
        self.waypoint = self.planner.waypoint([obs[0] as f64, obs[1] as f64], rng);
    }

    /// Changes the target mid-episode (the caller also sets the env's goal).
    pub fn set_goal(&mut self, goal_xy: [f64; 2]) {
        self.planner.set_goal(goal_xy);
    }

    /// The current target.
    pub fn goal(&self) -> [f64; 2] {
        self.planner.goal()
    }

    /// The waypoint used by the last action.
    pub fn waypoint(&self) -> [f64; 2] {
        self.waypoint
    }

    /// Targets counted as reached by [`Demonstrator::after_step`] since `begin_episode` (with
    /// [`Retarget::Never`]: steps at the target).
    pub fn reached(&self) -> usize {
        self.reached
    }

    /// The noiseless action for `obs` (updates the waypoint; may draw waypoint noise).
    pub fn clean_action(&mut self, obs: &[f32], rng: &mut Rng) -> [f32; ACT_DIM] {
        self.waypoint = self.planner.waypoint([obs[0] as f64, obs[1] as f64], rng);
        self.gait.action(obs, self.waypoint)
    }

    /// The collection action: [`Demonstrator::clean_action`] plus N(0, action_noise²), clipped.
    pub fn action(&mut self, obs: &[f32], rng: &mut Rng) -> [f32; ACT_DIM] {
        let mut a = self.clean_action(obs, rng);
        add_action_noise(&mut a, self.config.action_noise, rng);
        a
    }

    /// Whether the torso in `obs` is within the env's success radius of the target.
    pub fn at_goal(&self, obs: &[f32]) -> bool {
        let g = self.goal();
        (obs[0] as f64 - g[0]).hypot(obs[1] as f64 - g[1]) <= GOAL_THRESHOLD
    }

    /// Call after each env step with the new observation (equivalently: at the start of each
    /// step, before [`Demonstrator::action`], with the observation it gets). When the target
    /// counts as reached per [`DemonstratorConfig::retarget`], counts it and, unless
    /// [`Retarget::Never`], draws a new target per variant (avoiding the current cell) and
    /// returns it for the caller to `set_goal` on the env.
    pub fn after_step(&mut self, obs: &[f32], rng: &mut Rng) -> Option<[f64; 2]> {
        let g = self.goal();
        let d = (obs[0] as f64 - g[0]).hypot(obs[1] as f64 - g[1]);
        let radius = match self.config.retarget {
            Retarget::AfterReach | Retarget::Never => GOAL_THRESHOLD,
            Retarget::BeforeReach(r) => r,
        };
        if d > radius {
            return None;
        }
        self.reached += 1;
        if self.config.retarget == Retarget::Never {
            return None;
        }
        let here = self.maze.xy_to_cell(obs[0] as f64, obs[1] as f64);
        let (_, g) = pick_goal(&self.maze, self.variant, here, rng);
        self.planner.set_goal(g);
        Some(g)
    }
}

/// One recorded transition of [`run_episode`].
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    pub obs: [f32; OBS_DIM],
    pub action: [f32; ACT_DIM],
    pub reward: f64,
    /// The target in force when the action was taken.
    pub goal: [f64; 2],
    pub next_obs: [f32; OBS_DIM],
    /// The env's `terminated` (the target was reached on this step).
    pub reached: bool,
    /// The last step of the episode.
    pub timeout: bool,
}

/// Summary of a [`run_episode`].
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeSummary {
    pub plan: EpisodePlan,
    pub steps: usize,
    /// Steps on which the env reported `terminated` (with retargeting: targets reached).
    pub reached: usize,
    /// The step (1-based) of the first reach, if any.
    pub first_reach: Option<usize>,
}

/// Runs one episode on an in-process env: reset with `plan`'s options (and `seed`), then
/// `steps` demonstrator steps, retargeting per the config, calling `record` per transition.
/// With `stop_at_first_reach` it ends at the first reach (for evaluation).
#[allow(clippy::too_many_arguments)] // the episode's inputs, each set differently by collect and evaluation
pub fn run_episode(
    env: &mut AntMazeEnv,
    demo: &mut Demonstrator,
    plan: &EpisodePlan,
    seed: u64,
    steps: usize,
    stop_at_first_reach: bool,
    rng: &mut Rng,
    mut record: impl FnMut(&Transition),
) -> Result<EpisodeSummary> {
    let mut obs = [0.0f32; OBS_DIM];
    env.reset(seed, &plan.reset_options(), &mut obs)?;
    demo.begin_episode(&obs, plan.goal_xy, rng);
    let mut first_reach = None;
    let (mut done, mut reached) = (0, 0);
    for t in 0..steps {
        let goal = demo.goal();
        let action = demo.action(&obs, rng);
        let mut next_obs = [0.0f32; OBS_DIM];
        let step = env.step(&action, &mut next_obs)?;
        done = t + 1;
        if step.terminated {
            reached += 1;
            first_reach.get_or_insert(t + 1);
        }
        let stop = stop_at_first_reach && step.terminated;
        record(&Transition {
            obs,
            action,
            reward: step.reward,
            goal,
            next_obs,
            reached: step.terminated,
            timeout: t + 1 == steps || stop,
        });
        if stop {
            break;
        }
        if let Some(g) = demo.after_step(&next_obs, rng) {
            env.set_goal(&[g[0] as f32, g[1] as f32])?;
        }
        obs = next_obs;
    }
    Ok(EpisodeSummary { plan: *plan, steps: done, reached, first_reach })
}
