//! D4RL FrankaKitchen v0: `kitchen-complete-v0`, `kitchen-partial-v0`, `kitchen-mixed-v0`.
//!
//! A 9-DoF Franka Panda (7 arm joints + 2 fingers) in a kitchen with a microwave, a kettle, four
//! burner knobs, a light switch, a slide cabinet and a hinge cabinet. The agent must bring four
//! of these "elements" to their goal configurations (any order). Facts follow
//! D4RL (arXiv:2004.07219; its `kitchen_multitask_v0.py`, `kitchen_envs.py`,
//! `franka_robot.py`, `franka_config.xml`) and, for the model, Gymnasium-Robotics 1.4.2 (below).
//!
//! # Model
//! Gymnasium-Robotics 1.4.2's `kitchen_assets/kitchen_env_model.xml`, vendored under
//! `plugins/vendor/assets/kitchen_franka/` and found with [`augur_mujoco::assets::find`]
//! (`assets_dir` config key, `$AUGUR_ASSETS_DIR`, or the build tree). It is loaded from its file
//! with [`MjModel::from_xml`] so the relative include and mesh paths resolve: nq 30, nv 29, nu 9,
//! no mocap, timestep 0.002 s (Euler). It is the same kitchen as D4RL's
//! `franka_kitchen_jntpos_act_ab.xml` minus D4RL's vive-controller mocap weld.
//!
//! The 9 actuators are MuJoCo `position` servos on joints 0..8, exactly as D4RL's `franka_config.xml` has them:
//! kp 870 (joints 1–4, force ±87), 120 (joints 5–7, force ±12), 500 (fingers, force ±70), no kv
//! (the joints carry damping 100 / 10 / 100 instead), `ctrllimited` with the ctrlranges of
//! `franka_assets/actuator.xml`. So the D4RL controller is reproduced without changes.
//!
//! # Dynamics (D4RL `franka_config.xml`, `Robot_VelAct`)
//! - Action: 9 values clipped into `[-1, 1]`, ×2 ([`ACTION_SCALE`]) → a joint-velocity target,
//!   clipped to ±10 ([`VELOCITY_LIMIT`], `franka_config.xml` `vel_bound`; never binding here).
//! - Position target = **last observed** robot qpos (the previous observation, noise included,
//!   as D4RL's observation cache) + v · dt with dt = [`FRAME_SKIP`] × timestep = 0.08 s, clipped
//!   to [`ROBOT_POS_BOUNDS`] (`franka_config.xml` `pos_bound`, as D4RL's `ctrl_position_limits`),
//!   written to `ctrl`; MuJoCo further clamps it to each actuator's ctrlrange. Then
//!   [`FRAME_SKIP`] = 40 `mj_step`s.
//! - Zero action therefore means "hold the last observed pose": gravity makes the arm sag a
//!   little every step (target = where it already is), as in D4RL. Measured under MuJoCo 3.17:
//!   joint 3 moves ~0.013 rad per step at the start, ~1 rad over a 280-step episode.
//! - Reset (`kitchen_multitask_v0.py:62-69`): qpos = D4RL's hard-coded `init_qpos`
//!   ([`D4RL_INIT_QPOS`]), qvel = 0, `mj_forward`. NOTE: this is *not* the model keyframe (which
//!   D4RL loads and then overwrites): the arm differs by up to 0.1 rad and the fingers start open
//!   (0.048, 0.037). Config `init_qpos: "keyframe"` selects the model keyframe instead.
//!
//! # Observation (60) and goal (30)
//! `obs = observed qpos[0:9] ‖ observed qpos[9:30] ‖ goal[0:30]` (no velocities). Observation
//! noise as D4RL's `get_obs`: `0.1 × pos_noise_amp[i] × U(−1, 1)` added to **every** qpos entry,
//! robot (amp 0.1 → ±0.01) and objects (amps 0.0005–0.1 from `franka_config.xml`, see
//! [`POS_NOISE_AMP`]), drawn from the env's seeded [`Rng`] (robot first, then objects). Config
//! `obs_noise`: `true` (default, as D4RL), `"robot"` (robot part only), `false` (none).
//!
//! The goal is the 30-D vector D4RL concatenates (`obs[30:60]`): zero except at the active tasks'
//! indices, which hold the [`ELEMENTS`] goal values. `set_goal` replaces the whole vector (any
//! finite values within ±8, D4RL's observation box); completion compares against it.
//!
//! # Tasks, reward, termination, score (D4RL `kitchen_multitask_v0.py`, `kitchen_envs.py`)
//! - complete / partial: microwave, kettle, light switch, slide cabinet; mixed: microwave,
//!   kettle, bottom burner, light switch (so its goal has entries at obs[41:43], not obs[49]).
//! - An active, not yet completed task completes when the L2 distance between the **observed**
//!   qpos (as D4RL: its `obj_qp` carries the noise) and the goal over the element's indices is
//!   below [`BONUS_THRESH`] = 0.3. Reward = number of tasks completed on this step; each counts
//!   once (`REMOVE_TASKS_WHEN_COMPLETE`). Terminated when every active task is complete;
//!   truncated at [`MAX_STEPS`] = 280 steps. Return ∈ {0..4}; score = completed / active × 100
//!   (= D4RL's return / 4 × 100 for the standard 4-task sets).
//! - The active task set is part of the state. Reset options `{"tasks": [...]}` pick any non-empty
//!   subset of the 7 elements for that episode (names as in [`ELEMENTS`]; `_` or `-` may replace
//!   spaces; unknown names are an error listing the valid ones). Config `tasks` sets the default.
//!   Reset option `{"goal": [30 numbers]}` replaces the goal vector for that episode (as
//!   `set_goal` does after the reset).
//!
//! # Config keys
//! `obs_noise` (bool or `"robot"`), `tasks` (array of element names), `max_steps` (positive
//! integer, default 280), `init_qpos` (`"d4rl"` default, or `"keyframe"`), `assets_dir` (string).
//!
//! # Other API
//! `position_indices` is empty: the observation is in joint space and holds no world position of
//! the agent (the end effector's position is not observed), so world-coordinate path overlays
//! have nothing to attach to; `render_text` ignores overlay points.
//!
//! `step` returns `info: None` except on the step that ends the episode, which returns
//! `{tasks, completed, tasks_completed, score, success}`.

