//! `sawyer-reach-v0`: a simulated Rethink Sawyer arm reaching 3-D goals with its end effector,
//! the analogue of the paper's physical Sawyer reaching task (paper §V, Fig. 7).
//!
//! **Model**. metaworld 3.1.1's `sawyer_xyz/sawyer_reach_v3.xml` (the `xyz_base`
//! Sawyer with its two-finger gripper, on metaworld's table scene), found with
//! `augur_mujoco::assets::find(config, "metaworld")`. It is parsed with `MjSpec::from_xml` (so
//! the includes and meshes resolve exactly as `MjModel::from_xml` would), the reach task's loose
//! puck (`obj`, a free-jointed cylinder that reaching never needs and the fingers could knock
//! about) is deleted, and the spec is compiled. The mocap weld is then given an identity relative
//! pose (anchor 0, relpose 0 / unit quaternion, torquescale 1), as metaworld's
//! `reset_mocap_welds` does, so the `hand` body follows the `mocap` body's pose. Everything else
//! is the vendored model untouched: timestep 0.0025 s, Newton solver, elliptic cones, 7 arm
//! joints + 2 finger slides (nq = nv = 9), the two finger position actuators (held at
//! metaworld's reset command, open: `ctrl = [-1, 1]`), and the mocap-welded hand.
//!
//! **End effector.** metaworld's `tcp_center`: the midpoint of the `rightEndEffector` and
//! `leftEndEffector` sites (the finger-pad tips), about 4.9 cm below the hand body. Its position
//! is read after the kinematics of the post-step state (not the stale pre-integration values
//! `mj_step` leaves behind).
//!
//! **Initial position.** From `qpos0`, the mocap is put at metaworld reach-v3's `hand_init`
//! (0, 0.6, 0.2) with the gripper's downward orientation (quaternion (1, 0, 1, 0)/√2) and the
//! arm is simulated for [`HOME_SETTLE_STEPS`] physics steps (10 s), after which it is at rest
//! (joint speeds about 6e-5 rad/s). That MuJoCo state (time reset to 0) is computed once per process
//! and restored by every reset, so every episode starts from the same arm configuration with the
//! end effector at about (0.002, 0.599, 0.151) ([`Shared::initial_ee`]).
//!
//! **Control.** An action is an end-effector translation (Δx, Δy, Δz) ∈ [−1, 1]³, scaled by
//! [`ACTION_SCALE`] = 0.05 m: the mocap target moves by `0.05 · clip(a, −1, 1)` and is clipped
//! to the mocap box (the workspace box shifted by the hand → end-effector offset measured at the
//! initial position), then [`FRAME_SKIP`] = 20 physics steps run, so `dt` = 0.05 s (20 Hz).
//! Why not metaworld's 1/100 and frame_skip 5: from the initial position the farthest corner of
//! the goal region is 0.35 m away (0.30 m of it along y), which needs ≥ 30 steps at 1 cm per
//! step, more than the paper's 20-step episode. At 5 cm per step a proportional controller
//! reaches any goal of the region in at most 7 steps. 5 cm per 12.5 ms (metaworld's control
//! period) would ask the arm for 4 m/s, which it cannot track (the weld pulls it into
//! oscillation); 20 physics steps per control step (1 m/s at most per axis, close to the real
//! Sawyer's end-effector speed) track well: a proportional controller ends within about 1 mm
//! of every goal of the region.
//!
//! **Task** (paper §V). Observation (6) = end-effector position (x, y, z) ++ its velocity, the finite
//! difference of the positions over the control step (0 right after a reset). Goal (3) = xyz,
//! sampled uniformly from the target region (−0.1, 0.8, 0.05)–(0.1, 0.9, 0.3) (reach-v3's
//! goal_low/high) by `Rng::new(seed)` at each reset. Reward 1 on every step that ends with
//! ‖EE − goal‖ < 0.05 m, else 0. Episodes never terminate early: they are truncated after
//! [`MAX_STEPS`] = 20 steps (the paper's fixed episode length), and an episode succeeds when the
//! end effector came within 0.05 m of the goal on any of its steps (normalised score = success
//! rate × 100).
//!
//! **Workspace.** Goals and starts must lie in the box [`WORKSPACE_LOW`]–[`WORKSPACE_HIGH`] =
//! (−0.2, 0.45, 0.04)–(0.2, 0.9, 0.35), which holds the goal region and the initial position and
//! where the arm reaches every point with the gripper pointing down, clear of the table and its
//! retaining walls (farther out, e.g. y 0.92 near the table, the arm runs out of reach). The mocap
//! target is clipped to that box shifted by the initial hand → end-effector offset and widened by
//! [`MOCAP_MARGIN`] (1 cm, since the offset varies a few mm with the arm's configuration). Under
//! full-speed motion the softly welded hand tilts a little, so the finger tips can swing up to
//! about 3 cm past the box; the observation space is the box widened by 10 cm.
//!
//! **Reset options**: `{"goal": [x, y, z]}` fixes the goal, `{"start": [x, y, z]}` starts the end
//! effector elsewhere (the data collector's hand-picked starts): from the initial state the mocap
//! glides there over [`START_MOVE_STEPS`] physics steps, holds for [`START_HOLD_STEPS`], then is
//! nudged by the remaining end-effector error [`START_CORRECTIONS`] times (each followed by
//! [`START_CORRECTION_STEPS`] steps), leaving the arm at rest with the end effector within about
//! 2 mm of the start. Both points must lie in the workspace box (the goal space); other keys are
//! rejected, and a rejected reset changes nothing.
//!
//! **Info**: `step` returns `None` except on the step that ends the episode (truncation), which
//! returns `{"distance", "success", "steps"}`; `reset` returns
//! `{"distance", "success", "start", "goal", "seed"}`.

