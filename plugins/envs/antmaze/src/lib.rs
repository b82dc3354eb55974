//! D4RL AntMaze v2 under MuJoCo 3.17 (D4RL, arXiv:2004.07219: its `locomotion/` ant, maze and wrapper code).
//!
//! Env ids: `antmaze-umaze-v2`, `antmaze-umaze-diverse-v2` (U_MAZE_TEST, 700 steps),
//! `antmaze-medium-play-v2`, `antmaze-medium-diverse-v2` (BIG_MAZE_TEST, 1000 steps),
//! `antmaze-large-play-v2`, `antmaze-large-diverse-v2` (HARDEST_MAZE_TEST, 1000 steps). The
//! play/diverse variants differ only in their datasets; the evaluation envs are identical.
//!
//! - Model: D4RL's ant (see [`model`]), timestep 0.02 s, RK4, [`FRAME_SKIP`] = 5 → dt 0.1 s;
//!   walls are 4 × 4 × 2 m boxes generated from the grid ([`maze`]).
//! - Observation (29): `qpos[0..15] ++ qvel[0..14]` = x, y, z, qw, qx, qy, qz, 8 joint angles
//!   (hip_1, ankle_1, …, hip_4, ankle_4), 6 root velocities, 8 joint velocities.
//! - Action (8): in [−1, 1] (clipped), in actuator order hip_4, ankle_4, hip_1, ankle_1, hip_2,
//!   ankle_2, hip_3, ankle_3; the motor torque is 30·a (D4RL's `NormalizedBoxEnv`).
//! - Goal (2): the target xy in the D4RL frame. Reward 1 and `terminated` once
//!   ‖xy − goal‖ ≤ 0.5, else 0; `truncated` at `max_steps` when not terminated.
//! - Reset (seed, options): from `Rng::new(seed)`: the goal cell (uniform among the grid's goal
//!   cells; the built-ins have one), its target (cell centre + U(0,1) + U(0,0.5) per axis, then
//!   max(·, 0), i.e. in [cx, cx+1.5] × [cy, cy+1.5]), then the ant: qpos0 with xy at the start
//!   cell's centre, plus U(−0.1, 0.1) on all 15 qpos entries and 0.1·N(0,1) on all 14 qvel.
//!   Options: `{"goal": [x, y]}` or `{"goal_cell": [row, col]}`, `{"start_cell": [row, col]}`,
//!   and `{"start_offset": [dx, dy]}` added to the start cell's centre (each in [−s/2, s/2]:
//!   D4RL's collection resets, `non_zero_reset`, use U(0, 1) per axis).
//! - Config: `{"maze": ["#####", "#R..#", …]}` replaces the id's grid, `{"max_steps": n}`.
//! - State: MuJoCo's integration state plus step count, RNG, goal and the render trail, tagged
//!   with the maze's fingerprint; `set_state` restores all of it (the trail included).

pub mod collection;
pub mod collector;
pub mod maze;
pub mod model;

use augur_mujoco::canvas::{Canvas, Projection};
use augur_mujoco::state::{StateReader, StateWriter};
use augur_plugin::abi::{AugurOverlayKind, AugurOverlayPoint};
use augur_plugin::serde_json::{Value, json};
use augur_plugin::{BoxSpace, Env, EnvRegistration, EnvSpec, Error, Result, Rng, Step, SuccessMetric, TrainingGoal};
use maze::{CellIndex, Maze};
use mujoco_rs::prelude::{MjData, MjModel, MjtState};
use std::sync::{Arc, Mutex};

/// Every env id this crate registers.
pub const ENV_IDS: [&str; 6] = [
    "antmaze-umaze-v2",
    "antmaze-umaze-diverse-v2",
    "antmaze-medium-play-v2",
    "antmaze-medium-diverse-v2",
    "antmaze-large-play-v2",
    "antmaze-large-diverse-v2",
];
/// Physics steps per env step (ant.py: frame_skip 5).
pub const FRAME_SKIP: usize = 5;
/// MuJoCo timestep of the model.
pub const TIMESTEP: f64 = 0.02;
/// Seconds per env step.
pub const DT: f64 = TIMESTEP * FRAME_SKIP as f64;
/// Motor torque per unit action (`NormalizedBoxEnv` maps [−1, 1] onto ctrlrange ±30).
pub const ACTION_SCALE: f64 = 30.0;
/// Success radius around the goal (goal_reaching_env.py).
pub const GOAL_THRESHOLD: f64 = 0.5;
/// Reset noise: qpos += U(−QPOS_NOISE, QPOS_NOISE), qvel += QVEL_NOISE·N(0, 1).
pub const QPOS_NOISE: f64 = 0.1;
pub const QVEL_NOISE: f64 = 0.1;
/// Number of recent torso positions kept for `render_text`.
pub const TRAIL_LEN: usize = 200;

