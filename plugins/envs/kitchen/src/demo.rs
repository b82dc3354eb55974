//! Scripted multi-task FrankaKitchen demonstrations (issue 6, "Collection: Kitchen").
//!
//! A [`Demonstrator`] turns observations of a [`KitchenEnv`](crate::KitchenEnv) into the env's
//! 9-D actions so that the arm performs a list of subtasks (microwave, kettle, light switch,
//! slide cabinet, bottom burner, top burner, hinge cabinet) one after another, in any order. The
//! collector (`augur collect`) drives it like a policy:
//!
//! ```ignore
//! let mut env = KitchenEnv::new("kitchen-mixed-v0", &json!({}))?;
//! let mut demo = Demonstrator::new(&json!({"action_noise": 0.1}))?;
//! let mut rng = Rng::new(seed);
//! let mut obs = [0f32; OBS_DIM];
//! env.reset(seed, &json!({}), &mut obs)?;
//! demo.begin_episode(&MIXED_TASKS, &obs, &mut rng)?;
//! loop {
//!     let a = demo.action(&obs, &mut rng);
//!     let s = env.step(&a, &mut obs)?;
//!     if s.terminated || s.truncated || demo.finished() { break; }
//! }
//! ```
//!
//! # Controller
//! The demonstrator holds its own kinematics copy of the kitchen model ([`crate::load_model`])
//! and an `MjData`. Every call to [`Demonstrator::action`]:
//! 1. writes the observed 30 qpos (robot 9 + objects 21, noise included: nothing else is
//!    observable) into that copy, zeroes qvel and runs `mj_forward`;
//! 2. reads the `end_effector` site's position `p` and frame `R`, and the 6×29 site Jacobian
//!    (`mj_jacSite`), of which the 7 arm columns are used;
//! 3. forms a Cartesian twist toward the current waypoint: `v = k_pos (p* − p)` (norm clipped to
//!    the waypoint's speed) and `ω = k_rot · ½ Σ_i R_i × R*_i` (norm clipped), plus a small
//!    integral term on the position error (it absorbs gravity sag and payloads);
//! 4. solves damped least squares `dq = Jᵀ (J Jᵀ + λ² I)⁻¹ [v; ω]`, adds a null-space pull toward
//!    the reset posture, and a gravity feed-forward `qfrc_bias / kp / dt` (the env's position
//!    servos hold `target = last observed qpos + v·dt`, so without it the arm sags every step);
//! 5. the fingers get `(g − q)/dt` for the waypoint's finger target `g` (0 closed … 0.04 open);
//! 6. converts to action units (÷ [`ACTION_SCALE`]), scales the 7 arm entries down together if
//!    one exceeds 1 (keeps the direction), adds action noise `N(0, action_noise²)` per entry from
//!    the caller's [`Rng`], and clips into `[−1, 1]`.
//!
//! # Subtask scripts
//! Each subtask is a short list of waypoints computed when it starts, relative to the object's
//! site in the kinematics copy (see [`SUBTASKS`]): approach in front of the handle/lever/knob,
//! move in, grasp or cage it, perform the motion (microwave and the hinge cabinet's right door:
//! follow the door's arc about its hinge while yawing the hand, re-grasping after each slip, then
//! for the cabinet retreat unyawed from the open door; kettle: grasp the handle with the fingers closing vertically,
//! lift, carry to the top-left burner, put down; light switch: sweep the lever to the left with
//! the closed fingers; slide cabinet: cage the handle and slide right; burners: grasp the knob bar
//! and roll the hand by ~1 rad), release and back off. A waypoint is done when the end effector
//! is within its tolerance (after a minimum number of steps, for grasps), or after its step
//! limit. A subtask ends when its waypoints are done or after its step budget; if a subtask's
//! element is already at its goal when it would start, it is skipped.
//!
//! # Status (measured, D4RL observation noise + action noise σ 0.1, from the reset pose)
//! Seeds 0–9: microwave 10/10 (71–113 steps), kettle 10/10, slide cabinet 10/10, light switch
//! 9/10, bottom burner 9/10 (82–111 steps). The D4RL order (microwave, kettle, light switch,
//! slide cabinet) completes 3 tasks in 280 steps in 7 of 10 episodes (at least the microwave in
//! all). Hinge cabinet: 20/20 from the reset pose at speeds 1 and 3 (106–159 steps: two pulls of
//! ~0.85 and ~0.3 rad); after another subtask, measured at speed 3 over 8 seeds: after the
//! microwave, top burner, light switch or slide cabinet 8/8, after the bottom burner 6/8, after
//! the kettle 4/8 (the hand sometimes fails to close around the bar).
//!
//! Notes. A closed-grip waypoint commands the fingers with −1 so the servo target saturates at 0
//! whatever the action noise (a proportional command left the noisy target near the finger and
//! the grip at a few N). The microwave's friction grasp of the 2 cm bar still slips after
//! ~0.2 rad, so the script is a ratchet: grasp, pull along the arc until the hand is
//! `DOOR_SLIP` from the handle, release, back off, and re-plan from the new door angle (about
//! three grasps). Arm limits include the actuators' ctrlrange.
//!
//! Success is judged by the env (`completed_tasks`: observed element qpos within
//! [`BONUS_THRESH`] of the goal); [`element_done`] applies the same rule to an observation.
//!
//! # Config (`Demonstrator::new`, a JSON object; unknown keys are an error)
//! `action_noise` (σ of the Gaussian action noise in action units, default 0.1), `speed` (scale of
//! all Cartesian speeds, default 1), `subtask_budget` (max steps per subtask, default 120),
//! `assets_dir` (passed to [`crate::load_model`]).

// The controller indexes joints, sites and gains in lockstep by joint number, as its equations do.
#![allow(clippy::needless_range_loop, clippy::collapsible_if)]

use crate::{ACT_DIM, ACTION_SCALE, BONUS_THRESH, ELEMENTS, FRAME_SKIP, N_ROBOT, OBS_DIM, TaskSet};
use augur_plugin::serde_json::{Value, json};
use augur_plugin::{Error, Result, Rng};
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use std::sync::Arc;