use augur_mujoco::canvas::{self, Canvas};
use augur_mujoco::{StateReader, StateWriter};
use augur_plugin::abi::AugurOverlayPoint;
use augur_plugin::serde_json::{Value, json};
use augur_plugin::{
    BoxSpace, Env, EnvRegistration, EnvSpec, Error, Result, Rng, Step, SuccessMetric, TrainingGoal, expect_len,
};
use mujoco_rs::prelude::{MjData, MjModel, MjtState};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// The env ids this crate registers.
pub const ENV_IDS: [&str; 3] = ["kitchen-complete-v0", "kitchen-partial-v0", "kitchen-mixed-v0"];
/// Physics steps per env step (D4RL `frame_skip`).
pub const FRAME_SKIP: usize = 40;
/// The model's physics timestep, in seconds.
pub const TIMESTEP: f64 = 0.002;
/// Episode limit (D4RL registration `max_episode_steps`).
pub const MAX_STEPS: u32 = 280;
/// Completion threshold on the L2 distance over an element's indices (`BONUS_THRESH`).
pub const BONUS_THRESH: f64 = 0.3;
/// Actions in `[-1, 1]` are scaled by this into joint velocities (`act_amp`).
pub const ACTION_SCALE: f64 = 2.0;
/// Joint-velocity limit (`franka_config.xml` `vel_bound`).
pub const VELOCITY_LIMIT: f64 = 10.0;
/// Observation noise ratio (`robot_noise_ratio`).
pub const ROBOT_NOISE_RATIO: f64 = 0.1;
/// Robot dofs (7 arm joints + 2 fingers) and object dofs.
pub const N_ROBOT: usize = 9;
pub const N_OBJECT: usize = 21;
pub const OBS_DIM: usize = 60;
pub const ACT_DIM: usize = 9;
pub const GOAL_DIM: usize = 30;
/// The qpos dims the released PCDT code keeps in its Kitchen goals (its sequence.py): the task
/// objects' joints (burner knobs 2 and 4, light switch, slide and hinge doors, microwave,
/// kettle); the others are zeroed.
pub const TRAINING_GOAL_KEEP: [usize; 17] = [11, 12, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29];
/// D4RL's declared observation (and goal) box: ±8 on every entry.
pub const OBS_BOUND: f32 = 8.0;
/// The model file inside the `kitchen_franka` assets folder.
pub const MODEL_FILE: &str = "kitchen_assets/kitchen_env_model.xml";

/// Position bounds the integrated target is clipped to (`franka_config.xml` `pos_bound`, qpos0..8).
pub const ROBOT_POS_BOUNDS: [[f64; 2]; N_ROBOT] = [
    [-2.9, 2.9],
    [-1.8, 1.8],
    [-2.9, 2.9],
    [-3.1, 0.0],
    [-2.9, 2.9],
    [0.0, 3.8],
    [-2.9, 2.9],
    [0.0, 0.04],
    [0.0, 0.04],
];

/// Per-dof observation noise amplitudes (`franka_config.xml` `pos_noise_amp`, qpos0..29); the
/// noise is `ROBOT_NOISE_RATIO × amp × U(-1, 1)`.
pub const POS_NOISE_AMP: [f64; 30] = [
    0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, // robot
    0.005, 0.005, // 9, 10
    0.0005, 0.0005, 0.0005, 0.0005, 0.0005, 0.0005, // 11..16
    0.005, 0.005, 0.005, // 17..19
    0.1, 0.1, 0.1, // 20..22
    0.005, 0.005, 0.005, // 23..25
    0.1, 0.1, 0.1,   // 26..28
    0.005, // 29
];

/// D4RL's hard-coded reset qpos (`kitchen_multitask_v0.py:62-69`).
pub const D4RL_INIT_QPOS: [f64; 30] = [
    1.48388023e-01,
    -1.76848573e+00,
    1.84390296e+00,
    -2.47685760e+00,
    2.60252026e-01,
    7.12533105e-01,
    1.59515394e+00,
    4.79267505e-02,
    3.71350919e-02,
    -2.66279850e-04,
    -5.18043486e-05,
    3.12877220e-05,
    -4.51199853e-05,
    -3.90842156e-06,
    -4.22629655e-05,
    6.28065475e-05,
    4.04984708e-05,
    4.62730939e-04,
    -2.26906415e-04,
    -4.65501369e-04,
    -6.44129196e-03,
    -1.77048263e-03,
    1.08009684e-03,
    -2.69397440e-01,
    3.50383255e-01,
    1.61944683e+00,
    1.00618764e+00,
    4.06395120e-03,
    -6.62095997e-03,
    -2.68278933e-04,
];