pub const OBS_DIM: usize = 29;
pub const ACT_DIM: usize = 8;
pub const GOAL_DIM: usize = 2;
const NQ: usize = 15;
const NV: usize = 14;

const MJ_STATE_SPEC: u32 = MjtState::mjSTATE_INTEGRATION as u32;
const STATE_MAGIC: [u8; 4] = *b"AMZ2";
const STATE_VERSION: u32 = 1;

/// The episode limit of an env id: 700 for umaze, 1000 for the others.
pub fn default_max_steps(id: &str) -> Result<u32> {
    match id {
        "antmaze-umaze-v2" | "antmaze-umaze-diverse-v2" => Ok(700),
        "antmaze-medium-play-v2"
        | "antmaze-medium-diverse-v2"
        | "antmaze-large-play-v2"
        | "antmaze-large-diverse-v2" => Ok(1000),
        other => Err(Error::invalid(format!("unknown env id '{other}' (this plugin offers {})", ENV_IDS.join(", ")))),
    }
}

/// The built-in `_TEST` grid of an env id.
pub fn builtin_maze(id: &str) -> Result<Maze> {
    default_max_steps(id)?;
    Ok(if id.contains("umaze") {
        Maze::umaze()
    } else if id.contains("medium") {
        Maze::medium()
    } else {
        Maze::large()
    })
}

/// A parsed config: the maze (the id's or the config's `maze`) and the episode limit.
#[derive(Clone, Debug)]
pub struct Config {
    pub maze: Maze,
    pub max_steps: u32,
    /// Whether the maze came from the config rather than the id.
    pub custom_maze: bool,
}

/// Reads `{"maze": [rows…] | "rows\n…", "max_steps": n}`; unknown keys are an error.
pub fn parse_config(id: &str, config: &Value) -> Result<Config> {
    let mut max_steps = default_max_steps(id)?;
    let mut maze = None;
    match config {
        Value::Null => {}
        Value::Object(map) => {
            for (key, value) in map {
                match key.as_str() {
                    "max_steps" => max_steps = augur_mujoco::config::max_steps(value)?,
                    "maze" => {
                        let m = match value {
                            Value::String(s) => Maze::from_text(s),
                            Value::Array(rows) => {
                                let mut lines = Vec::with_capacity(rows.len());
                                for (i, r) in rows.iter().enumerate() {
                                    lines.push(r.as_str().ok_or_else(|| {
                                        Error::invalid(format!("config 'maze': row {i} is {r}, not a string"))
                                    })?);
                                }
                                Maze::parse(&lines)
                            }
                            other => Err(Error::invalid(format!(
                                "must be an array of row strings (or one newline-separated string), got {other}"
                            ))),
                        };
                        maze = Some(m.map_err(|e| e.prefixed("config 'maze'"))?);
                    }
                    other => return Err(augur_mujoco::config::unknown_key(other, &["maze", "max_steps"])),
                }
            }
        }
        other => return Err(augur_mujoco::config::object(other).unwrap_err()),
    }
    let custom_maze = maze.is_some();
    let maze = match maze {
        Some(m) => m,
        None => builtin_maze(id)?,
    };
    Ok(Config { maze, max_steps, custom_maze })
}

fn compile(maze: &Maze) -> Result<MjModel> {
    MjModel::from_xml_string(&model::mjcf(maze)).map_err(|e| Error::failed(format!("compiling the AntMaze MJCF: {e}")))
}

/// The exact MuJoCo model the env of `id` with `config` steps (one env step is
/// [`FRAME_SKIP`] `mj_step`s of it, with ctrl = 30·action).
pub fn load_model(id: &str, config: &Value) -> Result<MjModel> {
    compile(&parse_config(id, config)?.maze)
}

/// A cached compiled model: (fingerprint, grid rows, model).
type CachedModel = (u64, Vec<String>, Arc<MjModel>);

/// Compiled models, shared read-only by instances with the same grid (a few kept).
fn shared_model(maze: &Maze) -> Result<Arc<MjModel>> {
    static CACHE: Mutex<Vec<CachedModel>> = Mutex::new(Vec::new());
    let (fp, rows) = (maze.fingerprint(), maze.to_strings());
    {
        let cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, _, m)) = cache.iter().find(|(f, r, _)| *f == fp && *r == rows) {
            return Ok(m.clone());
        }
    }
    let m = Arc::new(compile(maze)?);
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if cache.len() < 16 {
        cache.push((fp, rows, m.clone()));
    }
    Ok(m)
}