type V3 = [f64; 3];
/// Row-major 3×3 rotation matrix (as MuJoCo's `xmat`).
type M3 = [f64; 9];

/// The subtasks the demonstrator can script (the element names of [`ELEMENTS`]).
pub const SUBTASKS: [&str; 7] =
    ["bottom burner", "top burner", "light switch", "slide cabinet", "hinge cabinet", "microwave", "kettle"];

/// Finger targets (per finger, metres).
const OPEN: f64 = 0.04;
const CLOSED: f64 = 0.0;

/// True when element `i` (index into [`ELEMENTS`]) of the observation is within the completion
/// threshold of its default goal (the env's rule, on the observed qpos).
pub fn element_done(obs: &[f32], i: usize) -> bool {
    element_distance(obs, i) < BONUS_THRESH
}

/// L2 distance of element `i` of an observation from its default goal.
pub fn element_distance(obs: &[f32], i: usize) -> f64 {
    let e = &ELEMENTS[i];
    e.indices.iter().zip(e.goal).map(|(&k, &g)| (obs[k] as f64 - g).powi(2)).sum::<f64>().sqrt()
}

/// Demonstrator settings.
#[derive(Clone, Debug)]
pub struct DemoConfig {
    /// σ of the per-entry Gaussian action noise (action units).
    pub action_noise: f64,
    /// Scale of all Cartesian speed limits.
    pub speed: f64,
    /// Steps after which a subtask is abandoned.
    pub subtask_budget: u32,
}

impl Default for DemoConfig {
    fn default() -> Self {
        Self { action_noise: 0.1, speed: 1.0, subtask_budget: 120 }
    }
}

impl DemoConfig {
    fn parse(config: &Value) -> Result<Self> {
        let mut c = Self::default();
        let map = match config {
            Value::Null => return Ok(c),
            Value::Object(m) => m,
            other => {
                return Err(Error::invalid(format!("demonstrator config must be a JSON object, got {other}")));
            }
        };
        for (k, v) in map {
            let num = |min: f64| {
                v.as_f64().filter(|x| x.is_finite() && *x >= min).ok_or_else(|| {
                    Error::invalid(format!("demonstrator config '{k}' must be a number ≥ {min}, got {v}"))
                })
            };
            match k.as_str() {
                "action_noise" => c.action_noise = num(0.0)?,
                "speed" => {
                    c.speed = num(0.0)?;
                    if c.speed == 0.0 {
                        return Err(Error::invalid("demonstrator config 'speed' must be > 0"));
                    }
                }
                "subtask_budget" => {
                    c.subtask_budget = v.as_u64().filter(|&n| (1..=100_000).contains(&n)).ok_or_else(|| {
                        Error::invalid(format!(
                            "demonstrator config 'subtask_budget' must be a positive integer, got {v}"
                        ))
                    })? as u32
                }
                "assets_dir" => {
                    if !v.is_string() {
                        return Err(Error::invalid(format!(
                            "demonstrator config 'assets_dir' must be a string, got {v}"
                        )));
                    }
                }
                other => {
                    return Err(Error::invalid(format!(
                        "unknown demonstrator config key '{other}' (known: action_noise, speed, subtask_budget, assets_dir)"
                    )));
                }
            }
        }
        Ok(c)
    }
}

/// One Cartesian target of a script.
#[derive(Clone, Copy, Debug)]
struct Waypoint {
    pos: V3,
    rot: M3,
    /// Finger target (per finger).
    grip: f64,
    /// Position tolerance (m) and orientation tolerance (rad).
    tol: f64,
    rot_tol: f64,
    /// Max Cartesian speed (m/s).
    speed: f64,
    min_steps: u32,
    max_steps: u32,
    track: Track,
    /// Part of the script's tail (release, back off): once the element is at its goal, the
    /// script jumps to its first tail waypoint, so no step is spent finishing a done motion.
    exit: bool,
    /// Skipped unless the element is at its goal (a retreat that only the last ratchet pull
    /// needs).
    when_done: bool,
}

/// Waypoints that follow an articulated element, recomputed every step from the observation.
#[derive(Clone, Copy, Debug)]
enum Track {
    Fixed,
    /// Pull `door`'s handle `ahead` rad further (in its opening direction) along its arc about
    /// the hinge `c`, yawing the hand with the door; done when the door is open by `until` rad.
    Door {
        door: DoorKind,
        c: V3,
        psi0: f64,
        local: V3,
        ahead: f64,
        until: f64,
    },
    /// `off` metres in front of `door`'s handle (along the door's outward normal), the hand
    /// facing the door; follows the current door angle.
    Handle {
        door: DoorKind,
        off: f64,
    },
    /// Roll the hand about world +y to `ahead` rad past the knob angle −qpos[idx]; done when
    /// qpos[idx] ≤ `until`.
    Knob {
        idx: usize,
        ahead: f64,
        until: f64,
    },
}

impl Waypoint {
    fn new(pos: V3, rot: M3, grip: f64) -> Self {
        Self {
            pos,
            rot,
            grip,
            tol: 0.02,
            rot_tol: 0.15,
            speed: 0.5,
            min_steps: 0,
            max_steps: 40,
            track: Track::Fixed,
            exit: false,
            when_done: false,
        }
    }
    fn exit(mut self) -> Self {
        self.exit = true;
        self
    }
    fn when_done(mut self) -> Self {
        self.when_done = true;
        self
    }
    fn track(mut self, t: Track) -> Self {
        self.track = t;
        self
    }
    fn tol(mut self, tol: f64) -> Self {
        self.tol = tol;
        self
    }
    fn rot_tol(mut self, t: f64) -> Self {
        self.rot_tol = t;
        self
    }
    fn speed(mut self, s: f64) -> Self {
        self.speed = s;
        self
    }
    fn hold(mut self, min: u32) -> Self {
        self.min_steps = min;
        self
    }
    fn limit(mut self, max: u32) -> Self {
        self.max_steps = max;
        self
    }
}