/// A manipulable element: its indices into the 30-D qpos (= obs[0:30]) and its goal values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Element {
    pub name: &'static str,
    pub indices: &'static [usize],
    pub goal: &'static [f64],
}

/// The 7 elements (D4RL `kitchen_multitask_v0.py`: `OBS_ELEMENT_INDICES` / `OBS_ELEMENT_GOALS`).
pub const ELEMENTS: [Element; 7] = [
    Element { name: "bottom burner", indices: &[11, 12], goal: &[-0.88, -0.01] },
    Element { name: "top burner", indices: &[15, 16], goal: &[-0.92, -0.01] },
    Element { name: "light switch", indices: &[17, 18], goal: &[-0.69, -0.05] },
    Element { name: "slide cabinet", indices: &[19], goal: &[0.37] },
    Element { name: "hinge cabinet", indices: &[20, 21], goal: &[0.0, 1.45] },
    Element { name: "microwave", indices: &[22], goal: &[-0.75] },
    Element {
        name: "kettle",
        indices: &[23, 24, 25, 26, 27, 28, 29],
        goal: &[-0.23, 0.75, 1.62, 0.99, 0.0, 0.0, -0.06],
    },
];

/// The tasks of kitchen-complete-v0 and kitchen-partial-v0.
pub const COMPLETE_TASKS: [&str; 4] = ["microwave", "kettle", "light switch", "slide cabinet"];
/// The tasks of kitchen-mixed-v0.
pub const MIXED_TASKS: [&str; 4] = ["microwave", "kettle", "bottom burner", "light switch"];

const MJ_STATE_SPEC: u32 = MjtState::mjSTATE_INTEGRATION as u32;
const STATE_MAGIC: [u8; 4] = *b"AKIT";
const STATE_VERSION: u32 = 1;

fn element_index(name: &str) -> Option<usize> {
    let norm: String =
        name.trim().chars().map(|c| if c == '_' || c == '-' { ' ' } else { c.to_ascii_lowercase() }).collect();
    ELEMENTS.iter().position(|e| e.name == norm)
}

fn element_names() -> String {
    ELEMENTS.iter().map(|e| format!("'{}'", e.name)).collect::<Vec<_>>().join(", ")
}

/// An ordered, non-empty set of distinct elements (indices into [`ELEMENTS`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TaskSet {
    order: [u8; 7],
    len: u8,
}

impl TaskSet {
    /// From element names; errors name the problem (unknown names list the valid ones).
    pub fn from_names<S: AsRef<str>>(names: &[S]) -> Result<Self> {
        let mut set = Self { order: [0; 7], len: 0 };
        for n in names {
            let n = n.as_ref();
            let i = element_index(n)
                .ok_or_else(|| Error::invalid(format!("unknown kitchen task '{n}' (valid: {})", element_names())))?;
            set.push(i)?;
        }
        if set.len == 0 {
            return Err(Error::invalid(format!("the task list is empty; pick at least one of {}", element_names())));
        }
        Ok(set)
    }

    fn push(&mut self, i: usize) -> Result<()> {
        if self.iter().any(|j| j == i) {
            return Err(Error::invalid(format!("task '{}' is listed twice", ELEMENTS[i].name)));
        }
        self.order[self.len as usize] = i as u8;
        self.len += 1;
        Ok(())
    }

    /// From a JSON array of names.
    fn from_json(v: &Value, what: &str) -> Result<Self> {
        let arr = v.as_array().ok_or_else(|| {
            Error::invalid(format!("{what} must be an array of task names ({}), got {v}", element_names()))
        })?;
        let mut names = Vec::with_capacity(arr.len());
        for item in arr {
            names.push(item.as_str().ok_or_else(|| {
                Error::invalid(format!("{what}: {item} is not a task name (valid: {})", element_names()))
            })?);
        }
        Self::from_names(&names).map_err(|e| e.prefixed(what))
    }

    /// Element indices, in order.
    pub fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        self.order[..self.len as usize].iter().map(|&i| i as usize)
    }

    pub fn len(&self) -> usize {
        self.len as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Bit i set for element i.
    pub fn mask(&self) -> u8 {
        self.iter().fold(0, |m, i| m | (1 << i))
    }

    pub fn names(&self) -> Vec<&'static str> {
        self.iter().map(|i| ELEMENTS[i].name).collect()
    }

    /// The goal vector D4RL builds: zero except at the tasks' indices.
    pub fn goal(&self) -> [f64; GOAL_DIM] {
        let mut g = [0.0; GOAL_DIM];
        for i in self.iter() {
            let e = &ELEMENTS[i];
            for (&k, &v) in e.indices.iter().zip(e.goal) {
                g[k] = v;
            }
        }
        g
    }

    /// The default task set of an env id.
    pub fn for_id(id: &str) -> Result<Self> {
        match id {
            "kitchen-complete-v0" | "kitchen-partial-v0" => Self::from_names(&COMPLETE_TASKS),
            "kitchen-mixed-v0" => Self::from_names(&MIXED_TASKS),
            other => Err(Error::invalid(format!("unknown kitchen env '{other}' (offered: {})", ENV_IDS.join(", ")))),
        }
    }
}