use augur_mujoco::canvas::overlay_char;
use augur_mujoco::{Canvas, Projection, StateReader, StateWriter};
use augur_plugin::abi::{AugurOverlayKind, AugurOverlayPoint};
use augur_plugin::serde_json::{Value, json};
use augur_plugin::{BoxSpace, Env, EnvRegistration, EnvSpec, Error, Result, Rng, Step, SuccessMetric};
use mujoco_rs::prelude::{MjData, MjModel, MjSpec, MjtEq, MjtObjBase, MjtState};
use mujoco_rs::wrappers::mj_editing::SpecObject;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// The env id this crate registers.
pub const ENV_ID: &str = "sawyer-reach-v0";
/// The scene, relative to the metaworld assets folder.
pub const SCENE: &str = "sawyer_xyz/sawyer_reach_v3.xml";
/// Physics steps per env step (the model's timestep is 0.0025 s, so `dt` = 0.05 s).
pub const FRAME_SKIP: usize = 20;
/// Default episode length (config key `max_steps` overrides it).
pub const MAX_STEPS: u32 = 20;
/// Metres of mocap motion per unit of action, per axis.
pub const ACTION_SCALE: f64 = 0.05;
/// Success radius around the goal, in metres (strict: `distance < GOAL_THRESHOLD`).
pub const GOAL_THRESHOLD: f64 = 0.05;
/// metaworld reach-v3's `hand_init`: the mocap position of the initial state.
pub const HAND_INIT: [f64; 3] = [0.0, 0.6, 0.2];
/// The mocap orientation (metaworld's `[1, 0, 1, 0]`, normalised): fingers pointing down.
pub const HAND_QUAT: [f64; 4] = [std::f64::consts::FRAC_1_SQRT_2, 0.0, std::f64::consts::FRAC_1_SQRT_2, 0.0];
/// The finger actuators' fixed command (metaworld's reset command: gripper open).
pub const GRIPPER_CTRL: [f64; 2] = [-1.0, 1.0];
/// The evaluation goal region (metaworld reach-v3 goal_low / goal_high).
pub const GOAL_LOW: [f64; 3] = [-0.1, 0.8, 0.05];
pub const GOAL_HIGH: [f64; 3] = [0.1, 0.9, 0.3];
/// The end-effector workspace: goals and starts must lie in it, and the mocap target is clipped
/// to it (shifted by the hand → end-effector offset, widened by [`MOCAP_MARGIN`]). Every point
/// of it is reachable with the gripper pointing down, clear of the table and its retaining walls.
pub const WORKSPACE_LOW: [f64; 3] = [-0.2, 0.45, 0.04];
pub const WORKSPACE_HIGH: [f64; 3] = [0.2, 0.9, 0.35];
/// The mocap box is the workspace shifted by the initial hand → end-effector offset and widened
/// by this much, so closed-loop control reaches the workspace's faces although the offset varies
/// a few mm with the arm's configuration (wrist tilt, weld sag).
pub const MOCAP_MARGIN: f64 = 0.01;
/// Physics steps that bring the arm from `qpos0` to rest at the initial position (10 s).
pub const HOME_SETTLE_STEPS: usize = 4000;
/// Physics steps over which the mocap glides to a `start` option, then steps it holds there.
pub const START_MOVE_STEPS: usize = 200;
pub const START_HOLD_STEPS: usize = 600;
/// After the hold, the mocap is nudged by the remaining end-effector error this many times,
/// each followed by [`START_CORRECTION_STEPS`] physics steps.
pub const START_CORRECTIONS: usize = 3;
pub const START_CORRECTION_STEPS: usize = 100;

/// Observation positions may leave the workspace box by tracking lag only; the spec's
/// observation box is the workspace widened by this much.
const OBS_MARGIN: f64 = 0.1;
/// MuJoCo state components saved by `state` (everything `mj_step` reads, warm start and mocap
/// included).
const MJ_STATE_SPEC: u32 = MjtState::mjSTATE_INTEGRATION as u32;
const STATE_MAGIC: [u8; 4] = *b"SAWR";
const STATE_VERSION: u32 = 1;