/// The two hinged doors the demonstrator pulls open by their handle bars.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum DoorKind {
    Microwave,
    /// The hinge cabinet's right door (the D4RL task's qpos 21; the left door stays shut).
    HingeCabinet,
}

impl DoorKind {
    /// The door's qpos index and the sign of its opening direction (the microwave opens toward
    /// negative angles, the cabinet's right door toward positive ones).
    fn joint(self) -> (usize, f64) {
        match self {
            DoorKind::Microwave => (22, -1.0),
            DoorKind::HingeCabinet => (21, 1.0),
        }
    }

    /// How far the door is open (rad, ≥ 0 when open) in an observation.
    fn opening(self, obs: &[f32]) -> f64 {
        let (q, sign) = self.joint();
        sign * obs[q] as f64
    }
}

/// The door a subtask pulls open, if it is one.
fn door_of(name: &str) -> Option<DoorKind> {
    match name {
        "microwave" => Some(DoorKind::Microwave),
        "hinge cabinet" => Some(DoorKind::HingeCabinet),
        _ => None,
    }
}

/// One door's model ids in the kinematics copy.
#[derive(Clone, Copy, Debug)]
struct DoorSites {
    handle: usize,
    body: usize,
    joint: usize,
}

/// Per-subtask progress record.
#[derive(Clone, Debug, PartialEq)]
pub struct SubtaskRecord {
    pub name: &'static str,
    /// Episode step at which it started, and how many steps it ran.
    pub start_step: u32,
    pub steps: u32,
    /// Skipped because the element was already at its goal.
    pub skipped: bool,
    /// Ended by the step budget rather than by finishing its script.
    pub timed_out: bool,
}

/// Robot qpos indices the kinematics need.
const ARM: usize = 7;

/// The scripted demonstrator. See the module docs.
pub struct Demonstrator {
    cfg: DemoConfig,
    data: MjData<Arc<MjModel>>,
    ee_site: usize,
    sites: Sites,
    kp: [f64; N_ROBOT],
    /// Arm joint ranges (the tightest of the model's range, the env's position bounds and the
    /// actuators' ctrlrange).
    limits: [[f64; 2]; ARM],
    dt: f64,
    // episode state
    queue: Vec<usize>,
    current: Option<usize>,
    script: Vec<Waypoint>,
    wp: usize,
    wp_steps: u32,
    task_steps: u32,
    steps: u32,
    integral: V3,
    records: Vec<SubtaskRecord>,
    /// The final (idle) pose held after the last subtask.
    idle: Option<Waypoint>,
    /// The resolved waypoint of the last action (debugging).
    last_wp: Option<Waypoint>,
    /// (subtask, waypoint index, steps) of every waypoint finished this episode (diagnostics).
    wp_log: Vec<(&'static str, usize, u32)>,
}

#[derive(Clone, Copy, Debug)]
struct Sites {
    microwave: DoorSites,
    hinge: DoorSites,
    kettle: usize,
    light: usize,
    slide: usize,
    knob2: usize,
    knob4: usize,
}

impl Demonstrator {
    /// Builds a demonstrator (loads its own kinematics copy of the kitchen model).
    pub fn new(config: &Value) -> Result<Self> {
        let cfg = DemoConfig::parse(config)?;
        let model_cfg = match config.get("assets_dir") {
            Some(v) => json!({ "assets_dir": v }),
            None => json!({}),
        };
        let model = Arc::new(crate::load_model("kitchen-complete-v0", &model_cfg)?);
        let site = |n: &str| {
            model
                .name_to_id(MjtObjBase::mjOBJ_SITE, n)
                .ok_or_else(|| Error::failed(format!("kitchen model has no site '{n}'")))
        };
        let body = |n: &str| {
            model
                .name_to_id(MjtObjBase::mjOBJ_BODY, n)
                .ok_or_else(|| Error::failed(format!("kitchen model has no body '{n}'")))
        };
        let joint = |n: &str| {
            model
                .name_to_id(MjtObjBase::mjOBJ_JOINT, n)
                .ok_or_else(|| Error::failed(format!("kitchen model has no joint '{n}'")))
        };
        let sites = Sites {
            microwave: DoorSites {
                handle: site("microhandle_site")?,
                body: body("microdoorroot")?,
                joint: joint("microwave")?,
            },
            hinge: DoorSites {
                handle: site("hinge_site2")?,
                body: body("hingerightdoor")?,
                joint: joint("right_hinge_cabinet")?,
            },
            kettle: site("kettle_site")?,
            light: site("light_site")?,
            slide: site("slide_site")?,
            knob2: site("knob2_site")?,
            knob4: site("knob4_site")?,
        };
        let ee_site = site("end_effector")?;
        let mut kp = [0.0; N_ROBOT];
        for (i, k) in kp.iter_mut().enumerate() {
            *k = model.actuator_gainprm()[i][0];
        }
        let mut limits = [[0.0; 2]; ARM];
        for (c, l) in limits.iter_mut().enumerate() {
            let r = model.jnt_range()[c];
            let b = crate::ROBOT_POS_BOUNDS[c];
            // the actuator's ctrlrange binds too (joint 6: ctrl ≤ 2.18 while its range is 3.75)
            let cr = model.actuator_ctrlrange()[c];
            *l = [r[0].max(b[0]).max(cr[0]), r[1].min(b[1]).min(cr[1])];
        }
        let dt = model.ffi().opt.timestep * FRAME_SKIP as f64;
        let data = MjData::try_new(model).map_err(|e| Error::failed(format!("allocating MuJoCo data: {e}")))?;
        Ok(Self {
            cfg,
            data,
            ee_site,
            sites,
            kp,
            limits,
            dt,
            queue: Vec::new(),
            current: None,
            script: Vec::new(),
            wp: 0,
            wp_steps: 0,
            task_steps: 0,
            steps: 0,
            integral: [0.0; 3],
            records: Vec::new(),
            idle: None,
            last_wp: None,
            wp_log: Vec::new(),
        })
    }