/// Which parts of the observation get D4RL's noise.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObsNoise {
    Off,
    Robot,
    /// Robot and objects, as D4RL.
    Full,
}

/// The parsed config.
#[derive(Clone, Debug)]
struct Config {
    tasks: TaskSet,
    noise: ObsNoise,
    max_steps: u32,
    keyframe_reset: bool,
}

fn canonical_id(id: &str) -> Result<&'static str> {
    ENV_IDS
        .iter()
        .copied()
        .find(|&k| k == id)
        .ok_or_else(|| Error::invalid(format!("unknown kitchen env '{id}' (offered: {})", ENV_IDS.join(", "))))
}

fn parse_config(id: &str, config: &Value) -> Result<Config> {
    let mut c =
        Config { tasks: TaskSet::for_id(id)?, noise: ObsNoise::Full, max_steps: MAX_STEPS, keyframe_reset: false };
    let Some(map) = augur_mujoco::config::object(config)? else {
        return Ok(c);
    };
    for (key, value) in map {
        match key.as_str() {
            "obs_noise" => {
                c.noise = match value {
                    Value::Bool(true) => ObsNoise::Full,
                    Value::Bool(false) => ObsNoise::Off,
                    Value::String(s) if s == "robot" => ObsNoise::Robot,
                    other => {
                        return Err(Error::invalid(format!(
                            "config 'obs_noise' must be true, false or \"robot\", got {other}"
                        )));
                    }
                }
            }
            "tasks" => c.tasks = TaskSet::from_json(value, "config 'tasks'")?,
            "max_steps" => c.max_steps = augur_mujoco::config::max_steps(value)?,
            "init_qpos" => {
                c.keyframe_reset = match value.as_str() {
                    Some("d4rl") => false,
                    Some("keyframe") => true,
                    _ => {
                        return Err(Error::invalid(format!(
                            "config 'init_qpos' must be \"d4rl\" or \"keyframe\", got {value}"
                        )));
                    }
                }
            }
            "assets_dir" => augur_mujoco::config::assets_dir(value)?,
            other => {
                return Err(augur_mujoco::config::unknown_key(
                    other,
                    &["obs_noise", "tasks", "max_steps", "init_qpos", "assets_dir"],
                ));
            }
        }
    }
    Ok(c)
}

/// The path of the model file for this config.
pub fn model_path(config: &Value) -> Result<PathBuf> {
    Ok(augur_mujoco::assets::find(config, "kitchen_franka")?.join(MODEL_FILE))
}

fn load_from(path: &Path) -> Result<MjModel> {
    MjModel::from_xml(path).map_err(|e| Error::failed(format!("loading the kitchen model {}: {e}", path.display())))
}

/// The exact MuJoCo model the env `id` steps (a fresh copy), for raw `mj_step` benchmarks: one
/// env step is [`FRAME_SKIP`] `mj_step`s of it.
pub fn load_model(id: &str, config: &Value) -> Result<MjModel> {
    canonical_id(id)?;
    parse_config(id, config)?;
    load_from(&model_path(config)?)
}

/// Models are compiled once per file per process and shared read-only by instances.
fn shared_model(path: PathBuf) -> Result<Arc<MjModel>> {
    static CACHE: Mutex<Vec<(PathBuf, Arc<MjModel>)>> = Mutex::new(Vec::new());
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, m)) = cache.iter().find(|(p, _)| *p == path) {
        return Ok(m.clone());
    }
    let m = Arc::new(load_from(&path)?);
    check_layout(&m)?;
    cache.push((path, m.clone()));
    Ok(m)
}

/// The env relies on this layout (D4RL `kitchen_multitask_v0.py`): 30 qpos, 9 position actuators on joints 0..8.
fn check_layout(m: &MjModel) -> Result<()> {
    let f = m.ffi();
    if (f.nq, f.nv, f.nu) != (30, 29, 9) {
        return Err(Error::failed(format!(
            "kitchen model has nq {} nv {} nu {}, expected 30, 29, 9",
            f.nq, f.nv, f.nu
        )));
    }
    for (i, t) in m.actuator_trnid().iter().enumerate() {
        if t[0] != i as i32 || m.jnt_qposadr()[i] != i as i32 {
            return Err(Error::failed(format!("kitchen model: actuator {i} does not drive qpos[{i}]")));
        }
    }
    if f.nkey < 1 {
        return Err(Error::failed("kitchen model has no keyframe"));
    }
    Ok(())
}

/// The FrankaKitchen env. [`KitchenEnv::new`] builds it ready to step (as after `reset(0, {})`).
pub struct KitchenEnv {
    id: &'static str,
    data: MjData<Arc<MjModel>>,
    config: Config,
    tasks: TaskSet,
    /// Bit i: element i completed this episode.
    completed: u8,
    goal: [f64; GOAL_DIM],
    /// The last observation's qpos part (noise included): the integration base and the reward input.
    observed: [f64; 30],
    steps: u32,
    rng: Rng,
    reset_qpos: [f64; 30],
    /// Seconds per env step (FRAME_SKIP × the model's timestep).
    dt: f64,
    state_buf: Vec<f64>,
}