const OBS_DIM: usize = 6;
/// Overlay kinds `Canvas::overlay` draws; others are drawn as `?` beneath them.
const KNOWN_KINDS: [AugurOverlayKind; 4] =
    [AugurOverlayKind::TRAIL, AugurOverlayKind::PREDICTED, AugurOverlayKind::GOAL, AugurOverlayKind::CURSOR];
const ACT_DIM: usize = 3;
const GOAL_DIM: usize = 3;

/// Reads the config: `{}`/`null`, optional `max_steps` (positive integer) and `assets_dir`
/// (string, where the vendored assets live). Unknown keys are an error.
fn parse_config(config: &Value) -> Result<u32> {
    let mut max_steps = MAX_STEPS;
    for (key, value) in augur_mujoco::config::object(config)?.into_iter().flatten() {
        match key.as_str() {
            "max_steps" => max_steps = augur_mujoco::config::max_steps(value)?,
            "assets_dir" => augur_mujoco::config::assets_dir(value)?,
            other => return Err(augur_mujoco::config::unknown_key(other, &["max_steps", "assets_dir"])),
        }
    }
    Ok(max_steps)
}

fn check_id(id: &str) -> Result<()> {
    if id == ENV_ID { Ok(()) } else { Err(Error::invalid(format!("this plugin offers '{ENV_ID}', not '{id}'"))) }
}

fn scene_path(config: &Value) -> Result<PathBuf> {
    let path = augur_mujoco::assets::find(config, "metaworld")?.join(SCENE);
    if !path.is_file() {
        return Err(Error::failed(format!(
            "metaworld scene {} is missing; re-run plugins/vendor/vendor.sh",
            path.display()
        )));
    }
    Ok(path)
}

fn compile_scene(path: &Path) -> Result<MjModel> {
    let what = path.display();
    let mut spec = MjSpec::from_xml(path).map_err(|e| Error::failed(format!("parsing {what}: {e}")))?;
    let obj = spec.body_mut("obj").ok_or_else(|| Error::failed(format!("{what} has no body 'obj' to remove")))?;
    // SAFETY: the body is deleted once and no handle into the spec outlives this statement.
    unsafe { obj.delete() }.map_err(|e| Error::failed(format!("removing 'obj' from {what}: {e}")))?;
    let mut model = spec.compile().map_err(|e| Error::failed(format!("compiling {what}: {e}")))?;
    let welds: Vec<usize> =
        model.eq_type().iter().enumerate().filter(|(_, t)| **t == MjtEq::mjEQ_WELD).map(|(i, _)| i).collect();
    if welds.len() != 1 || model.ffi().nmocap != 1 {
        return Err(Error::failed(format!(
            "{what}: expected one mocap body and one weld, found {} and {}",
            model.ffi().nmocap,
            welds.len()
        )));
    }
    // Identity relative pose, as metaworld's reset_mocap_welds: anchor, relpos, relquat, torquescale.
    const WELD: [f64; 11] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    // SAFETY: only the numeric data of an existing weld is changed, to values MuJoCo accepts.
    unsafe { model.eq_data_mut()[welds[0]][..WELD.len()].copy_from_slice(&WELD) };
    Ok(model)
}

/// The exact model the env steps: metaworld's reach-v3 scene without the puck, with the mocap
/// weld at identity (see the crate docs). Step it [`FRAME_SKIP`] times per env step; the finger
/// actuators' `ctrl` is [`GRIPPER_CTRL`].
pub fn load_model(id: &str, config: &Value) -> Result<MjModel> {
    check_id(id)?;
    parse_config(config)?;
    compile_scene(&scene_path(config)?)
}

/// What every instance built from the same assets shares: the compiled model, the ids it needs
/// and the settled initial state.
pub struct Shared {
    model: Arc<MjModel>,
    right_site: usize,
    left_site: usize,
    /// `mj_getState(mjSTATE_INTEGRATION)` of the initial state, time 0.
    home: Vec<f64>,
    /// End-effector position of the initial state.
    initial_ee: [f64; 3],
    /// End effector minus mocap position in the initial state.
    ee_offset: [f64; 3],
    mocap_low: [f64; 3],
    mocap_high: [f64; 3],
}