    pub fn config(&self) -> &DemoConfig {
        &self.cfg
    }

    /// Starts an episode that performs `tasks` in this order (element names as [`ELEMENTS`];
    /// `_`/`-` may replace spaces). `obs` is the reset observation. The RNG is not used now
    /// (reserved for randomised scripts); noise is drawn in [`Demonstrator::action`].
    pub fn begin_episode<S: AsRef<str>>(&mut self, tasks: &[S], obs: &[f32], _rng: &mut Rng) -> Result<()> {
        if obs.len() < 30 {
            return Err(Error::invalid(format!("observation has {} values, expected {OBS_DIM}", obs.len())));
        }
        let set = TaskSet::from_names(tasks)?;
        self.queue = set.iter().collect();
        self.queue.reverse();
        self.current = None;
        self.script.clear();
        self.wp = 0;
        self.wp_steps = 0;
        self.task_steps = 0;
        self.steps = 0;
        self.integral = [0.0; 3];
        self.records.clear();
        self.wp_log.clear();
        self.idle = None;
        self.load(obs);
        self.next_subtask(obs);
        Ok(())
    }

    /// The subtask being performed (`None` before `begin_episode` and after the last one).
    pub fn current_subtask(&self) -> Option<&'static str> {
        self.current.map(|i| ELEMENTS[i].name)
    }

    /// True once every subtask has ended (the arm then holds its last pose).
    pub fn finished(&self) -> bool {
        self.current.is_none()
    }

    /// One record per subtask started so far (the last may still be running).
    pub fn records(&self) -> &[SubtaskRecord] {
        &self.records
    }

