//! `mujoco-pointmass-v0`: a MuJoCo point mass that has to reach a goal on a walled plane.
//!
//! The model ([`MJCF`]) is a 0.5 kg sphere of radius 0.05 m on a plane inside a square arena
//! (inner half-size 1 m) bounded by four box walls. Two slide joints (x, y, damping 2 N·s/m) carry
//! the sphere; two motors (gear 3, ctrlrange −1..1) push it, so full thrust gives a terminal speed
//! of 1.5 m/s (time constant 0.25 s) and the mass crosses the arena in about 1.5 s. The sphere
//! collides with the walls only (frictionless contacts, `condim` 1), never with the floor.
//! The simulation uses MuJoCo's Euler integrator (joint damping is integrated implicitly) with
//! a 0.01 s timestep; one env step is [`FRAME_SKIP`] = 5 physics steps, so `dt` = 0.05 s.
//!
//! - Observation (4): `x, y, vx, vy` = `qpos[0..2] ++ qvel[0..2]`.
//! - Action (2): motor commands, clipped into `[-1, 1]` (non-finite values are an error).
//! - Goal (2): a point in the arena. Reward 1 and `terminated` once `‖xy − goal‖ ≤ 0.1`;
//!   `truncated` after [`MAX_STEPS`] = 200 steps (when not terminated on that same step).
//! - Info: `step` returns `None` on every step except the one that ends the episode
//!   (terminated or truncated), which returns `{"distance": d, "success": bool}`, so stepping
//!   never allocates. `reset` returns `{"distance", "success", "start", "goal", "seed"}`.
//! - `reset(seed, options)`: start and goal are drawn uniformly from `[-0.8, 0.8]²` by
//!   `Rng::new(seed)` (start first, then goal; a sampled goal closer than 0.2 to the start is
//!   redrawn, up to 64 times). `options` may fix `{"start": [x, y]}` (|x|, |y| ≤ 0.95) and/or
//!   `{"goal": [x, y]}` (|x|, |y| ≤ 1); other keys are rejected.
//! - State: see [`PointMassEnv`]'s `Env::state`; restoring makes later steps bit-identical.
//!
//! The crate is both the plugin (`cdylib`, exporting `augur_plugin_entry`) and a Rust library:
//! [`PointMassEnv`] implements [`augur_plugin::Env`] and can be driven directly.

use augur_plugin::abi::{AugurOverlayKind, AugurOverlayPoint};
use augur_plugin::serde_json::{Value, json};
use augur_plugin::{BoxSpace, Env, EnvRegistration, EnvSpec, Error, Result, Rng, Step, SuccessMetric};
use mujoco_rs::prelude::{MjData, MjModel, MjtState};
use std::sync::{Arc, OnceLock};

/// The env id this crate registers.
pub const ENV_ID: &str = "mujoco-pointmass-v0";
/// Physics steps per env step.
pub const FRAME_SKIP: usize = 5;
/// Default episode limit (config key `max_steps` overrides it).
pub const MAX_STEPS: u32 = 200;
/// Success radius around the goal, in metres.
pub const GOAL_THRESHOLD: f64 = 0.1;
/// Inner half-size of the arena (the walls' inner faces), in metres.
pub const ARENA_HALF_SIZE: f64 = 1.0;
/// Radius of the sphere, in metres.
pub const BALL_RADIUS: f64 = 0.05;
/// Starts and goals are sampled uniformly from `[-SAMPLE_HALF_SIZE, SAMPLE_HALF_SIZE]²`.
pub const SAMPLE_HALF_SIZE: f64 = 0.8;
/// A sampled goal is redrawn while it is closer than this to the start.
pub const MIN_START_GOAL_DISTANCE: f64 = 0.2;
/// Largest |coordinate| accepted for a `start` option (the sphere must fit inside the walls).
pub const START_LIMIT: f64 = ARENA_HALF_SIZE - BALL_RADIUS;