/// The last [`TRAIL_LEN`] torso positions, as a ring buffer (no allocation when stepping).
#[derive(Clone, Debug, PartialEq)]
struct Trail {
    buf: [[f32; 2]; TRAIL_LEN],
    /// Where the next point goes.
    head: usize,
    len: usize,
}

impl Trail {
    fn new() -> Self {
        Self { buf: [[0.0; 2]; TRAIL_LEN], head: 0, len: 0 }
    }
    fn clear(&mut self) {
        *self = Self::new();
    }
    fn push(&mut self, p: [f32; 2]) {
        self.buf[self.head] = p;
        self.head = (self.head + 1) % TRAIL_LEN;
        self.len = (self.len + 1).min(TRAIL_LEN);
    }
    /// Oldest first.
    fn iter(&self) -> impl Iterator<Item = [f32; 2]> + '_ {
        let start = (self.head + TRAIL_LEN - self.len) % TRAIL_LEN;
        (0..self.len).map(move |k| self.buf[(start + k) % TRAIL_LEN])
    }
}

/// One D4RL AntMaze v2 env. Built by [`AntMazeEnv::new`], it starts as after `reset(0, {})`.
pub struct AntMazeEnv {
    id: &'static str,
    maze: Maze,
    custom_maze: bool,
    fingerprint: u64,
    data: MjData<Arc<MjModel>>,
    goal: [f32; 2],
    steps: u32,
    max_steps: u32,
    rng: Rng,
    trail: Trail,
    /// Reused by `set_state`.
    state_buf: Vec<f64>,
}

fn static_id(id: &str) -> Result<&'static str> {
    ENV_IDS
        .iter()
        .copied()
        .find(|&k| k == id)
        .ok_or_else(|| Error::invalid(format!("unknown env id '{id}' (this plugin offers {})", ENV_IDS.join(", "))))
}

/// Reads `[row, col]` naming a free cell of `maze`.
fn cell_option(maze: &Maze, options: &Value, key: &str) -> Result<Option<CellIndex>> {
    let Some(v) = options.get(key) else { return Ok(None) };
    let bad = || Error::invalid(format!("option '{key}' must be [row, col] of a free cell, got {v}"));
    let arr = v.as_array().filter(|a| a.len() == 2).ok_or_else(bad)?;
    let (r, c) = (arr[0].as_u64().ok_or_else(bad)?, arr[1].as_u64().ok_or_else(bad)?);
    let (r, c) = (r.min(usize::MAX as u64) as usize, c.min(usize::MAX as u64) as usize);
    match maze.cell(r, c) {
        None => Err(Error::invalid(format!(
            "option '{key}': row {r}, col {c} is outside the {}×{} grid",
            maze.rows(),
            maze.cols()
        ))),
        Some(cell) if !cell.is_free() => Err(Error::invalid(format!("option '{key}': row {r}, col {c} is a wall"))),
        Some(_) => Ok(Some((r, c))),
    }
}

impl AntMazeEnv {
    /// The `start_offset` reset option ([0, 0] when absent): finite, within half a cell.
    fn start_offset_option(&self, options: &Value) -> Result<[f64; 2]> {
        let Some(v) = options.get("start_offset") else { return Ok([0.0; 2]) };
        let half = self.maze.scale() / 2.0;
        let bad = || {
            Error::invalid(format!("option 'start_offset' must be [dx, dy] with each in [−{half}, {half}], got {v}"))
        };
        let arr = v.as_array().filter(|a| a.len() == 2).ok_or_else(bad)?;
        let d = [arr[0].as_f64().ok_or_else(bad)?, arr[1].as_f64().ok_or_else(bad)?];
        if d.iter().any(|x| !x.is_finite() || x.abs() > half) {
            return Err(bad());
        }
        Ok(d)
    }