    /// (subtask, waypoint index, steps) of every waypoint finished this episode.
    pub fn waypoint_log(&self) -> &[(&'static str, usize, u32)] {
        &self.wp_log
    }

    /// Steps taken this episode.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// The action for observation `obs` (60 values, or at least the 30 qpos), noise included.
    pub fn action(&mut self, obs: &[f32], rng: &mut Rng) -> [f32; ACT_DIM] {
        assert!(obs.len() >= 30, "observation needs at least 30 values");
        self.load(obs);
        // advance the script
        let wp = loop {
            let Some(_) = self.current else {
                break self.idle.unwrap_or_else(|| self.hold_here());
            };
            if self.task_steps >= self.budget() {
                if let Some(r) = self.records.last_mut() {
                    r.timed_out = true;
                }
                self.end_subtask(obs);
                continue;
            }
            let i = self.current.unwrap();
            if element_done(obs, i) {
                // Done: go straight to the script's tail (or end it when it has none).
                match self.script.iter().position(|w| w.exit) {
                    Some(k) if self.wp < k => {
                        self.wp = k;
                        self.wp_steps = 0;
                        self.integral = [0.0; 3];
                    }
                    None => {
                        self.end_subtask(obs);
                        continue;
                    }
                    Some(_) => {}
                }
            }
            if self.wp >= self.script.len() {
                // the door ratchet: re-grasp until the door is open
                let i = self.current.unwrap();
                if door_of(ELEMENTS[i].name).is_some() && !element_done(obs, i) {
                    self.script = self.plan(i);
                    self.wp = 0;
                    self.wp_steps = 0;
                    self.integral = [0.0; 3];
                    if !self.script.is_empty() {
                        continue;
                    }
                }
                self.end_subtask(obs);
                continue;
            }
            if self.script[self.wp].when_done && !element_done(obs, i) {
                self.wp += 1;
                continue;
            }
            let (w, cond) = self.resolve(self.script[self.wp], obs);
            let (ep, er) = self.errors(&w);
            let reached = match cond {
                Some(done) => done && self.wp_steps >= w.min_steps,
                None => ep < w.tol && er < w.rot_tol && self.wp_steps >= w.min_steps,
            };
            if reached || self.wp_steps >= w.max_steps {
                self.wp_log.push((ELEMENTS[i].name, self.wp, self.wp_steps));
                self.wp += 1;
                self.wp_steps = 0;
                self.integral = [0.0; 3];
                continue;
            }
            break w;
        };
        let q = self.control(&wp, obs);
        self.last_wp = Some(wp);
        self.wp_steps += 1;
        self.task_steps += 1;
        self.steps += 1;
        if let Some(r) = self.records.last_mut() {
            if self.current.is_some() {
                r.steps += 1;
            }
        }
        let mut a = [0f32; ACT_DIM];
        for i in 0..ACT_DIM {
            let mut v = q[i];
            if self.cfg.action_noise > 0.0 {
                v += self.cfg.action_noise * rng.normal();
            }
            a[i] = v.clamp(-1.0, 1.0) as f32;
        }
        a
    }

    // ---- internals ----

    /// Writes the observed qpos into the kinematics copy and runs mj_forward.
    fn load(&mut self, obs: &[f32]) {
        {
            let qpos = self.data.qpos_mut();
            for (d, &o) in qpos.iter_mut().zip(&obs[..30]) {
                *d = o as f64;
            }
        }
        self.data.qvel_mut().fill(0.0);
        self.data.forward();
    }

    fn ee(&self) -> (V3, M3) {
        (self.data.site_xpos()[self.ee_site], self.data.site_xmat()[self.ee_site])
    }

    fn site(&self, s: usize) -> V3 {
        self.data.site_xpos()[s]
    }

    /// The waypoint for this step, and for tracking waypoints whether their condition holds.
    fn resolve(&self, w: Waypoint, obs: &[f32]) -> (Waypoint, Option<bool>) {
        match w.track {
            Track::Fixed => (w, None),
            Track::Door { door, c, psi0, local, ahead, until } => {
                let (q, sign) = door.joint();
                let phi = obs[q] as f64;
                let ang = psi0 + phi + sign * ahead;
                let w0 = rot_z_apply(ang, local);
                let pos = [c[0] + w0[0], c[1] + w0[1], w.pos[2]];
                let rot = mat_mul(&rot_z(ang), &forward_rot());
                // the grasp slipped: end this pull (the script re-grasps)
                let (p, _) = self.ee();
                let slipped = norm(sub(p, self.site(self.door_sites(door).handle))) > DOOR_SLIP;
                (Waypoint { pos, rot, ..w }, Some(door.opening(obs) >= until || slipped))
            }
            Track::Handle { door, off } => {
                let (h, a) = self.handle_pose(door);
                let n = rot_z_apply(a, [0.0, -1.0, 0.0]);
                let pos = add(h, scale(n, off));
                let rot = mat_mul(&rot_z(a), &forward_rot());
                (Waypoint { pos, rot, ..w }, None)
            }
            Track::Knob { idx, ahead, until } => {
                let th = obs[idx] as f64;
                let rot = mat_mul(&rot_y(-th + ahead), &forward_rot());
                (Waypoint { rot, ..w }, Some(th <= until))
            }
        }
    }

    /// The current subtask's step budget: the hinge cabinet's door swings 1.15 rad (two grasps,
    /// ~110 steps from the reset pose at speed 3), so it gets [`HINGE_BUDGET_SCALE`] × the others'.
    fn budget(&self) -> u32 {
        match self.current.map(|i| ELEMENTS[i].name) {
            Some("hinge cabinet") => (self.cfg.subtask_budget as f64 * HINGE_BUDGET_SCALE) as u32,
            _ => self.cfg.subtask_budget,
        }
    }

    fn hold_here(&self) -> Waypoint {
        let (p, r) = self.ee();
        Waypoint::new(p, r, self.data.qpos()[7]).limit(u32::MAX)
    }

    fn errors(&self, w: &Waypoint) -> (f64, f64) {
        let (p, r) = self.ee();
        (norm(sub(w.pos, p)), norm(rot_error(&r, &w.rot)))
    }

    fn end_subtask(&mut self, obs: &[f32]) {
        self.idle = Some(self.hold_here());
        self.current = None;
        self.next_subtask(obs);
    }

    fn next_subtask(&mut self, obs: &[f32]) {
        while let Some(i) = self.queue.pop() {
            let skipped = element_done(obs, i);
            self.records.push(SubtaskRecord {
                name: ELEMENTS[i].name,
                start_step: self.steps,
                steps: 0,
                skipped,
                timed_out: false,
            });
            if skipped {
                continue;
            }
            self.current = Some(i);
            self.script = self.plan(i);
            self.wp = 0;
            self.wp_steps = 0;
            self.task_steps = 0;
            self.integral = [0.0; 3];
            return;
        }
    }

    /// The arm's 9 joint velocity commands (action units, before noise) toward `w`.
    fn control(&mut self, w: &Waypoint, obs: &[f32]) -> [f64; ACT_DIM] {
        let nv = self.data.model().ffi().nv as usize;
        let (p, r) = self.ee();
        let ep = sub(w.pos, p);
        let speed = w.speed * self.cfg.speed;
        let mut v = scale(ep, K_POS);
        v = clip_norm(v, speed);
        // integral on position error (only near the target, to avoid wind-up while moving)
        if norm(ep) < 0.05 {
            for k in 0..3 {
                self.integral[k] = (self.integral[k] + ep[k] * self.dt).clamp(-0.05, 0.05);
            }
        }
        for k in 0..3 {
            v[k] += K_INT * self.integral[k];
        }
        let er = rot_error(&r, &w.rot);
        let om = clip_norm(scale(er, K_ROT), MAX_ANG * self.cfg.speed.max(0.5));
        let (jp, jr) = self.data.jac_site(true, true, self.ee_site);
        // J: 6×7
        let mut j = [[0.0; ARM]; 6];
        for c in 0..ARM {
            for k in 0..3 {
                j[k][c] = jp[k * nv + c];
                j[k + 3][c] = jr[k * nv + c];
            }
        }
        let twist = [v[0], v[1], v[2], om[0], om[1], om[2]];
        let q: [f64; ARM] = self.data.qpos()[..ARM].try_into().unwrap();
        let mut z = [0.0; ARM];
        for c in 0..ARM {
            z[c] = K_NULL * (NOMINAL_POSTURE[c] - q[c]);
        }
        // weighted DLS; a joint at its limit that the solution drives further is frozen and the
        // system re-solved (two passes)
        let mut wt = [1.0; ARM];
        let mut dq = [0.0; ARM];
        for _pass in 0..3 {
            dq = dls(&j, &wt, twist, z);
            let mut changed = false;
            for c in 0..ARM {
                let [lo, hi] = self.limits[c];
                let next = q[c] + dq[c] * self.dt;
                if wt[c] > 0.0
                    && ((next < lo + LIMIT_MARGIN && dq[c] < 0.0) || (next > hi - LIMIT_MARGIN && dq[c] > 0.0))
                {
                    wt[c] = 0.0;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        for c in 0..ARM {
            if wt[c] == 0.0 {
                let [lo, hi] = self.limits[c];
                // push gently back inside
                dq[c] = ((lo + LIMIT_MARGIN - q[c]).max(0.0) + (hi - LIMIT_MARGIN - q[c]).min(0.0)) / self.dt * 0.5;
            }
        }
        // gravity feed-forward: the servo needs target − q = bias / kp at rest
        let bias = self.data.qfrc_bias();
        let mut out = [0.0; ACT_DIM];
        for c in 0..ARM {
            out[c] = (dq[c] + GRAVITY_FF * bias[c] / self.kp[c] / self.dt) / ACTION_SCALE;
        }
        // keep the arm's direction when saturating
        let m = out[..ARM].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if m > 1.0 {
            for v in &mut out[..ARM] {
                *v /= m;
            }
        }
        for f in 7..9 {
            out[f] = if w.grip <= CLOSED {
                // squeeze: the target saturates at 0 whatever the action noise, so the grip force
                // is the servo's full kp·q (a proportional command would leave the noisy target
                // near the finger and the grip weak)
                -1.0
            } else {
                ((w.grip - obs[f] as f64) / self.dt / ACTION_SCALE).clamp(-1.0, 1.0)
            };
        }
        out
    }

    /// The waypoint script of element `i`, from the current kinematics.
    fn plan(&self, i: usize) -> Vec<Waypoint> {
        match ELEMENTS[i].name {
            "microwave" => self.plan_door(DoorKind::Microwave),
            "hinge cabinet" => self.plan_door(DoorKind::HingeCabinet),
            "kettle" => self.plan_kettle(),
            "light switch" => self.plan_light(),
            "slide cabinet" => self.plan_slide(),
            "bottom burner" => self.plan_knob(self.sites.knob2, 11),
            "top burner" => self.plan_knob(self.sites.knob4, 15),
            _ => Vec::new(),
        }
    }

    fn plan_light(&self) -> Vec<Waypoint> {
        let l = self.site(self.sites.light);
        let r0 = forward_rot();
        vec![
            Waypoint::new(add(l, [0.07, -0.14, 0.0]), r0, CLOSED).tol(APPROACH_TOL).rot_tol(APPROACH_ROT_TOL),
            Waypoint::new(add(l, [0.07, 0.0, 0.0]), r0, CLOSED).tol(0.015).limit(12),
            Waypoint::new(add(l, [-0.12, 0.0, 0.0]), r0, CLOSED).speed(0.3).tol(0.02),
            Waypoint::new(add(l, [-0.12, -0.14, 0.0]), r0, CLOSED).tol(0.04).limit(EXIT_STEPS).exit(),
        ]
    }

    fn plan_slide(&self) -> Vec<Waypoint> {
        let s = self.site(self.sites.slide);
        let r0 = forward_rot();
        vec![
            Waypoint::new(add(s, [0.0, -0.14, 0.0]), r0, OPEN).tol(APPROACH_TOL).rot_tol(APPROACH_ROT_TOL),
            Waypoint::new(add(s, [0.0, 0.0, 0.0]), r0, OPEN).tol(0.015),
            Waypoint::new(add(s, [0.30, 0.0, 0.0]), r0, OPEN).speed(0.3).tol(0.02),
            Waypoint::new(add(s, [0.30, -0.14, 0.0]), r0, OPEN).tol(0.04).limit(EXIT_STEPS).exit(),
        ]
    }

    fn plan_knob(&self, site: usize, idx: usize) -> Vec<Waypoint> {
        let b = self.site(site);
        let r0 = forward_rot();
        let grasp = add(b, [0.0, -KNOB_GRASP_DEPTH, 0.0]);
        let mut v = vec![
            Waypoint::new(add(b, [0.0, -0.15, 0.0]), r0, OPEN).tol(APPROACH_TOL).rot_tol(APPROACH_ROT_TOL),
            Waypoint::new(add(b, [0.0, -0.10, 0.0]), r0, OPEN)
                .tol(0.008)
                .rot_tol(KNOB_ALIGN_ROT_TOL)
                .limit(KNOB_ALIGN_STEPS),
            Waypoint::new(grasp, r0, OPEN).tol(0.012).speed(KNOB_INSERT_SPEED).limit(KNOB_INSERT_STEPS),
            Waypoint::new(grasp, r0, CLOSED).hold(6).tol(0.02),
        ];
        v.push(
            Waypoint::new(grasp, r0, CLOSED).track(Track::Knob { idx, ahead: KNOB_AHEAD, until: KNOB_UNTIL }).limit(40),
        );
        let rt = mat_mul(&rot_y(-KNOB_UNTIL), &r0);
        v.push(Waypoint::new(grasp, rt, OPEN).hold(4).tol(0.03).rot_tol(0.3).exit());
        v.push(Waypoint::new(add(b, [0.0, -0.15, 0.0]), rt, OPEN).tol(0.04).rot_tol(0.5).limit(EXIT_STEPS).exit());
        v
    }

    fn door_sites(&self, door: DoorKind) -> DoorSites {
        match door {
            DoorKind::Microwave => self.sites.microwave,
            DoorKind::HingeCabinet => self.sites.hinge,
        }
    }

    /// A door's handle site and the door's current yaw (world).
    fn handle_pose(&self, door: DoorKind) -> (V3, f64) {
        let d = self.door_sites(door);
        let xm = self.data.xmat()[d.body];
        (self.site(d.handle), xm[3].atan2(xm[0]))
    }

    /// A hinged door (the microwave, the hinge cabinet's right door): approach the handle bar
    /// along the door normal, grasp it, and pull it along the door's arc about the hinge (the
    /// target stays `DOOR_AHEAD` rad ahead of the observed door angle), yawing the hand with the
    /// door. The friction grasp of the bar slips after ~0.2 rad, so the pull ends when the hand
    /// is `DOOR_SLIP` from the handle (or the door is open), the hand releases and backs off,
    /// and [`Demonstrator::action`] re-plans this script from the new door angle until the door
    /// is open (a ratchet of ~3 grasps for the microwave).
    fn plan_door(&self, door: DoorKind) -> Vec<Waypoint> {
        let d = self.door_sites(door);
        let c = self.data.xanchor()[d.joint];
        let phi0 = self.data.qpos()[door.joint().0];
        let (h, a0) = self.handle_pose(door);
        // door yaw at angle 0
        let psi0 = a0 - phi0;
        // handle in door coordinates (microwave ≈ 0.475, −0.108; cabinet −0.302, −0.128)
        let rel = rot_z_apply(-a0, sub(h, c));
        let r = mat_mul(&rot_z(a0), &forward_rot());
        let local = [rel[0], rel[1], 0.0];
        let n = rot_z_apply(a0, [0.0, -1.0, 0.0]);
        let grasp = add(h, scale(n, DOOR_GRASP_OFF));
        // How far to open, the pull's speed and step limit.
        let (until, speed, pull_steps) = match door {
            DoorKind::Microwave => (MICRO_UNTIL, DOOR_PULL_SPEED, 40),
            DoorKind::HingeCabinet => (HINGE_UNTIL, HINGE_PULL_SPEED, HINGE_PULL_STEPS),
        };
        let (p, _) = self.ee();
        let mut v = vec![];
        if door == DoorKind::HingeCabinet && norm(sub(p, h)) > 0.3 {
            // From low poses (after the kettle, the burners) the arm stalls reaching straight up
            // to the cabinet: go to a point well in front of the handle first.
            v.push(Waypoint::new(h, r, OPEN).track(Track::Handle { door, off: HINGE_VIA }).tol(0.08).rot_tol(0.5));
        }
        if norm(sub(p, h)) > 0.2 {
            // first approach: from well in front
            v.push(Waypoint::new(h, r, OPEN).track(Track::Handle { door, off: 0.14 }).tol(0.03));
        }
        v.extend([
            Waypoint::new(h, r, OPEN).track(Track::Handle { door, off: DOOR_PRE }).tol(0.02).limit(25),
            // fixed targets: tracking the handle here would chase it while pushing it shut
            Waypoint::new(grasp, r, OPEN).tol(0.012).speed(0.25).limit(20),
            Waypoint::new(grasp, r, CLOSED).hold(DOOR_CLOSE_STEPS).tol(0.02),
            Waypoint::new(h, r, CLOSED)
                .track(Track::Door { door, c, psi0, local, ahead: DOOR_AHEAD, until })
                .speed(speed)
                .limit(pull_steps),
            Waypoint::new(h, r, OPEN)
                .track(Track::Handle { door, off: 0.0 })
                .hold(3)
                .tol(1.0)
                .rot_tol(9.0)
                .limit(3)
                .exit(),
            Waypoint::new(h, r, OPEN)
                .track(Track::Handle { door, off: DOOR_PRE })
                .tol(0.03)
                .rot_tol(0.5)
                .limit(15)
                .exit(),
        ]);
        if door == DoorKind::HingeCabinet {
            // The open door stands out from the cabinet toward the robot, beside the slide
            // cabinet: leave it unyawed and clear of the door, or the next approach turns the
            // hand into the door panel.
            let out = add(add(h, scale(n, HINGE_CLEAR)), [0.0, -HINGE_CLEAR, 0.0]);
            v.push(Waypoint::new(out, forward_rot(), OPEN).tol(0.05).rot_tol(0.3).limit(25).exit().when_done());
        }
        v
    }

    fn plan_kettle(&self) -> Vec<Waypoint> {
        let k = self.site(self.sites.kettle);
        // fingers close vertically: forward orientation rolled about world y
        let rk = mat_mul(&rot_y(KETTLE_ROLL), &forward_rot());
        let g = &ELEMENTS[6].goal;
        // handle site sits 0.259 above the kettle body origin
        let hz = k[2] - self.data.qpos()[25];
        let goal_handle = [g[0] + (k[0] - self.data.qpos()[23]), g[1] + (k[1] - self.data.qpos()[24]), g[2] + hz];
        let lift = 0.05;
        vec![
            Waypoint::new(add(k, [0.0, -0.16, 0.02]), rk, OPEN).tol(APPROACH_TOL).rot_tol(APPROACH_ROT_TOL),
            Waypoint::new(add(k, [0.0, -0.0, 0.0]), rk, OPEN).tol(0.012).rot_tol(0.1),
            Waypoint::new(k, rk, CLOSED).hold(8).tol(0.02),
            Waypoint::new(add(k, [0.0, 0.0, lift]), rk, CLOSED).tol(0.03).speed(0.25),
            Waypoint::new(add(goal_handle, [0.0, 0.0, lift]), rk, CLOSED).tol(0.03).speed(0.3).limit(40),
            // the kettle may rest on the burner before the hand is within tolerance: a short limit
            Waypoint::new(add(goal_handle, [0.0, 0.0, 0.01]), rk, CLOSED).tol(0.03).speed(0.25).limit(8).exit(),
            Waypoint::new(add(goal_handle, [0.0, 0.0, 0.01]), rk, OPEN).hold(4).tol(0.03).limit(6).exit(),
            Waypoint::new(add(goal_handle, [0.0, -0.16, 0.01]), rk, OPEN).tol(0.04).limit(EXIT_STEPS).exit(),
        ]
    }
}

// ---- gains and script constants ----
/// Step limit of a script's final back-off (the next subtask's approach starts from there).
const EXIT_STEPS: u32 = 5;
/// Tolerance of a script's first (approach) waypoint: the next waypoint refines the pose.
const APPROACH_TOL: f64 = 0.05;
const APPROACH_ROT_TOL: f64 = 0.3;
const K_POS: f64 = 8.0;
const K_INT: f64 = 20.0;
const K_ROT: f64 = 6.0;
const MAX_ANG: f64 = 2.0;
const DAMPING: f64 = 0.05;
const K_NULL: f64 = 0.3;
const LIMIT_MARGIN: f64 = 0.05;
/// The posture the null-space term pulls toward: the D4RL reset pose with joint 2 moved off
/// its limit.
const NOMINAL_POSTURE: [f64; ARM] = [0.15, -1.3, 1.84, -2.48, 0.26, 0.71, 1.6];
const GRAVITY_FF: f64 = 1.0;
const KNOB_AHEAD: f64 = 0.7;
/// End-effector site distance in front of the knob bar centre when grasping (m).
const KNOB_GRASP_DEPTH: f64 = 0.045;
/// Pre-insertion alignment: orientation tolerance (rad) and step limit; insertion speed and limit.
const KNOB_ALIGN_ROT_TOL: f64 = 0.05;
const KNOB_ALIGN_STEPS: u32 = 30;
const KNOB_INSERT_SPEED: f64 = 0.15;
const KNOB_INSERT_STEPS: u32 = 25;
const KNOB_UNTIL: f64 = -0.95;
const DOOR_AHEAD: f64 = 0.12;
/// The microwave's pull ends with the door open this far (the door angle −0.65; success: < −0.45).
const MICRO_UNTIL: f64 = 0.65;
/// The hinge cabinet's (success: the right door above 1.15 rad, its goal 1.45 less the 0.3 threshold).
const HINGE_UNTIL: f64 = 1.3;
/// Hand–handle distance (m) that counts as a slipped grasp.
const DOOR_SLIP: f64 = 0.05;
/// Grasp point in front of the handle axis (m).
const DOOR_GRASP_OFF: f64 = 0.005;
/// Pre-grasp / back-off distance in front of the handle (m).
const DOOR_PRE: f64 = 0.07;
const DOOR_CLOSE_STEPS: u32 = 6;
const DOOR_PULL_SPEED: f64 = 0.15;
/// The cabinet door's 4.4 cm bar holds the grasp further (0.8 rad in one pull at 0.15 m/s,
/// where the microwave's 2 cm bar slips after ~0.2), so one long, faster pull opens it.
const HINGE_PULL_SPEED: f64 = 0.25;
const HINGE_PULL_STEPS: u32 = 70;
const HINGE_BUDGET_SCALE: f64 = 2.0;
/// How far the hand retreats from the opened cabinet door (m, out along its normal and back).
const HINGE_CLEAR: f64 = 0.15;
/// Distance in front of the cabinet handle of the approach's first waypoint (m).
const HINGE_VIA: f64 = 0.35;
const KETTLE_ROLL: f64 = -std::f64::consts::FRAC_PI_2;

/// Damped least squares with joint weights `w` and a null-space velocity `z`:
/// `dq = W Jᵀ (J W Jᵀ + λ² I)⁻¹ (x − J W z) + W z`.
fn dls(j: &[[f64; ARM]; 6], w: &[f64; ARM], x: [f64; 6], z: [f64; ARM]) -> [f64; ARM] {
    let mut a = [[0.0; 6]; 6];
    for r1 in 0..6 {
        for r2 in 0..6 {
            let mut s = 0.0;
            for c in 0..ARM {
                s += j[r1][c] * w[c] * j[r2][c];
            }
            a[r1][r2] = s + if r1 == r2 { DAMPING * DAMPING } else { 0.0 };
        }
    }
    let wz: Vec<f64> = (0..ARM).map(|c| w[c] * z[c]).collect();
    let mut rhs = x;
    for r1 in 0..6 {
        rhs[r1] -= (0..ARM).map(|c| j[r1][c] * wz[c]).sum::<f64>();
    }
    let y = solve6(a, rhs);
    let mut dq = [0.0; ARM];
    for c in 0..ARM {
        dq[c] = wz[c] + w[c] * (0..6).map(|r1| j[r1][c] * y[r1]).sum::<f64>();
    }
    dq
}

// ---- small linear algebra ----
fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn norm(a: V3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}
fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn clip_norm(a: V3, max: f64) -> V3 {
    let n = norm(a);
    if n > max { scale(a, max / n) } else { a }
}
fn col(m: &M3, c: usize) -> V3 {
    [m[c], m[3 + c], m[6 + c]]
}
/// Rotation vector (world frame, small-angle) taking `r` toward `target`.
fn rot_error(r: &M3, target: &M3) -> V3 {
    let mut e = [0.0; 3];
    for c in 0..3 {
        e = add(e, cross(col(r, c), col(target, c)));
    }
    scale(e, 0.5)
}
fn mat_mul(a: &M3, b: &M3) -> M3 {
    let mut m = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            m[3 * i + j] = (0..3).map(|k| a[3 * i + k] * b[3 * k + j]).sum();
        }
    }
    m
}
fn rot_y(t: f64) -> M3 {
    let (s, c) = t.sin_cos();
    [c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c]
}
fn rot_z_apply(t: f64, v: V3) -> V3 {
    let (s, c) = t.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}
fn rot_z(t: f64) -> M3 {
    let (s, c) = t.sin_cos();
    [c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]
}
/// The gripper pointing along world +y with the fingers closing along world x (the reset
/// orientation, near enough): columns x = +z, y = +x, z = +y.
fn forward_rot() -> M3 {
    [0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0]
}
/// Solves a 6×6 SPD-ish system by Gaussian elimination with partial pivoting.
fn solve6(mut a: [[f64; 6]; 6], mut b: [f64; 6]) -> [f64; 6] {
    for i in 0..6 {
        let p = (i..6).max_by(|&x, &y| a[x][i].abs().total_cmp(&a[y][i].abs())).unwrap();
        a.swap(i, p);
        b.swap(i, p);
        let d = a[i][i];
        if d.abs() < 1e-12 {
            continue;
        }
        for r in i + 1..6 {
            let f = a[r][i] / d;
            for c in i..6 {
                a[r][c] -= f * a[i][c];
            }
            b[r] -= f * b[i];
        }
    }
    let mut x = [0.0; 6];
    for i in (0..6).rev() {
        let s: f64 = (i + 1..6).map(|c| a[i][c] * x[c]).sum();
        x[i] = if a[i][i].abs() < 1e-12 { 0.0 } else { (b[i] - s) / a[i][i] };
    }
    x
}

impl Demonstrator {
    /// A one-line debug summary: waypoint index, position and orientation errors.
    #[doc(hidden)]
    pub fn debug_line(&self) -> String {
        match self.last_wp.as_ref() {
            Some(w) if self.current.is_some() => {
                let (ep, er) = self.errors(w);
                let (p, _) = self.ee();
                format!(
                    "wp {} ep {ep:.3} er {er:.3} ee [{:.3} {:.3} {:.3}] tgt [{:.3} {:.3} {:.3}] h {:.3?}",
                    self.wp,
                    p[0],
                    p[1],
                    p[2],
                    w.pos[0],
                    w.pos[1],
                    w.pos[2],
                    self.site(self.sites.microwave.handle)
                )
            }
            _ => "idle".into(),
        }
    }
}