/// The MuJoCo model.
pub const MJCF: &str = r#"<mujoco model="augur_pointmass">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" integrator="Euler" gravity="0 0 -9.81"/>
  <default>
    <geom contype="1" conaffinity="1" condim="1" rgba="0.5 0.5 0.6 1"/>
  </default>
  <worldbody>
    <light name="top" pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="1.2 1.2 0.05" contype="0" conaffinity="0" rgba="0.85 0.85 0.85 1"/>
    <geom name="wall_east" type="box" pos="1.05 0 0.1" size="0.05 1.1 0.1"/>
    <geom name="wall_west" type="box" pos="-1.05 0 0.1" size="0.05 1.1 0.1"/>
    <geom name="wall_north" type="box" pos="0 1.05 0.1" size="1.1 0.05 0.1"/>
    <geom name="wall_south" type="box" pos="0 -1.05 0.1" size="1.1 0.05 0.1"/>
    <body name="pointmass" pos="0 0 0.05">
      <joint name="slide_x" type="slide" axis="1 0 0" damping="2"/>
      <joint name="slide_y" type="slide" axis="0 1 0" damping="2"/>
      <geom name="ball" type="sphere" size="0.05" mass="0.5" rgba="0.9 0.3 0.2 1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="motor_x" joint="slide_x" gear="3" ctrlrange="-1 1"/>
    <motor name="motor_y" joint="slide_y" gear="3" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
"#;

/// MuJoCo state components saved by `state` (everything `mj_step` reads, warm start included).
const MJ_STATE_SPEC: u32 = MjtState::mjSTATE_INTEGRATION as u32;
const STATE_MAGIC: [u8; 4] = *b"APMS";
const STATE_VERSION: u32 = 1;
/// magic 4 + version 4 + MuJoCo spec 4 + MuJoCo count 4 + steps 4 + RNG 32 + goal 2×4.
const STATE_HEADER_LEN: usize = 60;

const OBS_DIM: usize = 4;
const ACT_DIM: usize = 2;
const GOAL_DIM: usize = 2;

/// The model is compiled once per process and shared (read-only) by every instance.
fn shared_model() -> Result<Arc<MjModel>> {
    static MODEL: OnceLock<std::result::Result<Arc<MjModel>, String>> = OnceLock::new();
    MODEL
        .get_or_init(|| {
            MjModel::from_xml_string(MJCF).map(Arc::new).map_err(|e| format!("loading the point-mass MJCF: {e}"))
        })
        .clone()
        .map_err(Error::failed)
}

/// The point-mass env. Create it with [`PointMassEnv::new`]; it is ready to step at once (it
/// starts as after `reset(0, {})`).
pub struct PointMassEnv {
    data: MjData<Arc<MjModel>>,
    goal: [f32; 2],
    steps: u32,
    max_steps: u32,
    rng: Rng,
    /// Reused by `set_state`, sized to the MuJoCo state.
    state_buf: Vec<f64>,
}

impl PointMassEnv {
    /// Builds an env from a JSON config: `{}` (or `null`) for the defaults; the one key is
    /// `max_steps` (a positive integer, default 200). Unknown keys are an error.
    pub fn new(config: &Value) -> Result<Self> {
        let mut max_steps = MAX_STEPS;
        for (key, value) in augur_mujoco::config::object(config)?.into_iter().flatten() {
            match key.as_str() {
                "max_steps" => max_steps = augur_mujoco::config::max_steps(value)?,
                other => return Err(augur_mujoco::config::unknown_key(other, &["max_steps"])),
            }
        }
        let model = shared_model()?;
        let state_len = model.state_size(MJ_STATE_SPEC);
        let data = MjData::try_new(model).map_err(|e| Error::failed(format!("allocating MuJoCo data: {e}")))?;
        let mut env =
            Self { data, goal: [0.0; 2], steps: 0, max_steps, rng: Rng::new(0), state_buf: vec![0.0; state_len] };
        let mut obs = [0.0f32; OBS_DIM];
        env.reset(0, &Value::Null, &mut obs)?;
        Ok(env)
    }