    /// Builds the env `id` (one of [`ENV_IDS`]) from its JSON config (`{}` or `null` for the
    /// defaults; keys `maze`, `max_steps`).
    pub fn new(id: &str, config: &Value) -> Result<Self> {
        let id = static_id(id)?;
        let cfg = parse_config(id, config)?;
        let model = shared_model(&cfg.maze)?;
        {
            let m = model.ffi();
            if (m.nq as usize, m.nv as usize, m.nu as usize) != (NQ, NV, ACT_DIM) {
                return Err(Error::failed(format!("AntMaze model has nq {}, nv {}, nu {}", m.nq, m.nv, m.nu)));
            }
        }
        let state_len = model.state_size(MJ_STATE_SPEC);
        let data = MjData::try_new(model).map_err(|e| Error::failed(format!("allocating MuJoCo data: {e}")))?;
        let mut env = Self {
            id,
            fingerprint: cfg.maze.fingerprint(),
            maze: cfg.maze,
            custom_maze: cfg.custom_maze,
            data,
            goal: [0.0; 2],
            steps: 0,
            max_steps: cfg.max_steps,
            rng: Rng::new(0),
            trail: Trail::new(),
            state_buf: vec![0.0; state_len],
        };
        env.reset(0, &Value::Null, &mut [0.0; OBS_DIM])?;
        Ok(env)
    }

    pub fn id(&self) -> &'static str {
        self.id
    }
    pub fn maze(&self) -> &Maze {
        &self.maze
    }
    /// The compiled MuJoCo model.
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }
    /// Torso position (x, y) in the D4RL frame.
    pub fn position(&self) -> [f64; 2] {
        let q = self.data.qpos();
        [q[0], q[1]]
    }
    /// Torso height.
    pub fn torso_z(&self) -> f64 {
        self.data.qpos()[2]
    }
    /// World z component of the torso's z axis (1 upright, −1 upside down).
    pub fn torso_up(&self) -> f64 {
        let q = self.data.qpos();
        let (w, x, y, z) = (q[3], q[4], q[5], q[6]);
        let n2 = w * w + x * x + y * y + z * z;
        if n2 > 0.0 { 1.0 - 2.0 * (x * x + y * y) / n2 } else { 1.0 }
    }
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }
    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }
    pub fn steps(&self) -> u32 {
        self.steps
    }
    pub fn max_steps(&self) -> u32 {
        self.max_steps
    }
    /// Distance from the torso's xy to the goal.
    pub fn distance(&self) -> f64 {
        let [x, y] = self.position();
        (x - self.goal[0] as f64).hypot(y - self.goal[1] as f64)
    }
    /// The recorded trail (oldest first), the last [`TRAIL_LEN`] torso positions.
    pub fn trail(&self) -> Vec<[f32; 2]> {
        self.trail.iter().collect()
    }

    /// Sets the whole joint state (15 qpos, 14 qvel; finite) and recomputes the derived
    /// quantities; the step counter, goal and RNG stay. Used to teleport the ant.
    pub fn set_qpos_qvel(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<()> {
        augur_plugin::expect_len("qpos", qpos.len(), NQ)?;
        augur_plugin::expect_len("qvel", qvel.len(), NV)?;
        if let Some(i) = qpos.iter().chain(qvel).position(|v| !v.is_finite()) {
            return Err(Error::invalid(format!("qpos/qvel value {i} is not finite")));
        }
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.data.forward();
        self.trail.push(self.xy32());
        Ok(())
    }

    /// Moves the torso to (x, y), keeping everything else.
    pub fn teleport(&mut self, x: f64, y: f64) -> Result<()> {
        let mut q = [0.0; NQ];
        q.copy_from_slice(self.data.qpos());
        let mut v = [0.0; NV];
        v.copy_from_slice(self.data.qvel());
        q[0] = x;
        q[1] = y;
        self.set_qpos_qvel(&q, &v)
    }

    fn xy32(&self) -> [f32; 2] {
        let [x, y] = self.position();
        [x as f32, y as f32]
    }

    fn write_obs(&self, obs: &mut [f32]) {
        for (o, v) in obs.iter_mut().zip(self.data.qpos().iter().take(NQ).chain(self.data.qvel().iter().take(NV))) {
            *o = *v as f32;
        }
    }

    fn check_goal(&self, g: [f32; 2]) -> Result<()> {
        let [x0, x1, y0, y1] = self.maze.bounds();
        let ok = |v: f32, lo: f64, hi: f64| v.is_finite() && (v as f64) >= lo && (v as f64) <= hi;
        if ok(g[0], x0, x1) && ok(g[1], y0, y1) {
            Ok(())
        } else {
            Err(Error::invalid(format!(
                "goal [{}, {}] is outside the maze (x in [{x0}, {x1}], y in [{y0}, {y1}])",
                g[0], g[1]
            )))
        }
    }

    fn goal_space(&self) -> BoxSpace {
        let [x0, x1, y0, y1] = self.maze.bounds();
        BoxSpace {
            dim: GOAL_DIM,
            low: vec![Some(x0 as f32), Some(y0 as f32)],
            high: vec![Some(x1 as f32), Some(y1 as f32)],
        }
    }

    fn end_info(&self, d: f64) -> Value {
        json!({ "distance": d, "success": d <= GOAL_THRESHOLD, "goal": self.goal, "steps": self.steps })
    }
}