impl Shared {
    fn build(path: &Path) -> Result<Self> {
        let model = Arc::new(compile_scene(path)?);
        let site = |name: &str| {
            model
                .name_to_id(MjtObjBase::mjOBJ_SITE, name)
                .ok_or_else(|| Error::failed(format!("the Sawyer model has no site '{name}'")))
        };
        let (right_site, left_site) = (site("rightEndEffector")?, site("leftEndEffector")?);
        if model.ffi().nu != 2 {
            return Err(Error::failed(format!(
                "the Sawyer model has {} actuators, expected the 2 finger actuators",
                model.ffi().nu
            )));
        }
        let mut data =
            MjData::try_new(model.clone()).map_err(|e| Error::failed(format!("allocating MuJoCo data: {e}")))?;
        data.reset();
        data.mocap_pos_mut()[0] = HAND_INIT;
        data.mocap_quat_mut()[0] = HAND_QUAT;
        data.ctrl_mut().copy_from_slice(&GRIPPER_CTRL);
        for _ in 0..HOME_SETTLE_STEPS {
            data.step();
        }
        data.forward();
        let speed = data.qvel().iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if !speed.is_finite() || speed > 1e-2 {
            return Err(Error::failed(format!(
                "the Sawyer arm did not settle at its initial position (joint speed {speed})"
            )));
        }
        let mut home = vec![0.0; model.state_size(MJ_STATE_SPEC)];
        data.try_read_state_into(MJ_STATE_SPEC, &mut home)
            .map_err(|e| Error::failed(format!("reading the MuJoCo state: {e}")))?;
        home[0] = 0.0; // mjSTATE_TIME comes first
        let initial_ee = tcp(&data, right_site, left_site);
        let mocap = data.mocap_pos()[0];
        let ee_offset = [initial_ee[0] - mocap[0], initial_ee[1] - mocap[1], initial_ee[2] - mocap[2]];
        let mocap_low = [0, 1, 2].map(|k| WORKSPACE_LOW[k] - ee_offset[k] - MOCAP_MARGIN);
        let mocap_high = [0, 1, 2].map(|k| WORKSPACE_HIGH[k] - ee_offset[k] + MOCAP_MARGIN);
        Ok(Self { model, right_site, left_site, home, initial_ee, ee_offset, mocap_low, mocap_high })
    }

    /// The compiled model.
    pub fn model(&self) -> &Arc<MjModel> {
        &self.model
    }

    /// End-effector position of the initial state.
    pub fn initial_ee(&self) -> [f64; 3] {
        self.initial_ee
    }

    /// End effector minus mocap position, measured in the initial state.
    pub fn ee_offset(&self) -> [f64; 3] {
        self.ee_offset
    }

    /// The box the mocap target is clipped to.
    pub fn mocap_box(&self) -> ([f64; 3], [f64; 3]) {
        (self.mocap_low, self.mocap_high)
    }
}

/// Models are compiled and settled once per process per scene file.
fn shared(config: &Value) -> Result<Arc<Shared>> {
    static CACHE: Mutex<Vec<(PathBuf, Arc<Shared>)>> = Mutex::new(Vec::new());
    let path = scene_path(config)?;
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, s)) = cache.iter().find(|(p, _)| *p == path) {
        return Ok(s.clone());
    }
    let s = Arc::new(Shared::build(&path)?);
    cache.push((path, s.clone()));
    Ok(s)
}

fn tcp(data: &MjData<Arc<MjModel>>, right: usize, left: usize) -> [f64; 3] {
    let (r, l) = (data.site_xpos()[right], data.site_xpos()[left]);
    [0, 1, 2].map(|k| r[k] + (l[k] - r[k]) / 2.0)
}