    /// The compiled MuJoCo model.
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    /// The sphere's position `(x, y)` in metres.
    pub fn position(&self) -> [f64; 2] {
        let q = self.data.qpos();
        [q[0], q[1]]
    }

    /// The sphere's velocity `(vx, vy)` in m/s.
    pub fn velocity(&self) -> [f64; 2] {
        let v = self.data.qvel();
        [v[0], v[1]]
    }

    /// Steps taken since the last reset.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// The episode limit.
    pub fn max_steps(&self) -> u32 {
        self.max_steps
    }

    /// Distance from the sphere to the goal.
    pub fn distance(&self) -> f64 {
        let [x, y] = self.position();
        (x - self.goal[0] as f64).hypot(y - self.goal[1] as f64)
    }

    fn write_obs(&self, obs: &mut [f32]) {
        let (q, v) = (self.data.qpos(), self.data.qvel());
        obs[0] = q[0] as f32;
        obs[1] = q[1] as f32;
        obs[2] = v[0] as f32;
        obs[3] = v[1] as f32;
    }

    fn end_info(&self, distance: f64) -> Value {
        json!({ "distance": distance, "success": distance <= GOAL_THRESHOLD })
    }
}

fn check_len(what: &str, got: usize, want: usize) -> Result<()> {
    if got == want { Ok(()) } else { Err(Error::invalid(format!("{what} has {got} values, expected {want}"))) }
}

/// Reads an optional `[x, y]` option with both coordinates finite and within `±limit`.
fn point_option(options: &Value, key: &str, limit: f64) -> Result<Option<[f64; 2]>> {
    let Some(v) = options.get(key) else {
        return Ok(None);
    };
    let bad = || Error::invalid(format!("option '{key}' must be an array of 2 numbers within ±{limit}, got {v}"));
    let arr = v.as_array().filter(|a| a.len() == 2).ok_or_else(bad)?;
    let mut p = [0.0; 2];
    for (out, item) in p.iter_mut().zip(arr) {
        let x = item.as_f64().filter(|x| x.is_finite() && x.abs() <= limit).ok_or_else(bad)?;
        *out = x;
    }
    Ok(Some(p))
}

fn sample_point(rng: &mut Rng) -> [f64; 2] {
    [rng.uniform(-SAMPLE_HALF_SIZE, SAMPLE_HALF_SIZE), rng.uniform(-SAMPLE_HALF_SIZE, SAMPLE_HALF_SIZE)]
}

fn round_goal(p: [f64; 2]) -> [f32; 2] {
    [p[0] as f32, p[1] as f32]
}

impl Env for PointMassEnv {
    fn spec(&self) -> EnvSpec {
        let m = self.model().ffi();
        let timestep = m.opt.timestep;
        let bound = ARENA_HALF_SIZE as f32;
        EnvSpec {
            id: ENV_ID.into(),
            observation: BoxSpace {
                dim: OBS_DIM,
                low: vec![Some(-bound), Some(-bound), None, None],
                high: vec![Some(bound), Some(bound), None, None],
            },
            action: BoxSpace::uniform(ACT_DIM, -1.0, 1.0),
            goal: BoxSpace::uniform(GOAL_DIM, -bound, bound),
            max_steps: self.max_steps,
            dt: timestep * FRAME_SKIP as f64,
            success: SuccessMetric {
                kind: "goal_distance".into(),
                threshold: Some(GOAL_THRESHOLD),
                score: "success rate × 100".into(),
            },
            position_indices: vec![0, 1],
            state: true,
            render_text: true,
            extra: json!({
                "observation": ["x", "y", "vx", "vy"],
                "action": ["force_x", "force_y"],
                "info": "step returns info only on the step that ends the episode (terminated or truncated): {distance, success}; other steps return none",
                "reward": "1 on the step the sphere comes within the threshold of the goal (then terminated), else 0",
                "reset_options": {
                    "start": format!("[x, y] with |x|, |y| <= {START_LIMIT}"),
                    "goal": format!("[x, y] with |x|, |y| <= {ARENA_HALF_SIZE}"),
                },
                "sampling": { "half_size": SAMPLE_HALF_SIZE, "min_start_goal_distance": MIN_START_GOAL_DISTANCE },
                "arena_half_size": ARENA_HALF_SIZE,
                "ball_radius": BALL_RADIUS,
                "timestep": timestep,
                "frame_skip": FRAME_SKIP,
                "integrator": "Euler",
                "mujoco_version": mujoco_rs::mujoco_version(),
                "render_legend": { "#": "wall", "@": "agent", "G": "goal", ".": "predicted", "*": "trail", "g": "overlay goal", "+": "cursor", "?": "other overlay" },
            }),
            training_goal: None,
        }
    }