impl Env for AntMazeEnv {
    fn spec(&self) -> EnvSpec {
        let goals: Vec<[usize; 2]> = self.maze.goal_cells().iter().map(|&(r, c)| [r, c]).collect();
        let (rr, rc) = self.maze.reset_cell();
        let mut obs_names: Vec<String> =
            ["x", "y", "z", "qw", "qx", "qy", "qz"].iter().map(|s| s.to_string()).collect();
        obs_names.extend(model::JOINT_NAMES.iter().map(|j| format!("{j}_angle")));
        obs_names.extend(["vx", "vy", "vz", "wx", "wy", "wz"].iter().map(|s| s.to_string()));
        obs_names.extend(model::JOINT_NAMES.iter().map(|j| format!("{j}_velocity")));
        EnvSpec {
            id: self.id.into(),
            observation: BoxSpace::unbounded(OBS_DIM),
            action: BoxSpace::uniform(ACT_DIM, -1.0, 1.0),
            goal: self.goal_space(),
            max_steps: self.max_steps,
            dt: DT,
            success: SuccessMetric {
                kind: "goal_distance".into(),
                threshold: Some(GOAL_THRESHOLD),
                score: "D4RL normalised score = (return − 0)/(1 − 0) = success rate (episode return is 0 or 1); reported × 100".into(),
            },
            position_indices: vec![0, 1],
            state: true,
            render_text: true,
            extra: json!({
                "maze": self.maze.to_strings(),
                "maze_source": if self.custom_maze { "config" } else { "builtin D4RL _TEST map" },
                "cell_size": self.maze.scale(),
                "reset_cell": [rr, rc],
                "goal_cells": goals,
                "bounds": self.maze.bounds(),
                "frame": format!(
                    "D4RL frame: origin at the centre of the R cell; cell (row i, col j) is centred at x = {s}·(j − {rc}), y = {s}·(i − {rr}); increasing row means +y (no flip). Walls are boxes of half-size ({h}, {h}, 1) at (x, y, 1).",
                    s = self.maze.scale(), h = self.maze.scale() / 2.0
                ),
                "gymnasium_frame": format!(
                    "Gymnasium-Robotics (centred, y flipped): x_g = x_d + {}, y_g = {} − y_d",
                    self.maze.d4rl_to_gymnasium([0.0, 0.0])[0],
                    self.maze.d4rl_to_gymnasium([0.0, 0.0])[1]
                ),
                "goal_sampling": "on every reset: a goal cell (uniform among goal cells), then cell centre + U(0,1) + U(0,0.5) per axis, max(·,0): target in [cx, cx+1.5]×[cy, cy+1.5]",
                "reset_noise": "qpos0 (xy at the start cell centre) + U(−0.1, 0.1) on all 15 qpos; qvel 0.1·N(0,1) on all 14",
                "reset_options": {
                    "goal": "[x, y] inside the maze bounds",
                    "goal_cell": "[row, col] of a free cell (target sampled in it as above)",
                    "start_cell": "[row, col] of a free cell (default: the R cell)",
                    "start_offset": "[dx, dy] added to the start cell's centre, each within half a cell (default [0, 0])"
                },
                "reward": "1 on the step the torso xy comes within 0.5 of the goal (then terminated), else 0; the ant's health is ignored",
                "observation": obs_names,
                "action": model::ACTUATOR_NAMES,
                "action_scale": ACTION_SCALE,
                "timestep": TIMESTEP,
                "frame_skip": FRAME_SKIP,
                "integrator": "RK4",
                "info": "step returns info only on the step that ends the episode: {distance, success, goal, steps}",
                "state": "get_state holds the MuJoCo integration state, step count, RNG, goal and the render trail (restored by set_state)",
                "mujoco_version": mujoco_rs::mujoco_version(),
                "render_legend": { "#": "wall", "@": "ant", "G": "goal", "*": "trail", ".": "predicted", "g": "overlay goal", "+": "cursor", "orientation": "+x right, +y up (grid row 0 at the bottom)" },
            }),
            // The released PCDT code conditions on a full 29-D state (its target written at xy).
            training_goal: Some(TrainingGoal::FullState),
        }
    }