impl KitchenEnv {
    /// Builds env `id` (one of [`ENV_IDS`]) from a JSON config (`{}`/`null` for the defaults; see
    /// the crate docs for the keys). Unknown keys are an error.
    pub fn new(id: &str, config: &Value) -> Result<Self> {
        let id = canonical_id(id)?;
        let config_parsed = parse_config(id, config)?;
        let model = shared_model(model_path(config)?)?;
        let dt = model.ffi().opt.timestep * FRAME_SKIP as f64;
        let reset_qpos: [f64; 30] = if config_parsed.keyframe_reset {
            model.key_qpos()[..30].try_into().map_err(|_| Error::failed("kitchen keyframe has the wrong size"))?
        } else {
            D4RL_INIT_QPOS
        };
        let n = model.state_size(MJ_STATE_SPEC);
        let data = MjData::try_new(model).map_err(|e| Error::failed(format!("allocating MuJoCo data: {e}")))?;
        let tasks = config_parsed.tasks;
        let mut env = Self {
            id,
            data,
            config: config_parsed,
            tasks,
            completed: 0,
            goal: tasks.goal(),
            observed: [0.0; 30],
            steps: 0,
            rng: Rng::new(0),
            reset_qpos,
            dt,
            state_buf: vec![0.0; n],
        };
        env.reset(0, &Value::Null, &mut [0.0; OBS_DIM])?;
        Ok(env)
    }

    pub fn id(&self) -> &'static str {
        self.id
    }

    /// The compiled MuJoCo model.
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    /// The simulator's true qpos (30).
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    /// The qpos part of the last observation (noise included).
    pub fn observed_qpos(&self) -> &[f64; 30] {
        &self.observed
    }

    pub fn steps(&self) -> u32 {
        self.steps
    }

    pub fn max_steps(&self) -> u32 {
        self.config.max_steps
    }

    /// The active task set.
    pub fn tasks(&self) -> TaskSet {
        self.tasks
    }

    /// Names of the active tasks completed so far, in task order.
    pub fn completed_tasks(&self) -> Vec<&'static str> {
        self.tasks.iter().filter(|&i| self.completed & (1 << i) != 0).map(|i| ELEMENTS[i].name).collect()
    }

    /// Completed active tasks (= the episode's return so far).
    pub fn num_completed(&self) -> usize {
        (self.completed & self.tasks.mask()).count_ones() as usize
    }

    /// Score in percent: completed / active tasks × 100.
    pub fn score(&self) -> f64 {
        100.0 * self.num_completed() as f64 / self.tasks.len() as f64
    }

    /// L2 distance of element `i` (index into [`ELEMENTS`]) from its goal in the last observation.
    pub fn element_distance(&self, i: usize) -> f64 {
        distance(&self.observed, &self.goal, &ELEMENTS[i])
    }

    /// Teleports the simulator to `qpos` (30 finite values), zeroes qvel and runs `mj_forward`;
    /// the stored observation becomes `qpos` exactly (no noise drawn). No task is judged until
    /// the next `step`. For tests and for replaying dataset states.
    pub fn set_qpos(&mut self, qpos: &[f64]) -> Result<()> {
        expect_len("qpos", qpos.len(), 30)?;
        if let Some(i) = qpos.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(format!("qpos[{i}] is {}", qpos[i])));
        }
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().fill(0.0);
        self.data.forward();
        self.observed.copy_from_slice(qpos);
        Ok(())
    }

    /// Writes the current observation (the stored observed qpos and the goal).
    pub fn observation(&self, obs: &mut [f32]) -> Result<()> {
        expect_len("observation buffer", obs.len(), OBS_DIM)?;
        self.write_obs(obs);
        Ok(())
    }

    fn write_obs(&self, obs: &mut [f32]) {
        for (o, &v) in obs[..30].iter_mut().zip(&self.observed) {
            *o = v as f32;
        }
        for (o, &v) in obs[30..].iter_mut().zip(&self.goal) {
            *o = v as f32;
        }
    }

    /// Reads the simulator into `observed`, adding D4RL's noise.
    fn observe(&mut self) -> Result<()> {
        let q = self.data.qpos();
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(Error::failed(format!("the simulation diverged (qpos[{i}] is {})", q[i])));
        }
        self.observed.copy_from_slice(&q[..30]);
        let noisy = match self.config.noise {
            ObsNoise::Off => 0,
            ObsNoise::Robot => N_ROBOT,
            ObsNoise::Full => 30,
        };
        for (o, amp) in self.observed[..noisy].iter_mut().zip(POS_NOISE_AMP) {
            *o += ROBOT_NOISE_RATIO * amp * self.rng.uniform(-1.0, 1.0);
        }
        Ok(())
    }

    /// Marks newly completed active tasks; returns how many.
    fn judge(&mut self) -> u32 {
        let mut newly = 0u8;
        for i in self.tasks.iter() {
            if self.completed & (1 << i) == 0 && self.element_distance(i) < BONUS_THRESH {
                newly |= 1 << i;
            }
        }
        self.completed |= newly;
        newly.count_ones()
    }

    fn all_done(&self) -> bool {
        let m = self.tasks.mask();
        self.completed & m == m
    }

    fn end_info(&self) -> Value {
        json!({
            "tasks": self.tasks.names(),
            "completed": self.completed_tasks(),
            "tasks_completed": self.num_completed(),
            "score": self.score(),
            "success": self.all_done(),
        })
    }

    /// Bar fraction for element i: 1 at the threshold, 0 at (or beyond) the distance the D4RL
    /// reset pose has from the current goal.
    fn progress(&self, i: usize) -> f64 {
        if self.completed & (1 << i) != 0 {
            return 1.0;
        }
        let e = &ELEMENTS[i];
        let d = self.element_distance(i);
        let d0 = distance(&D4RL_INIT_QPOS, &self.goal, e);
        if d0 <= BONUS_THRESH {
            return if d < BONUS_THRESH { 1.0 } else { 0.0 };
        }
        ((d0 - d) / (d0 - BONUS_THRESH)).clamp(0.0, 1.0)
    }
}