fn dist3(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Whether `p` is finite and inside the workspace box (with 1e-6 m of slack, so the box's faces
/// written as `f32` count as inside).
fn in_workspace(p: [f64; 3]) -> bool {
    (0..3).all(|k| p[k].is_finite() && p[k] >= WORKSPACE_LOW[k] - 1e-6 && p[k] <= WORKSPACE_HIGH[k] + 1e-6)
}

fn workspace_words() -> String {
    format!("inside the workspace box {WORKSPACE_LOW:?} to {WORKSPACE_HIGH:?}")
}

/// Reads an optional `[x, y, z]` option that must lie in the workspace box.
fn point_option(options: &Value, key: &str) -> Result<Option<[f64; 3]>> {
    let Some(v) = options.get(key) else {
        return Ok(None);
    };
    let bad = || {
        Error::invalid(format!("option '{key}' must be an array of 3 finite numbers {}, got {v}", workspace_words()))
    };
    let arr = v.as_array().filter(|a| a.len() == 3).ok_or_else(bad)?;
    let mut p = [0.0; 3];
    for (out, item) in p.iter_mut().zip(arr) {
        *out = item.as_f64().ok_or_else(bad)?;
    }
    if !in_workspace(p) {
        return Err(bad());
    }
    Ok(Some(p))
}

/// The Sawyer reaching env. Create it with [`SawyerEnv::new`]; it is ready to step at once (it
/// starts as after `reset(0, {})`).
pub struct SawyerEnv {
    shared: Arc<Shared>,
    data: MjData<Arc<MjModel>>,
    goal: [f32; 3],
    /// End-effector position now, and one control step ago (for the velocity).
    ee: [f64; 3],
    ee_prev: [f64; 3],
    steps: u32,
    max_steps: u32,
    /// Whether some step of this episode ended within the threshold of the goal.
    reached: bool,
    rng: Rng,
    /// Reused by `set_state`, sized to the MuJoCo state.
    state_buf: Vec<f64>,
}

impl SawyerEnv {
    /// Builds the env `id` (only [`ENV_ID`]) from a JSON config: `{}` (or `null`) for the
    /// defaults; keys `max_steps` (positive integer, default 20) and `assets_dir` (a folder
    /// holding `metaworld/`). Unknown keys are an error.
    pub fn new(id: &str, config: &Value) -> Result<Self> {
        check_id(id)?;
        let max_steps = parse_config(config)?;
        let shared = shared(config)?;
        let data =
            MjData::try_new(shared.model.clone()).map_err(|e| Error::failed(format!("allocating MuJoCo data: {e}")))?;
        let n = shared.home.len();
        let mut env = Self {
            shared,
            data,
            goal: [0.0; 3],
            ee: [0.0; 3],
            ee_prev: [0.0; 3],
            steps: 0,
            max_steps,
            reached: false,
            rng: Rng::new(0),
            state_buf: vec![0.0; n],
        };
        env.reset(0, &Value::Null, &mut [0.0; OBS_DIM])?;
        Ok(env)
    }

    /// The compiled MuJoCo model.
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    /// The model and initial state this instance shares with its siblings.
    pub fn shared(&self) -> &Shared {
        &self.shared
    }

    /// The MuJoCo data (read-only).
    pub fn data(&self) -> &MjData<Arc<MjModel>> {
        &self.data
    }

    /// End-effector position (m).
    pub fn ee_position(&self) -> [f64; 3] {
        self.ee
    }

    /// End-effector velocity over the last control step (m/s; 0 right after a reset).
    pub fn ee_velocity(&self) -> [f64; 3] {
        let dt = self.dt();
        [0, 1, 2].map(|k| (self.ee[k] - self.ee_prev[k]) / dt)
    }

    /// The mocap target's position (m).
    pub fn mocap_position(&self) -> [f64; 3] {
        self.data.mocap_pos()[0]
    }

    /// Steps taken since the last reset.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// Whether a step of this episode has ended within the threshold of the goal.
    pub fn reached(&self) -> bool {
        self.reached
    }

    /// Distance from the end effector to the goal.
    pub fn distance(&self) -> f64 {
        dist3(self.ee, self.goal.map(f64::from))
    }

    fn dt(&self) -> f64 {
        self.model().ffi().opt.timestep * FRAME_SKIP as f64
    }

    fn write_obs(&self, obs: &mut [f32]) {
        let v = self.ee_velocity();
        for k in 0..3 {
            obs[k] = self.ee[k] as f32;
            obs[3 + k] = v[k] as f32;
        }
    }

    fn current_tcp(&self) -> [f64; 3] {
        tcp(&self.data, self.shared.right_site, self.shared.left_site)
    }
}

fn check_len(what: &str, got: usize, want: usize) -> Result<()> {
    augur_plugin::expect_len(what, got, want)
}

impl Env for SawyerEnv {
    fn spec(&self) -> EnvSpec {
        let s = &self.shared;
        let timestep = self.model().ffi().opt.timestep;
        let pos_low = WORKSPACE_LOW.map(|v| Some((v - OBS_MARGIN) as f32));
        let pos_high = WORKSPACE_HIGH.map(|v| Some((v + OBS_MARGIN) as f32));
        EnvSpec {
            id: ENV_ID.into(),
            observation: BoxSpace {
                dim: OBS_DIM,
                low: pos_low.into_iter().chain([None; 3]).collect(),
                high: pos_high.into_iter().chain([None; 3]).collect(),
            },
            action: BoxSpace::uniform(ACT_DIM, -1.0, 1.0),
            goal: BoxSpace {
                dim: GOAL_DIM,
                low: WORKSPACE_LOW.iter().map(|&v| Some(v as f32)).collect(),
                high: WORKSPACE_HIGH.iter().map(|&v| Some(v as f32)).collect(),
            },
            max_steps: self.max_steps,
            dt: timestep * FRAME_SKIP as f64,
            success: SuccessMetric {
                kind: "goal_distance".into(),
                threshold: Some(GOAL_THRESHOLD),
                score: format!(
                    "success rate × 100: an episode succeeds when the end effector comes within {GOAL_THRESHOLD} m of the goal \
                     on any of its steps (episodes run their full length; none terminates early)"
                ),
            },
            position_indices: vec![0, 1, 2],
            state: true,
            render_text: true,
            extra: json!({
                "observation": ["ee_x", "ee_y", "ee_z", "ee_vx", "ee_vy", "ee_vz"],
                "action": ["dx", "dy", "dz"],
                "end_effector": "metaworld tcp_center: midpoint of the rightEndEffector and leftEndEffector sites (finger-pad tips)",
                "velocity": "finite difference of the end-effector position over the control step (dt); 0 after a reset",
                "goal_region": { "low": GOAL_LOW, "high": GOAL_HIGH },
                "workspace": { "low": WORKSPACE_LOW, "high": WORKSPACE_HIGH },
                "mocap_box": { "low": s.mocap_low, "high": s.mocap_high },
                "hand_init": HAND_INIT,
                "initial_ee": s.initial_ee,
                "ee_offset": s.ee_offset,
                "action_scale": ACTION_SCALE,
                "threshold": GOAL_THRESHOLD,
                "reward": "1 on every step that ends with the end effector closer than the threshold to the goal, else 0",
                "termination": "never; truncated after max_steps",
                "info": "step returns info only on the step that ends the episode: {distance, success, steps}; other steps return none",
                "reset_options": {
                    "goal": format!("[x, y, z] {}", workspace_words()),
                    "start": format!("[x, y, z] {}: the end effector glides there from the initial position and settles", workspace_words()),
                },
                "sampling": "goal uniform in goal_region (x, then y, then z) from Rng::new(seed); fixed initial arm state",
                "timestep": timestep,
                "frame_skip": FRAME_SKIP,
                "model": "metaworld 3.1.1 sawyer_xyz/sawyer_reach_v3.xml without body 'obj'; mocap weld at identity relative pose",
                "gripper_ctrl": GRIPPER_CTRL,
                "mujoco_version": mujoco_rs::mujoco_version(),
                "render_legend": { "@": "end effector", "G": "goal", "o": "goal radius", "_": "table top",
                    ".": "predicted", "*": "trail", "g": "overlay goal", "+": "cursor", "?": "other overlay" },
            }),
            training_goal: None,
        }
    }

    fn reset(&mut self, seed: u64, options: &Value, obs: &mut [f32]) -> Result<Value> {
        check_len("observation buffer", obs.len(), OBS_DIM)?;
        match options {
            Value::Null => {}
            Value::Object(map) => {
                if let Some(key) = map.keys().find(|k| *k != "start" && *k != "goal") {
                    return Err(Error::invalid(format!("unknown reset option '{key}' (known: start, goal)")));
                }
            }
            other => {
                return Err(Error::invalid(format!("reset options must be a JSON object, got {other}")));
            }
        }
        let start = point_option(options, "start")?;
        let goal_opt = point_option(options, "goal")?;

        let mut rng = Rng::new(seed);
        let goal = match goal_opt {
            Some(g) => g.map(|v| v as f32),
            None => [0, 1, 2].map(|k| rng.uniform(GOAL_LOW[k], GOAL_HIGH[k]) as f32),
        };

        self.data.reset();
        self.data
            .set_state(&self.shared.home, MJ_STATE_SPEC)
            .map_err(|e| Error::failed(format!("restoring the initial state: {e}")))?;
        if let Some(p) = start {
            let from = self.data.mocap_pos()[0];
            let off = self.shared.ee_offset;
            let to = [0, 1, 2].map(|k| (p[k] - off[k]).clamp(self.shared.mocap_low[k], self.shared.mocap_high[k]));
            for i in 1..=START_MOVE_STEPS {
                let f = i as f64 / START_MOVE_STEPS as f64;
                self.data.mocap_pos_mut()[0] = [0, 1, 2].map(|k| from[k] + f * (to[k] - from[k]));
                self.data.step();
            }
            for _ in 0..START_HOLD_STEPS {
                self.data.step();
            }
            // Close the loop on the remaining offset (weld sag, wrist tilt) a few times.
            for _ in 0..START_CORRECTIONS {
                self.data.kinematics();
                let ee = self.current_tcp();
                let m = &mut self.data.mocap_pos_mut()[0];
                for k in 0..3 {
                    m[k] = (m[k] + p[k] - ee[k]).clamp(self.shared.mocap_low[k], self.shared.mocap_high[k]);
                }
                for _ in 0..START_CORRECTION_STEPS {
                    self.data.step();
                }
            }
        }
        self.data.forward();
        let ee = self.current_tcp();
        if !ee.iter().all(|v| v.is_finite()) {
            return Err(Error::failed("the simulation diverged while settling the start"));
        }
        self.ee = ee;
        self.ee_prev = ee;
        self.goal = goal;
        self.steps = 0;
        self.reached = false;
        self.rng = rng;
        self.write_obs(obs);
        let d = self.distance();
        Ok(json!({ "distance": d, "success": false, "start": ee, "goal": goal, "seed": seed }))
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Step> {
        check_len("action", action.len(), ACT_DIM)?;
        check_len("observation buffer", obs.len(), OBS_DIM)?;
        if let Some(i) = action.iter().position(|a| !a.is_finite()) {
            return Err(Error::invalid(format!("action[{i}] is {}", action[i])));
        }
        let (lo, hi) = (self.shared.mocap_low, self.shared.mocap_high);
        {
            let m = &mut self.data.mocap_pos_mut()[0];
            for k in 0..3 {
                let a = action[k].clamp(-1.0, 1.0) as f64;
                m[k] = (m[k] + ACTION_SCALE * a).clamp(lo[k], hi[k]);
            }
        }
        for _ in 0..FRAME_SKIP {
            self.data.step();
        }
        // mj_step leaves the kinematics of the state before its last integration; refresh them.
        self.data.kinematics();
        let ee = self.current_tcp();
        if !ee.iter().all(|v| v.is_finite()) {
            return Err(Error::failed("the simulation diverged (non-finite end-effector position)"));
        }
        self.ee_prev = self.ee;
        self.ee = ee;
        self.steps = self.steps.saturating_add(1);
        self.write_obs(obs);
        let d = self.distance();
        let hit = d < GOAL_THRESHOLD;
        self.reached |= hit;
        let truncated = self.steps >= self.max_steps;
        Ok(Step {
            reward: if hit { 1.0 } else { 0.0 },
            terminated: false,
            truncated,
            info: truncated.then(|| json!({ "distance": d, "success": self.reached, "steps": self.steps })),
        })
    }

    fn set_goal(&mut self, goal: &[f32]) -> Result<()> {
        check_len("goal", goal.len(), GOAL_DIM)?;
        let g = [goal[0] as f64, goal[1] as f64, goal[2] as f64];
        if !in_workspace(g) {
            return Err(Error::invalid(format!("goal {goal:?} must be finite and {}", workspace_words())));
        }
        self.goal = [goal[0], goal[1], goal[2]];
        Ok(())
    }

    fn goal(&self, out: &mut [f32]) -> Result<()> {
        check_len("goal buffer", out.len(), GOAL_DIM)?;
        out.copy_from_slice(&self.goal);
        Ok(())
    }

    /// Layout (little-endian, `augur_mujoco::state`): `"SAWR"`, version `u32` (1), step count
    /// `u32`, reached `bool`, RNG 32 bytes, goal 3 × `f32`, end-effector position and previous
    /// position 3 × `f64` each, MuJoCo state spec `u32` (`mjSTATE_INTEGRATION`), then the
    /// `mj_getState` values (qpos, qvel, warm start, ctrl, mocap pose, ...).
    fn state(&self) -> Result<Vec<u8>> {
        let n = self.shared.home.len();
        let mut mj = vec![0.0f64; n];
        self.data
            .try_read_state_into(MJ_STATE_SPEC, &mut mj)
            .map_err(|e| Error::failed(format!("reading the MuJoCo state: {e}")))?;
        let mut w = StateWriter::new(STATE_MAGIC, STATE_VERSION);
        w.u32(self.steps)
            .bool(self.reached)
            .rng(&self.rng)
            .f32s(&self.goal)
            .f64s(&self.ee)
            .f64s(&self.ee_prev)
            .u32(MJ_STATE_SPEC)
            .f64s(&mj);
        Ok(w.finish())
    }

    fn set_state(&mut self, state: &[u8]) -> Result<()> {
        let mut r = StateReader::new(state, "sawyer", STATE_MAGIC, STATE_VERSION)?;
        let steps = r.u32("steps")?;
        let reached = r.bool("reached")?;
        let rng = r.rng("rng")?;
        let goal = r.f32s("goal", GOAL_DIM)?;
        let ee = r.f64s("ee", 3)?;
        let ee_prev = r.f64s("ee_prev", 3)?;
        let spec = r.u32("mujoco state spec")?;
        if spec != MJ_STATE_SPEC {
            return Err(Error::invalid(format!(
                "sawyer state: MuJoCo components {spec:#x}, expected {MJ_STATE_SPEC:#x}"
            )));
        }
        let mj = r.f64s("mujoco state", self.shared.home.len())?;
        r.finish()?;
        if !in_workspace([goal[0] as f64, goal[1] as f64, goal[2] as f64]) {
            return Err(Error::invalid(format!("sawyer state: goal {goal:?} is outside the workspace")));
        }
        self.state_buf.copy_from_slice(&mj);
        self.data
            .set_state(&self.state_buf, MJ_STATE_SPEC)
            .map_err(|e| Error::invalid(format!("restoring the MuJoCo state: {e}")))?;
        self.data.kinematics();
        self.steps = steps;
        self.reached = reached;
        self.rng = rng;
        self.goal = [goal[0], goal[1], goal[2]];
        self.ee = [ee[0], ee[1], ee[2]];
        self.ee_prev = [ee_prev[0], ee_prev[1], ee_prev[2]];
        Ok(())
    }

    /// A top view (x right, y up) and a side view (y right, z up) of the workspace, side by side
    /// or stacked, whichever draws larger, with a status line below. `@` end effector, `G` goal,
    /// `o` the goal's 5 cm radius (when it spans a few cells), `_` the table top (side view);
    /// overlay points (x, y, z) land at (x, y) and (y, z). Views are dropped when too small.
    fn render_text(&self, cols: u32, rows: u32, overlay: &[AugurOverlayPoint]) -> Result<String> {
        let mut cv = Canvas::new(cols, rows);
        let (w, h) = (cv.cols(), cv.rows());
        if w == 0 || h == 0 {
            return Ok(String::new());
        }
        let d = self.distance();
        let status = format!(
            "step {}/{}  dist {:.3} m{}  ee ({:.3}, {:.3}, {:.3})  goal ({:.3}, {:.3}, {:.3})",
            self.steps,
            self.max_steps,
            d,
            if self.reached { "  reached" } else { "" },
            self.ee[0],
            self.ee[1],
            self.ee[2],
            self.goal[0],
            self.goal[1],
            self.goal[2]
        );
        let draw_rows = h - 1;
        cv.text(0, draw_rows, &status);
        if draw_rows < 3 || w < 6 {
            return Ok(cv.render());
        }
        // World extents of the two views (the workspace with a margin).
        let (x0, x1) = (WORKSPACE_LOW[0] - 0.05, WORKSPACE_HIGH[0] + 0.05);
        let (y0, y1) = (WORKSPACE_LOW[1] - 0.05, WORKSPACE_HIGH[1] + 0.05);
        let (z0, z1) = (-0.02, WORKSPACE_HIGH[2] + 0.05);
        let views = [(x1 - x0, y1 - y0), (y1 - y0, z1 - z0)];
        // Scale (cells per metre) of a panel's interior; a panel gets a frame when it is at least 5×4.
        let inner = |pc: usize, pr: usize| {
            if pc >= 5 && pr >= 4 { (pc - 2, pr - 2) } else { (pc, pr) }
        };
        let scale = |pc: usize, pr: usize, (vw, vh): (f64, f64)| {
            let (c, r) = inner(pc, pr);
            (c as f64 / vw).min(2.0 * r as f64 / vh)
        };
        let side = views.map(|v| scale(w / 2, draw_rows, v)).into_iter().fold(f64::INFINITY, f64::min);
        let stack = views.map(|v| scale(w, draw_rows / 2, v)).into_iter().fold(f64::INFINITY, f64::min);
        let panels: [(usize, usize, usize, usize); 2] = if side >= stack {
            [(0, 0, w / 2, draw_rows), (w / 2, 0, w - w / 2, draw_rows)]
        } else {
            [(0, 0, w, draw_rows / 2), (0, draw_rows / 2, w, draw_rows - draw_rows / 2)]
        };
        let goal = self.goal.map(f64::from);
        let ee = [0, 1, 2].map(|k| self.ee[k].clamp([x0, y0, z0][k], [x1, y1, z1][k]));
        let cursors: Vec<AugurOverlayPoint> =
            overlay.iter().copied().filter(|p| p.kind == AugurOverlayKind::CURSOR).collect();
        let others: Vec<AugurOverlayPoint> =
            overlay.iter().copied().filter(|p| p.kind != AugurOverlayKind::CURSOR).collect();
        for (i, &(c0, r0, pc, pr)) in panels.iter().enumerate() {
            let framed = pc >= 5 && pr >= 4;
            let (ic, ir) = inner(pc, pr);
            let (ec, er) = if framed { (c0 + 1, r0 + 1) } else { (c0, r0) };
            if framed {
                cv.frame(c0, r0, pc, pr);
                cv.text(c0 + 1, r0, if i == 0 { "top x-y" } else { "side y-z" });
            }
            let (a, b, lo_a, hi_a, lo_b, hi_b) = if i == 0 { (0, 1, x0, x1, y0, y1) } else { (1, 2, y0, y1, z0, z1) };
            let proj = Projection::fit(lo_a, hi_a, lo_b, hi_b, ec, er, ic, ir);
            if i == 1 {
                // The table top, z = 0.
                let mut t = lo_a;
                let step = proj.cell_width().min(hi_a - lo_a) / 2.0;
                while t <= hi_a && step > 0.0 {
                    cv.plot(&proj, t, 0.0, '_');
                    t += step;
                }
            }
            if GOAL_THRESHOLD / proj.cell_width() >= 2.5 {
                for k in 0..48 {
                    let th = k as f64 * std::f64::consts::TAU / 48.0;
                    cv.plot(&proj, goal[a] + GOAL_THRESHOLD * th.cos(), goal[b] + GOAL_THRESHOLD * th.sin(), 'o');
                }
            }
            let axes: fn(&AugurOverlayPoint) -> (f64, f64) =
                if i == 0 { |p| (p.x as f64, p.y as f64) } else { |p| (p.y as f64, p.z as f64) };
            for p in others.iter().filter(|p| !KNOWN_KINDS.contains(&p.kind)) {
                let (u, v) = axes(p);
                cv.plot(&proj, u, v, overlay_char(p.kind));
            }
            cv.overlay(&proj, &others, axes);
            cv.plot(&proj, goal[a], goal[b], 'G');
            cv.plot(&proj, ee[a], ee[b], '@');
            for p in &cursors {
                let (u, v) = axes(p);
                cv.plot(&proj, u, v, overlay_char(p.kind));
            }
        }
        Ok(cv.render())
    }
}

/// The registration `export_plugin!` uses; also handy for hosts that link the crate.
pub fn create(id: &str, config: &Value) -> Result<Box<dyn Env>> {
    Ok(Box::new(SawyerEnv::new(id, config)?))
}

augur_plugin::export_plugin! {
    name: "sawyer",
    version: env!("CARGO_PKG_VERSION"),
    envs: [EnvRegistration::new(
        ENV_ID,
        "Sawyer arm (metaworld 3.1.1 model, mocap-driven end effector) reaching 3-D goals in 20 steps",
        create,
    )
    .with_demonstrator(&demonstrator::REGISTRATION)],
    models: [],
}

pub mod demonstrator;

#[cfg(test)]
mod tests;