    fn reset(&mut self, seed: u64, options: &Value, obs: &mut [f32]) -> Result<Value> {
        augur_plugin::expect_len("observation buffer", obs.len(), OBS_DIM)?;
        match options {
            Value::Null => {}
            Value::Object(map) => {
                if let Some(k) =
                    map.keys().find(|k| !matches!(k.as_str(), "goal" | "goal_cell" | "start_cell" | "start_offset"))
                {
                    return Err(Error::invalid(format!(
                        "unknown reset option '{k}' (known: goal, goal_cell, start_cell, start_offset)"
                    )));
                }
                if map.contains_key("goal") && map.contains_key("goal_cell") {
                    return Err(Error::invalid("reset options 'goal' and 'goal_cell' are exclusive"));
                }
            }
            other => return Err(Error::invalid(format!("reset options must be a JSON object, got {other}"))),
        }
        let start_cell = cell_option(&self.maze, options, "start_cell")?.unwrap_or(self.maze.reset_cell());
        let goal_cell_opt = cell_option(&self.maze, options, "goal_cell")?;
        let goal_opt = match options.get("goal") {
            None => None,
            Some(v) => {
                let bad = || Error::invalid(format!("option 'goal' must be [x, y] (finite numbers), got {v}"));
                let arr = v.as_array().filter(|a| a.len() == 2).ok_or_else(bad)?;
                let g = [arr[0].as_f64().ok_or_else(bad)? as f32, arr[1].as_f64().ok_or_else(bad)? as f32];
                self.check_goal(g).map_err(|e| e.prefixed("option 'goal'"))?;
                Some(g)
            }
        };

        let mut rng = Rng::new(seed);
        let goal = match goal_opt {
            Some(g) => g,
            None => {
                let cell = goal_cell_opt.unwrap_or_else(|| {
                    let goals = self.maze.goal_cells();
                    if goals.len() == 1 { goals[0] } else { goals[rng.below(goals.len() as u64) as usize] }
                });
                let g = self.maze.sample_goal_in_cell(cell.0, cell.1, &mut rng);
                [g[0] as f32, g[1] as f32]
            }
        };
        let offset = self.start_offset_option(options)?;
        let start = self.maze.cell_to_xy(start_cell.0, start_cell.1);
        let start = [start[0] + offset[0], start[1] + offset[1]];

        self.data.reset();
        {
            let q = self.data.qpos_mut();
            q[0] = start[0];
            q[1] = start[1];
            for v in q.iter_mut() {
                *v += rng.uniform(-QPOS_NOISE, QPOS_NOISE);
            }
        }
        for v in self.data.qvel_mut().iter_mut() {
            *v += QVEL_NOISE * rng.normal();
        }
        self.data.forward();
        self.goal = goal;
        self.steps = 0;
        self.rng = rng;
        self.trail.clear();
        self.trail.push(self.xy32());
        self.write_obs(obs);
        let d = self.distance();
        let goal_cell = self.maze.xy_to_cell(goal[0] as f64, goal[1] as f64);
        Ok(json!({
            "distance": d,
            "success": d <= GOAL_THRESHOLD,
            "goal": goal,
            "goal_cell": goal_cell.map(|(r, c)| [r, c]),
            "start_cell": [start_cell.0, start_cell.1],
            "start": start,
            "seed": seed,
        }))
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Step> {
        augur_plugin::expect_len("action", action.len(), ACT_DIM)?;
        augur_plugin::expect_len("observation buffer", obs.len(), OBS_DIM)?;
        if let Some(i) = action.iter().position(|a| !a.is_finite()) {
            return Err(Error::invalid(format!("action[{i}] is {}", action[i])));
        }
        for (c, a) in self.data.ctrl_mut().iter_mut().zip(action) {
            *c = ACTION_SCALE * a.clamp(-1.0, 1.0) as f64;
        }
        for _ in 0..FRAME_SKIP {
            self.data.step();
        }
        self.steps = self.steps.saturating_add(1);
        self.write_obs(obs);
        self.trail.push(self.xy32());
        let d = self.distance();
        let terminated = d <= GOAL_THRESHOLD;
        let truncated = !terminated && self.steps >= self.max_steps;
        Ok(Step {
            reward: if terminated { 1.0 } else { 0.0 },
            terminated,
            truncated,
            info: (terminated || truncated).then(|| self.end_info(d)),
        })
    }

    fn set_goal(&mut self, goal: &[f32]) -> Result<()> {
        augur_plugin::expect_len("goal", goal.len(), GOAL_DIM)?;
        let g = [goal[0], goal[1]];
        self.check_goal(g)?;
        self.goal = g;
        Ok(())
    }

    fn goal(&self, out: &mut [f32]) -> Result<()> {
        augur_plugin::expect_len("goal buffer", out.len(), GOAL_DIM)?;
        out.copy_from_slice(&self.goal);
        Ok(())
    }

    /// `"AMZ2"`, version 1, then: maze fingerprint u64, MuJoCo state spec u32, step count u32,
    /// RNG (32 bytes), goal (2 f32), trail length u32, trail head u32, the trail ring buffer
    /// (2·TRAIL_LEN f32), and the MuJoCo integration state (f64s), each slice length-prefixed.
    fn state(&self) -> Result<Vec<u8>> {
        let n = self.model().state_size(MJ_STATE_SPEC);
        let mut mj = vec![0.0f64; n];
        self.data
            .try_read_state_into(MJ_STATE_SPEC, &mut mj)
            .map_err(|e| Error::failed(format!("reading the MuJoCo state: {e}")))?;
        let trail: Vec<f32> = self.trail.buf.iter().flatten().copied().collect();
        let mut w = StateWriter::new(STATE_MAGIC, STATE_VERSION);
        w.u64(self.fingerprint)
            .u32(MJ_STATE_SPEC)
            .u32(self.steps)
            .rng(&self.rng)
            .f32s(&self.goal)
            .u32(self.trail.len as u32)
            .u32(self.trail.head as u32)
            .f32s(&trail)
            .f64s(&mj);
        Ok(w.finish())
    }

    fn set_state(&mut self, state: &[u8]) -> Result<()> {
        let mut r = StateReader::new(state, "antmaze", STATE_MAGIC, STATE_VERSION)?;
        let fp = r.u64("maze fingerprint")?;
        if fp != self.fingerprint {
            return Err(Error::invalid(format!(
                "antmaze state: saved for a different maze (fingerprint {fp:#x}, this env's is {:#x})",
                self.fingerprint
            )));
        }
        let spec = r.u32("mujoco state spec")?;
        if spec != MJ_STATE_SPEC {
            return Err(Error::invalid(format!(
                "antmaze state: MuJoCo components {spec:#x}, expected {MJ_STATE_SPEC:#x}"
            )));
        }
        let steps = r.u32("steps")?;
        let rng = r.rng("rng")?;
        let g = r.f32s("goal", GOAL_DIM)?;
        let goal = [g[0], g[1]];
        self.check_goal(goal).map_err(|e| e.prefixed("antmaze state"))?;
        let len = r.u32("trail length")? as usize;
        let head = r.u32("trail head")? as usize;
        if len > TRAIL_LEN || head >= TRAIL_LEN {
            return Err(Error::invalid(format!("antmaze state: trail length {len} / head {head} out of range")));
        }
        let t = r.f32s("trail", 2 * TRAIL_LEN)?;
        let n = self.model().state_size(MJ_STATE_SPEC);
        let mj = r.f64s("mujoco state", n)?;
        r.finish()?;
        self.state_buf.clear();
        self.state_buf.extend_from_slice(&mj);
        self.data
            .set_state(&self.state_buf, MJ_STATE_SPEC)
            .map_err(|e| Error::invalid(format!("restoring the MuJoCo state: {e}")))?;
        for (k, p) in self.trail.buf.iter_mut().enumerate() {
            *p = [t[2 * k], t[2 * k + 1]];
        }
        self.trail.len = len;
        self.trail.head = head;
        self.steps = steps;
        self.rng = rng;
        self.goal = goal;
        Ok(())
    }

    /// The maze from above (+x right, +y up, so grid row 0 is at the bottom): walls `#`, the
    /// env's trail `*`, host overlay (trail `*`, predicted `.`, goal `g`), the goal `G`, the
    /// ant `@`, then host cursors `+`; a status line (step, distance) at the bottom when there
    /// are at least 4 rows. When the size allows, each maze cell is an exact k×k/2 block;
    /// smaller sizes sample the maze at each character's centre.
    fn render_text(&self, cols: u32, rows: u32, overlay: &[AugurOverlayPoint]) -> Result<String> {
        let mut cv = Canvas::new(cols, rows);
        let (c, r) = (cv.cols(), cv.rows());
        if c == 0 || r == 0 {
            return Ok(String::new());
        }
        let status = r >= 4 && c >= 8;
        let map_rows = if status { r - 1 } else { r };
        let (nr, nc) = (self.maze.rows(), self.maze.cols());
        let [xmin, xmax, ymin, ymax] = self.maze.bounds();
        let k = (c / nc).min(2 * map_rows / nr);
        let k = k - k % 2;
        // The drawing region: exact k × k/2 blocks per maze cell when they fit, else the whole map area.
        let (rc0, rr0, rw, rh) = if k >= 2 {
            let (w, h) = (k * nc, k / 2 * nr);
            ((c - w) / 2, (map_rows - h) / 2, w, h)
        } else {
            (0, 0, c, map_rows)
        };
        let proj = Projection::fit(xmin, xmax, ymin, ymax, rc0, rr0, rw, rh);
        // Walls: each character is a wall if the world point at its centre is. The inverse
        // below mirrors `Projection::fit` (same scale and centring).
        let (w, h) = (xmax - xmin, ymax - ymin);
        let scale = (rw as f64 / w).min(2.0 * rh as f64 / h);
        if scale > 0.0 && scale.is_finite() {
            let off_c = rc0 as f64 + (rw as f64 - w * scale) / 2.0;
            let off_r = rr0 as f64 + (rh as f64 - h * scale / 2.0) / 2.0;
            for rr in rr0..rr0 + rh {
                for cc in rc0..rc0 + rw {
                    let x = xmin + (cc as f64 + 0.5 - off_c) / scale;
                    let y = ymax - (rr as f64 + 0.5 - off_r) * 2.0 / scale;
                    if let Some((i, j)) = self.maze.xy_to_cell(x, y)
                        && !self.maze.is_free(i, j)
                    {
                        cv.put(cc, rr, '#');
                    }
                }
            }
        }
        let eps = 1e-6 * self.maze.scale();
        let clampxy = |x: f64, y: f64| (x.clamp(xmin + eps, xmax - eps), y.clamp(ymin + eps, ymax - eps));
        for p in self.trail.iter() {
            cv.plot(&proj, p[0] as f64, p[1] as f64, '*');
        }
        let axes: fn(&AugurOverlayPoint) -> (f64, f64) = |p| (p.x as f64, p.y as f64);
        let (cursors, others): (Vec<AugurOverlayPoint>, Vec<AugurOverlayPoint>) =
            overlay.iter().copied().partition(|p| p.kind == AugurOverlayKind::CURSOR);
        cv.overlay(&proj, &others, axes);
        cv.plot(&proj, self.goal[0] as f64, self.goal[1] as f64, 'G');
        let [ax, ay] = self.position();
        if ax.is_finite() && ay.is_finite() {
            let (x, y) = clampxy(ax, ay);
            cv.plot(&proj, x, y, '@');
        }
        cv.overlay(&proj, &cursors, axes);
        if status {
            let line = format!("step {}/{}  d={:.2}  {}", self.steps, self.max_steps, self.distance(), self.id);
            cv.text(0, r - 1, &line);
        }
        Ok(cv.render())
    }
}

/// The registration `export_plugin!` uses.
pub fn create(id: &str, config: &Value) -> Result<Box<dyn Env>> {
    Ok(Box::new(AntMazeEnv::new(id, config)?))
}

augur_plugin::export_plugin! {
    name: "antmaze",
    version: env!("CARGO_PKG_VERSION"),
    envs: [
        EnvRegistration::new("antmaze-umaze-v2", "D4RL AntMaze v2, U maze (U_MAZE_TEST, 700 steps): D4RL ant (RK4, dt 0.1, gear 1, ±30) reaching a sampled goal", create).with_demonstrator(&collection::REGISTRATION),
        EnvRegistration::new("antmaze-umaze-diverse-v2", "D4RL AntMaze v2, U maze, diverse dataset's eval env (U_MAZE_TEST, 700 steps)", create).with_demonstrator(&collection::REGISTRATION),
        EnvRegistration::new("antmaze-medium-play-v2", "D4RL AntMaze v2, medium maze (BIG_MAZE_TEST, 1000 steps)", create).with_demonstrator(&collection::REGISTRATION),
        EnvRegistration::new("antmaze-medium-diverse-v2", "D4RL AntMaze v2, medium maze, diverse dataset's eval env (BIG_MAZE_TEST, 1000 steps)", create).with_demonstrator(&collection::REGISTRATION),
        EnvRegistration::new("antmaze-large-play-v2", "D4RL AntMaze v2, large maze (HARDEST_MAZE_TEST, 1000 steps)", create).with_demonstrator(&collection::REGISTRATION),
        EnvRegistration::new("antmaze-large-diverse-v2", "D4RL AntMaze v2, large maze, diverse dataset's eval env (HARDEST_MAZE_TEST, 1000 steps)", create).with_demonstrator(&collection::REGISTRATION),
    ],
    models: [],
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod collector_tests;