fn distance(q: &[f64; 30], goal: &[f64; GOAL_DIM], e: &Element) -> f64 {
    e.indices.iter().map(|&k| (q[k] - goal[k]).powi(2)).sum::<f64>().sqrt()
}

/// A goal vector's length and range (finite, within D4RL's ±8 observation box).
fn check_goal(goal: &[f32]) -> Result<()> {
    expect_len("goal", goal.len(), GOAL_DIM)?;
    if let Some(i) = goal.iter().position(|g| !(g.is_finite() && g.abs() <= OBS_BOUND)) {
        return Err(Error::invalid(format!("goal[{i}] = {} is outside ±{OBS_BOUND}", goal[i])));
    }
    Ok(())
}

impl Env for KitchenEnv {
    fn spec(&self) -> EnvSpec {
        let timestep = self.model().ffi().opt.timestep;
        let elements: Vec<Value> = ELEMENTS
            .iter()
            .map(|e| json!({"name": e.name, "indices": e.indices, "obs_goal_indices": e.indices.iter().map(|k| k + 30).collect::<Vec<_>>(), "goal": e.goal}))
            .collect();
        let dataset = match self.id {
            "kitchen-complete-v0" => "mini_kitchen_microwave_kettle_light_slider-v0.hdf5",
            "kitchen-partial-v0" => "kitchen_microwave_kettle_light_slider-v0.hdf5",
            _ => "kitchen_microwave_kettle_bottomburner_light-v0.hdf5",
        };
        EnvSpec {
            id: self.id.into(),
            observation: BoxSpace::uniform(OBS_DIM, -OBS_BOUND, OBS_BOUND),
            action: BoxSpace::uniform(ACT_DIM, -1.0, 1.0),
            goal: BoxSpace::uniform(GOAL_DIM, -OBS_BOUND, OBS_BOUND),
            max_steps: self.config.max_steps,
            dt: timestep * FRAME_SKIP as f64,
            success: SuccessMetric {
                kind: "tasks_completed".into(),
                threshold: Some(BONUS_THRESH),
                score: "tasks completed ÷ active tasks × 100 (D4RL: return / 4 × 100, return = tasks completed, each counted once; ref_min 0, ref_max 4)".into(),
            },
            position_indices: vec![],
            state: true,
            render_text: true,
            extra: json!({
                "tasks": self.config.tasks.names(),
                "elements": elements,
                "threshold": BONUS_THRESH,
                "goal_vector": self.config.tasks.goal(),
                "observation": "obs[0:9] robot qpos (7 arm joints, 2 fingers), obs[9:30] object qpos, obs[30:60] goal (zero except at the active tasks' indices + 30); noisy, no velocities",
                "action": "9 joint-velocity commands in [-1, 1], ×2 rad/s (m/s for fingers), integrated from the last observed qpos over dt and sent to position servos",
                "qpos_layout": "0-6 panda joints 1-7; 7-8 fingers; 9/11/13/15 knob joints 1-4; 10/12/14/16 burner joints 1-4; 17 light switch; 18 light; 19 slide door; 20-21 hinge doors; 22 microwave; 23-29 kettle free joint (x, y, z, qw, qx, qy, qz)",
                "reward": "number of active tasks newly completed on this step (distance over the element's indices < threshold); terminated when all are complete",
                "info": "step returns info only on the step that ends the episode: {tasks, completed, tasks_completed, score, success}",
                "reset_options": { "tasks": format!("a non-empty array of distinct task names: {}", element_names()), "goal": "30 numbers within ±8 replacing the tasks' goal vector (obs[30:60])" },
                "obs_noise": match self.config.noise { ObsNoise::Off => "off", ObsNoise::Robot => "robot", ObsNoise::Full => "robot and objects (D4RL)" },
                "noise_ratio": ROBOT_NOISE_RATIO,
                "pos_noise_amp": POS_NOISE_AMP,
                "robot_pos_bounds": ROBOT_POS_BOUNDS,
                "action_scale": ACTION_SCALE,
                "velocity_limit": VELOCITY_LIMIT,
                "init_qpos": if self.config.keyframe_reset { "model keyframe" } else { "D4RL kitchen_multitask_v0.py init_qpos" },
                "reset_qpos": self.reset_qpos,
                "timestep": timestep,
                "frame_skip": FRAME_SKIP,
                "dataset": format!("http://rail.eecs.berkeley.edu/datasets/offline_rl/kitchen/{dataset}"),
                "model": "gymnasium-robotics 1.4.2 kitchen_assets/kitchen_env_model.xml",
                "mujoco_version": mujoco_rs::mujoco_version(),
            }),
            // The released PCDT code trains on the 30 qpos dims with every non-task object's zeroed
            // (its sequence.py), not on the 60-D observation.
            training_goal: Some(TrainingGoal::Masked { dim: 30, keep: TRAINING_GOAL_KEEP.to_vec() }),
        }
    }