    fn reset(&mut self, seed: u64, options: &Value, obs: &mut [f32]) -> Result<Value> {
        check_len("observation buffer", obs.len(), OBS_DIM)?;
        if let Some(map) = options.as_object() {
            if let Some(key) = map.keys().find(|k| *k != "start" && *k != "goal") {
                return Err(Error::invalid(format!("unknown reset option '{key}' (known: start, goal)")));
            }
        } else if !options.is_null() {
            return Err(Error::invalid(format!("reset options must be a JSON object, got {options}")));
        }
        let start_opt = point_option(options, "start", START_LIMIT)?;
        let goal_opt = point_option(options, "goal", ARENA_HALF_SIZE)?;

        let mut rng = Rng::new(seed);
        let start = start_opt.unwrap_or_else(|| sample_point(&mut rng));
        let goal = match goal_opt {
            Some(g) => round_goal(g),
            None => {
                let mut g = round_goal(sample_point(&mut rng));
                for _ in 0..64 {
                    let d = (g[0] as f64 - start[0]).hypot(g[1] as f64 - start[1]);
                    if d >= MIN_START_GOAL_DISTANCE {
                        break;
                    }
                    g = round_goal(sample_point(&mut rng));
                }
                g
            }
        };

        self.data.reset();
        {
            let q = self.data.qpos_mut();
            q[0] = start[0];
            q[1] = start[1];
        }
        self.data.forward();
        self.goal = goal;
        self.steps = 0;
        self.rng = rng;
        self.write_obs(obs);
        let d = self.distance();
        Ok(json!({
            "distance": d,
            "success": d <= GOAL_THRESHOLD,
            "start": start,
            "goal": goal,
            "seed": seed,
        }))
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Step> {
        check_len("action", action.len(), ACT_DIM)?;
        check_len("observation buffer", obs.len(), OBS_DIM)?;
        if let Some(i) = action.iter().position(|a| !a.is_finite()) {
            return Err(Error::invalid(format!("action[{i}] is {}", action[i])));
        }
        {
            let ctrl = self.data.ctrl_mut();
            ctrl[0] = action[0].clamp(-1.0, 1.0) as f64;
            ctrl[1] = action[1].clamp(-1.0, 1.0) as f64;
        }
        for _ in 0..FRAME_SKIP {
            self.data.step();
        }
        self.steps = self.steps.saturating_add(1);
        self.write_obs(obs);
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
        check_len("goal", goal.len(), GOAL_DIM)?;
        let limit = ARENA_HALF_SIZE as f32;
        if let Some(i) = goal.iter().position(|g| !(g.is_finite() && g.abs() <= limit)) {
            return Err(Error::invalid(format!("goal[{i}] = {} is outside ±{limit}", goal[i])));
        }
        self.goal = [goal[0], goal[1]];
        Ok(())
    }

    fn goal(&self, out: &mut [f32]) -> Result<()> {
        check_len("goal buffer", out.len(), GOAL_DIM)?;
        out.copy_from_slice(&self.goal);
        Ok(())
    }

    /// Layout (little-endian): `"APMS"`, version `u32` (1), MuJoCo state spec `u32`
    /// (`mjSTATE_INTEGRATION`), MuJoCo value count `u32` (n), step count `u32`, RNG 32 bytes,
    /// goal 2 × `f32`, then the n `f64` of `mj_getState`.
    fn state(&self) -> Result<Vec<u8>> {
        let n = self.model().state_size(MJ_STATE_SPEC);
        let mut mj = vec![0.0f64; n];
        self.data
            .try_read_state_into(MJ_STATE_SPEC, &mut mj)
            .map_err(|e| Error::failed(format!("reading the MuJoCo state: {e}")))?;
        let mut out = Vec::with_capacity(STATE_HEADER_LEN + 8 * n);
        out.extend_from_slice(&STATE_MAGIC);
        out.extend_from_slice(&STATE_VERSION.to_le_bytes());
        out.extend_from_slice(&MJ_STATE_SPEC.to_le_bytes());
        out.extend_from_slice(&(n as u32).to_le_bytes());
        out.extend_from_slice(&self.steps.to_le_bytes());
        out.extend_from_slice(&self.rng.to_bytes());
        for g in self.goal {
            out.extend_from_slice(&g.to_le_bytes());
        }
        for v in &mj {
            out.extend_from_slice(&v.to_le_bytes());
        }
        debug_assert_eq!(out.len(), STATE_HEADER_LEN + 8 * n);
        Ok(out)
    }

    fn set_state(&mut self, state: &[u8]) -> Result<()> {
        let u32_at = |i: usize| u32::from_le_bytes(state[i..i + 4].try_into().unwrap());
        if state.len() < STATE_HEADER_LEN {
            return Err(Error::invalid(format!(
                "state has {} bytes, shorter than the {STATE_HEADER_LEN}-byte header",
                state.len()
            )));
        }
        if state[0..4] != STATE_MAGIC {
            return Err(Error::invalid("state does not start with the point-mass magic 'APMS'"));
        }
        if u32_at(4) != STATE_VERSION {
            return Err(Error::invalid(format!(
                "state version {} is not the supported version {STATE_VERSION}",
                u32_at(4)
            )));
        }
        if u32_at(8) != MJ_STATE_SPEC {
            return Err(Error::invalid(format!(
                "state holds MuJoCo components {:#x}, expected {MJ_STATE_SPEC:#x}",
                u32_at(8)
            )));
        }
        let n = self.model().state_size(MJ_STATE_SPEC);
        if u32_at(12) as usize != n {
            return Err(Error::invalid(format!("state holds {} MuJoCo values, this model has {n}", u32_at(12))));
        }
        let want = STATE_HEADER_LEN + 8 * n;
        if state.len() != want {
            return Err(Error::invalid(format!("state has {} bytes, expected {want}", state.len())));
        }
        let steps = u32_at(16);
        let rng = Rng::from_bytes(state[20..52].try_into().unwrap());
        let goal = [
            f32::from_le_bytes(state[52..56].try_into().unwrap()),
            f32::from_le_bytes(state[56..60].try_into().unwrap()),
        ];
        if !goal.iter().all(|g| g.is_finite() && g.abs() <= ARENA_HALF_SIZE as f32) {
            return Err(Error::invalid(format!("state holds an invalid goal {goal:?}")));
        }
        self.state_buf.resize(n, 0.0);
        for (i, (dst, chunk)) in self.state_buf.iter_mut().zip(state[STATE_HEADER_LEN..].chunks_exact(8)).enumerate() {
            let v = f64::from_le_bytes(chunk.try_into().unwrap());
            if !v.is_finite() {
                return Err(Error::invalid(format!("state holds a non-finite MuJoCo value at index {i}")));
            }
            *dst = v;
        }
        self.data
            .set_state(&self.state_buf, MJ_STATE_SPEC)
            .map_err(|e| Error::invalid(format!("restoring the MuJoCo state: {e}")))?;
        self.steps = steps;
        self.rng = rng;
        self.goal = goal;
        Ok(())
    }

    /// Walls are `#` (a border, when the grid is at least 3×3), the interior maps `[-1, 1]²`
    /// with +y up. Drawn in order: overlay trail `*`, predicted `.`, overlay goal `g`, the goal
    /// `G`, the agent `@`, then cursors `+` on top. Points outside the arena are skipped.
    fn render_text(&self, cols: u32, rows: u32, overlay: &[AugurOverlayPoint]) -> Result<String> {
        // Bound the work for absurd sizes; the contract is "at most", so clipping is allowed.
        let (cols, rows) = (cols.min(4096) as usize, rows.min(4096) as usize);
        if cols == 0 || rows == 0 {
            return Ok(String::new());
        }
        let mut grid = vec![b' '; cols * rows];
        let bordered = cols >= 3 && rows >= 3;
        let (x0, y0, w, h) = if bordered { (1, 1, cols - 2, rows - 2) } else { (0, 0, cols, rows) };
        if bordered {
            for c in 0..cols {
                grid[c] = b'#';
                grid[(rows - 1) * cols + c] = b'#';
            }
            for r in 0..rows {
                grid[r * cols] = b'#';
                grid[r * cols + cols - 1] = b'#';
            }
        }
        let half = ARENA_HALF_SIZE;
        let cell = |x: f64, y: f64| -> Option<usize> {
            if !(x.is_finite() && y.is_finite()) || x.abs() > half || y.abs() > half {
                return None;
            }
            let c = (((x + half) / (2.0 * half) * w as f64).floor() as usize).min(w - 1);
            let r = (((half - y) / (2.0 * half) * h as f64).floor() as usize).min(h - 1);
            Some((y0 + r) * cols + x0 + c)
        };
        let draw = |grid: &mut [u8], x: f64, y: f64, ch: u8| {
            if let Some(i) = cell(x, y) {
                grid[i] = ch;
            }
        };
        // (layer, glyph): lower layers are drawn first; cursors (layer 4) go on top of the agent.
        let style = |k: AugurOverlayKind| match k {
            AugurOverlayKind::TRAIL => (0, b'*'),
            AugurOverlayKind::PREDICTED => (2, b'.'),
            AugurOverlayKind::GOAL => (3, b'g'),
            AugurOverlayKind::CURSOR => (4, b'+'),
            _ => (1, b'?'),
        };
        for layer in 0..4 {
            for p in overlay {
                let (l, ch) = style(p.kind);
                if l == layer {
                    draw(&mut grid, p.x as f64, p.y as f64, ch);
                }
            }
        }
        draw(&mut grid, self.goal[0] as f64, self.goal[1] as f64, b'G');
        let [ax, ay] = self.position();
        // The soft walls let the sphere's centre sit a hair outside ±1 at most; keep it visible.
        draw(&mut grid, ax.clamp(-half, half), ay.clamp(-half, half), b'@');
        for p in overlay.iter().filter(|p| style(p.kind).0 == 4) {
            draw(&mut grid, p.x as f64, p.y as f64, b'+');
        }
        let mut out = String::with_capacity(rows * (cols + 1));
        for (r, line) in grid.chunks_exact(cols).enumerate() {
            if r > 0 {
                out.push('\n');
            }
            // Only ASCII bytes were written.
            out.extend(line.iter().map(|&b| b as char));
        }
        Ok(out)
    }
}

/// The registration `export_plugin!` uses; also handy for hosts that link the crate.
pub fn create(id: &str, config: &Value) -> Result<Box<dyn Env>> {
    if id != ENV_ID {
        return Err(Error::invalid(format!("this plugin offers '{ENV_ID}', not '{id}'")));
    }
    Ok(Box::new(PointMassEnv::new(config)?))
}

augur_plugin::export_plugin! {
    name: "mujoco-pointmass",
    version: env!("CARGO_PKG_VERSION"),
    envs: [EnvRegistration::new(
        ENV_ID,
        "MuJoCo point mass (sphere on a walled 2×2 m plane, two slide joints and motors) reaching a 2-D goal",
        create,
    )],
    models: [],
}

#[cfg(test)]
mod tests;