    fn reset(&mut self, seed: u64, options: &Value, obs: &mut [f32]) -> Result<Value> {
        expect_len("observation buffer", obs.len(), OBS_DIM)?;
        let tasks = match options {
            Value::Null => self.config.tasks,
            Value::Object(map) => {
                if let Some(key) = map.keys().find(|k| *k != "tasks" && *k != "goal") {
                    return Err(Error::invalid(format!("unknown reset option '{key}' (known: tasks, goal)")));
                }
                match map.get("tasks") {
                    Some(v) => TaskSet::from_json(v, "reset option 'tasks'")?,
                    None => self.config.tasks,
                }
            }
            other => {
                return Err(Error::invalid(format!("reset options must be a JSON object, got {other}")));
            }
        };
        // A goal of the caller's (an in-distribution state, say) in place of the tasks' one,
        // checked before anything changes; completion compares against it.
        let goal = match options.get("goal") {
            None => None,
            Some(g) => {
                let bad =
                    || Error::invalid(format!("reset option 'goal' must be an array of {GOAL_DIM} numbers, got {g}"));
                let values: Vec<f32> = g
                    .as_array()
                    .ok_or_else(bad)?
                    .iter()
                    .map(|v| v.as_f64().map(|x| x as f32).ok_or_else(bad))
                    .collect::<Result<_>>()?;
                check_goal(&values).map_err(|e| e.prefixed("reset option 'goal'"))?;
                Some(values)
            }
        };
        self.data.reset();
        self.data.qpos_mut().copy_from_slice(&self.reset_qpos);
        self.data.qvel_mut().fill(0.0);
        self.data.forward();
        self.rng = Rng::new(seed);
        self.tasks = tasks;
        self.completed = 0;
        self.goal = tasks.goal();
        if let Some(g) = &goal {
            self.set_goal(g)?;
        }
        self.steps = 0;
        self.observe()?;
        self.write_obs(obs);
        Ok(json!({ "tasks": tasks.names(), "goal": self.goal, "seed": seed }))
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Step> {
        expect_len("action", action.len(), ACT_DIM)?;
        expect_len("observation buffer", obs.len(), OBS_DIM)?;
        if let Some(i) = action.iter().position(|a| !a.is_finite()) {
            return Err(Error::invalid(format!("action[{i}] is {}", action[i])));
        }
        let dt = self.dt;
        {
            let ctrl = self.data.ctrl_mut();
            for i in 0..N_ROBOT {
                let v = (action[i].clamp(-1.0, 1.0) as f64 * ACTION_SCALE).clamp(-VELOCITY_LIMIT, VELOCITY_LIMIT);
                let [lo, hi] = ROBOT_POS_BOUNDS[i];
                ctrl[i] = (self.observed[i] + v * dt).clamp(lo, hi);
            }
        }
        for _ in 0..FRAME_SKIP {
            self.data.step();
        }
        self.steps = self.steps.saturating_add(1);
        self.observe()?;
        self.write_obs(obs);
        let newly = self.judge();
        let terminated = self.all_done();
        let truncated = !terminated && self.steps >= self.config.max_steps;
        Ok(Step {
            reward: newly as f64,
            terminated,
            truncated,
            info: (terminated || truncated).then(|| self.end_info()),
        })
    }

    fn set_goal(&mut self, goal: &[f32]) -> Result<()> {
        check_goal(goal)?;
        for (d, &g) in self.goal.iter_mut().zip(goal) {
            *d = g as f64;
        }
        Ok(())
    }

    fn goal(&self, out: &mut [f32]) -> Result<()> {
        expect_len("goal buffer", out.len(), GOAL_DIM)?;
        for (o, &g) in out.iter_mut().zip(&self.goal) {
            *o = g as f32;
        }
        Ok(())
    }

    /// `StateWriter` payload, magic `"AKIT"`, version 1: steps u32; task count u32 and one u32
    /// element index per task; completed mask u32; goal f64×30; observed qpos f64×30; RNG;
    /// MuJoCo state spec u32 (`mjSTATE_INTEGRATION`); MuJoCo state f64s.
    fn state(&self) -> Result<Vec<u8>> {
        let n = self.model().state_size(MJ_STATE_SPEC);
        let mut mj = vec![0.0f64; n];
        self.data
            .try_read_state_into(MJ_STATE_SPEC, &mut mj)
            .map_err(|e| Error::failed(format!("reading the MuJoCo state: {e}")))?;
        let mut w = StateWriter::new(STATE_MAGIC, STATE_VERSION);
        w.u32(self.steps).u32(self.tasks.len() as u32);
        for i in self.tasks.iter() {
            w.u32(i as u32);
        }
        w.u32(self.completed as u32).f64s(&self.goal).f64s(&self.observed).rng(&self.rng).u32(MJ_STATE_SPEC).f64s(&mj);
        Ok(w.finish())
    }

    fn set_state(&mut self, state: &[u8]) -> Result<()> {
        let mut r = StateReader::new(state, "kitchen", STATE_MAGIC, STATE_VERSION)?;
        let steps = r.u32("steps")?;
        let ntasks = r.u32("task count")? as usize;
        if !(1..=ELEMENTS.len()).contains(&ntasks) {
            return Err(Error::invalid(format!("kitchen state: {ntasks} tasks, expected 1 to {}", ELEMENTS.len())));
        }
        let mut tasks = TaskSet { order: [0; 7], len: 0 };
        for _ in 0..ntasks {
            let i = r.u32("task")? as usize;
            if i >= ELEMENTS.len() {
                return Err(Error::invalid(format!("kitchen state: task index {i} is out of range")));
            }
            tasks.push(i).map_err(|e| e.prefixed("kitchen state"))?;
        }
        let completed = r.u32("completed")?;
        if completed & !(tasks.mask() as u32) != 0 {
            return Err(Error::invalid(format!("kitchen state: completed mask {completed:#x} names inactive tasks")));
        }
        let goal = r.f64s("goal", GOAL_DIM)?;
        if goal.iter().any(|g| g.abs() > OBS_BOUND as f64) {
            return Err(Error::invalid(format!("kitchen state: a goal value is outside ±{OBS_BOUND}")));
        }
        let observed = r.f64s("observed qpos", 30)?;
        let rng = r.rng("rng")?;
        let spec = r.u32("MuJoCo state spec")?;
        if spec != MJ_STATE_SPEC {
            return Err(Error::invalid(format!(
                "kitchen state: MuJoCo components {spec:#x}, expected {MJ_STATE_SPEC:#x}"
            )));
        }
        let mj = r.f64s("MuJoCo state", self.model().state_size(MJ_STATE_SPEC))?;
        r.finish()?;
        self.state_buf.copy_from_slice(&mj);
        self.data
            .set_state(&self.state_buf, MJ_STATE_SPEC)
            .map_err(|e| Error::invalid(format!("restoring the MuJoCo state: {e}")))?;
        self.steps = steps;
        self.tasks = tasks;
        self.completed = completed as u8;
        self.goal.copy_from_slice(&goal);
        self.observed.copy_from_slice(&observed);
        self.rng = rng;
        Ok(())
    }

    /// A text panel (overlay points are ignored: nothing in the observation is a world position):
    /// a header (id, step/limit, return/active tasks), one line per active task (`[x]` done or
    /// `[ ]`, name, a progress bar from the reset distance to the threshold, the distance), the 7
    /// arm joints and the 2 finger positions. Cut to `cols × rows`.
    fn render_text(&self, cols: u32, rows: u32, _overlay: &[AugurOverlayPoint]) -> Result<String> {
        let mut cv = Canvas::new(cols, rows);
        let w = cv.cols();
        let header = format!(
            "{} t {}/{} return {}/{}",
            self.id,
            self.steps,
            self.config.max_steps,
            self.num_completed(),
            self.tasks.len()
        );
        cv.text(0, 0, &header);
        let mut row = 1;
        // "[x] " + 13-char name + " " + bar + " d=0.00"/"  done "
        let bar_w = w.saturating_sub(4 + 14 + 7).min(24);
        for i in self.tasks.iter() {
            let done = self.completed & (1 << i) != 0;
            let tail =
                if done { "  done".to_string() } else { format!(" d={:.2}", self.element_distance(i).min(99.0)) };
            let bar = canvas::bar(self.progress(i), bar_w);
            let sep = if bar.is_empty() { "" } else { " " };
            let line = format!("{} {:<13}{sep}{bar}{tail}", if done { "[x]" } else { "[ ]" }, ELEMENTS[i].name);
            cv.text(0, row, &line);
            row += 1;
        }
        let q = self.data.qpos();
        let arm: Vec<String> = q[..7].iter().map(|v| format!("{v:+.2}")).collect();
        cv.text(0, row, &format!("arm  {}", arm.join(" ")));
        cv.text(0, row + 1, &format!("grip {:.3} {:.3}   threshold {BONUS_THRESH}", q[7], q[8]));
        Ok(cv.render())
    }
}

/// The registration `export_plugin!` uses; also handy for hosts that link the crate.
pub fn create(id: &str, config: &Value) -> Result<Box<dyn Env>> {
    Ok(Box::new(KitchenEnv::new(id, config)?))
}

augur_plugin::export_plugin! {
    name: "kitchen",
    version: env!("CARGO_PKG_VERSION"),
    envs: [
        EnvRegistration::new(
            "kitchen-complete-v0",
            "D4RL FrankaKitchen v0 (complete data): Franka arm brings microwave, kettle, light switch and slide cabinet to their goals",
            create,
        )
        .with_demonstrator(&collection::REGISTRATION),
        EnvRegistration::new(
            "kitchen-partial-v0",
            "D4RL FrankaKitchen v0 (partial data): Franka arm brings microwave, kettle, light switch and slide cabinet to their goals",
            create,
        )
        .with_demonstrator(&collection::REGISTRATION),
        EnvRegistration::new(
            "kitchen-mixed-v0",
            "D4RL FrankaKitchen v0 (mixed data): Franka arm brings microwave, kettle, bottom burner and light switch to their goals",
            create,
        )
        .with_demonstrator(&collection::REGISTRATION),
    ],
    models: [],
}

#[cfg(test)]
mod tests;

pub mod collection;
pub mod demo;
#[cfg(test)]
mod demo_tests;
