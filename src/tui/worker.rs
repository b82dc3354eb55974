//! The rollout worker. The UI thread never calls into a plugin: the rollout worker owns the env
//! and the rollout model, training jobs ([`crate::core::jobs`]) own theirs, and the script
//! worker ([`super::script`]) owns the script engine. Commands go in over bounded channels; results come
//! back as coalesced snapshots in a [`Mailbox`] (the newest one wins) plus bounded log events.

pub use crate::core::Mailbox;
pub use crate::core::jobs::{EvalScore, JobView as TrainView, MAX_POINTS, TrainState, Weights, push_thinned};
pub use crate::core::presets::{collect_demos, create_model, model_config};

use crate::core::ShownModel;
use crate::core::command::MirrorStep;
use crate::core::presets::position;
use crate::data::normalize::{Normalization, StateNormalization};
use crate::plugin_host::StepOutcome;
use crate::plugin_host::{EnvFactory, EnvInstance, ModelFactory, ModelInstance};
use crate::rollout::{ContextBuffer, Episode, eval_projection, model_goal_dim};
use augur_plugin::abi::{AugurOverlayKind, AugurOverlayPoint};
use augur_plugin::spec::EnvSpec;
use augur_plugin::{Rng, TensorData};
use serde_json::{Value, json};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    Info,
    Warn,
    Error,
    Print,
}

/// Log lines and one-off notices from any worker (bounded; overflow is counted, not queued).
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    Log(Level, String),
    /// A rollout worker turned a click into a goal point; the UI sets it on every rollout (so
    /// both sides of a comparison get the same goal).
    GoalPicked(Vec<f32>),
}

#[derive(Clone)]
pub struct EventSink {
    tx: SyncSender<Event>,
    pub dropped: Arc<AtomicU64>,
    /// Put before every log line (which side of a comparison said it).
    prefix: &'static str,
}

impl EventSink {
    pub fn channel(cap: usize) -> (Self, Receiver<Event>) {
        let (tx, rx) = sync_channel(cap);
        (Self { tx, dropped: Arc::new(AtomicU64::new(0)), prefix: "" }, rx)
    }
    /// The same sink, tagging log lines with `prefix`.
    pub fn with_prefix(&self, prefix: &'static str) -> Self {
        Self { prefix, ..self.clone() }
    }
    pub fn log(&self, level: Level, msg: impl Into<String>) {
        self.send(Event::Log(level, format!("{}{}", self.prefix, msg.into())));
    }
    pub fn send(&self, e: Event) {
        if let Err(TrySendError::Full(_)) = self.tx.try_send(e) {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

// ---------------------------------------------------------------- rollout worker

/// What a rollout worker publishes about its play position, so that two workers playing side
/// by side (a model comparison) never get more than one step apart.
#[derive(Debug, Default)]
pub struct StepClock {
    pub t: AtomicU32,
    /// Playing and not done: a peer ahead of this one waits for it.
    pub running: AtomicBool,
}

#[derive(Clone)]
pub enum RolloutCmd {
    LoadEnv(EnvFactory),
    LoadModel(ModelFactory),
    /// Model weights from a training job, with a label for the status line and the state
    /// normalisation statistics they were trained with (`None`: raw states; required when the
    /// model's config says `state_normalization: "mean_std"`).
    Weights(Box<Weights>),
    /// A scripted model (`show(m)`), built here from its config and weights.
    Show(ModelFactory, Box<ShownModel>),
    /// A step of the script rollout shown here (`ro.step()`).
    Mirror(Box<MirrorStep>),
    Step(u32),
    Play(bool),
    TogglePlay,
    /// Steps per second while playing.
    Speed(f64),
    StepBack,
    Reset(Option<u64>),
    /// Move the goal cursor by (dx, dy, dz) in units of 1/20 of the goal box.
    MoveCursor([i32; 3]),
    SetGoal(Option<Vec<f32>>),
    /// A click at (col, row) of the picture: find the goal drawn there and report it as
    /// [`Event::GoalPicked`].
    PickGoalAt(u16, u16),
    /// The other side of a comparison, whose play position this one keeps pace with.
    Peer(Option<Arc<StepClock>>),
    /// Put the goal cursor at a point (or hide it): a comparison's new side starts with the
    /// cursor where the first side has it.
    SetCursor(Option<Vec<f32>>),
    Resize(u16, u16),
    /// Load a checkpoint; the factories are searched for its `plugin_id`.
    LoadCheckpoint(PathBuf, Vec<ModelFactory>),
    SaveCheckpoint(PathBuf),
    Shutdown,
}

/// What the rollout pane and predictions pane show; rebuilt by the worker after each change.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RolloutView {
    pub env_id: Option<String>,
    pub model_id: Option<String>,
    pub weights: String,
    pub text: String,
    pub size: (u16, u16),
    pub t: u32,
    pub max_steps: u32,
    pub seed: u64,
    pub reward: f64,
    pub ret: f64,
    pub success: bool,
    pub done: bool,
    pub distance: Option<f64>,
    pub distances: Vec<f64>,
    /// What the policy predicts for the next step, and what was executed at the last step.
    pub predicted_action: Vec<f32>,
    pub executed_action: Vec<f32>,
    pub action_names: Vec<String>,
    pub predicted_path: Vec<[f32; 3]>,
    pub trail_len: usize,
    pub z_stats: Option<ZStats>,
    pub goal: Vec<f32>,
    pub cursor: Option<Vec<f32>>,
    pub playing: bool,
    pub speed: f64,
    pub history: usize,
    pub k: usize,
    pub horizon: usize,
    pub tasks: Vec<(String, bool)>,
    pub error: Option<String>,
    /// Where the model runs (`device` in its resolved config), e.g. "cpu".
    pub device: Option<String>,
    /// The goal was set by the user (cursor, click, `goal`), not drawn by the reset.
    pub goal_set_by_user: bool,
    /// What the model's config asks for (`state_normalization`); `None` without a model.
    pub state_normalization: Option<StateNormalization>,
    /// The statistics the rollout context normalises states and goals with (the training
    /// sampler's, or a checkpoint's); `None` for raw states or a `mean_std` model not trained yet.
    pub normalization: Option<Arc<Normalization>>,
    /// The mask pattern the weights were trained with: the TUI's own training mask for weights
    /// from a training job, the header's for a checkpoint; `None` when unknown (untrained).
    pub mask: Option<String>,
    /// The goal sampler it was trained with (scripted models), for the status bar.
    pub goal_sampler: Option<String>,
    /// The script model on show (its uid; 0 for the workbench's own models).
    pub model_uid: u64,
    /// The model's training step (what a saved checkpoint records).
    pub training_step: u64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ZStats {
    pub mean: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
    pub norm: f64,
}

impl ZStats {
    pub fn of(xs: &[f32]) -> Option<Self> {
        if xs.is_empty() {
            return None;
        }
        let n = xs.len() as f64;
        let mean = xs.iter().map(|&x| x as f64).sum::<f64>() / n;
        let var = xs.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / n;
        let min = xs.iter().fold(f64::INFINITY, |a, &x| a.min(x as f64));
        let max = xs.iter().fold(f64::NEG_INFINITY, |a, &x| a.max(x as f64));
        let norm = xs.iter().map(|&x| (x as f64).powi(2)).sum::<f64>().sqrt();
        Some(Self { mean, std: var.sqrt(), min, max, norm })
    }
}

struct Snapshot {
    state: Vec<u8>,
    ctx: Option<ContextBuffer>,
    obs: Vec<f32>,
    t: u32,
    ret: f64,
    success: bool,
    trail: usize,
    executed: Vec<f32>,
}

struct Rollout {
    env: Option<EnvInstance>,
    model: Option<ModelInstance>,
    /// The model's normalisation statistics (attached to every context built for it).
    norm: Option<Arc<Normalization>>,
    /// A state of the model's training data, for full-state goals.
    template: Option<Vec<f32>>,
    ctx: Option<ContextBuffer>,
    obs: Vec<f32>,
    view: RolloutView,
    trail: Vec<[f32; 3]>,
    history: Vec<Snapshot>,
    rng: Rng,
    events: EventSink,
    /// The model's action for the context `predict` last saw (the action it returned beside its
    /// predictions), so the next step does not run the model again on the same context.
    act_cache: Option<ActCache>,
}

struct ActCache {
    fields: Vec<(String, augur_plugin::Tensor)>,
    action: Vec<f32>,
}

const MAX_HISTORY: usize = 2000;

impl Rollout {
    fn new(events: EventSink) -> Self {
        Self {
            env: None,
            model: None,
            norm: None,
            template: None,
            ctx: None,
            obs: vec![],
            view: RolloutView { speed: 10.0, ..Default::default() },
            trail: vec![],
            history: vec![],
            rng: Rng::new(7),
            events,
            act_cache: None,
        }
    }

    fn spec(&self) -> Option<&EnvSpec> {
        self.env.as_ref().map(|e| e.spec())
    }

    fn fail(&mut self, what: &str, e: impl std::fmt::Display) {
        let msg = format!("{what}: {e}");
        self.events.log(Level::Error, msg.clone());
        self.view.error = Some(msg);
        self.view.playing = false;
    }

    fn load_env(&mut self, f: EnvFactory) {
        match EnvInstance::create(&f, &json!({})) {
            Ok(env) => {
                let spec = env.spec().clone();
                self.events.log(
                    Level::Info,
                    format!(
                        "env {} loaded (obs {}, act {}, goal {}, max {})",
                        spec.id, spec.observation.dim, spec.action.dim, spec.goal.dim, spec.max_steps
                    ),
                );
                self.view.env_id = Some(spec.id.clone());
                self.view.max_steps = spec.max_steps;
                self.view.action_names = spec
                    .extra
                    .get("action")
                    .and_then(Value::as_array)
                    .map(|a| a.iter().filter_map(|x| x.as_str().map(String::from)).collect())
                    .unwrap_or_default();
                self.env = Some(env);
                if let Some(m) = &self.model
                    && m.description().action_dim != spec.action.dim
                {
                    self.events.log(Level::Warn, "the loaded model does not fit this env; it was dropped");
                    self.model = None;
                    self.set_norm(None);
                    self.view.model_id = None;
                    self.view.device = None;
                    self.view.state_normalization = None;
                }
                self.view.cursor = None;
                self.reset(Some(self.view.seed));
            }
            Err(e) => self.fail("load env", e),
        }
    }

    fn load_model(&mut self, f: ModelFactory) {
        let Some(spec) = self.spec().cloned() else {
            self.fail("load model", "pick an env first");
            return;
        };
        match create_model(&f, &spec, &model_config(&f, &spec)) {
            Ok(m) => {
                self.describe_model(&m, &f.id);
                // A fresh model has seen no data: no statistics until the trainer sends some.
                self.set_norm(None);
                self.template = None;
                self.view.mask = None;
                self.view.goal_sampler = None;
                self.view.model_uid = 0;
                self.view.training_step = 0;
                self.view.weights = "untrained".into();
                self.events
                    .log(Level::Info, format!("model {} created (k {}, L {})", f.id, self.view.k, self.view.horizon));
                self.model = Some(m);
                self.reset(Some(self.view.seed));
            }
            Err(e) => self.fail("load model", e),
        }
    }

    /// The view's model fields (id, k, L, device, normalisation mode) from its resolved config.
    fn describe_model(&mut self, m: &ModelInstance, id: &str) {
        let d = m.description();
        self.view.state_normalization = d.normalization().ok();
        self.view.k = d.context_length();
        self.view.horizon = d.horizon().unwrap_or(0);
        self.view.device = Some(d.device());
        self.view.model_id = Some(id.to_string());
    }

    /// A scripted model (`show(m)`): the same plugin and config, its weights when it has some.
    fn show_model(&mut self, f: ModelFactory, shown: ShownModel) {
        if self.env.is_none() {
            return self.fail("show model", "the panes have no env (e picks one)");
        }
        let mut m = match ModelInstance::create(&f, &shown.config) {
            Ok(m) => m,
            Err(e) => return self.fail("show model", e),
        };
        if let Some(spec) = self.spec()
            && m.description().action_dim != spec.action.dim
        {
            let msg = format!(
                "{} acts in {} dims, {} takes {}",
                shown.label,
                m.description().action_dim,
                spec.id,
                spec.action.dim
            );
            return self.fail("show model", msg);
        }
        let desc = m.description().clone();
        if (shown.weights.is_some() || shown.normalization.is_some())
            && let Err(e) = crate::rollout::check_normalization(&desc.id, &desc.config, shown.normalization.as_deref())
        {
            return self.fail("show model", e);
        }
        if let Some(b) = &shown.weights
            && let Err(e) = m.load(b)
        {
            return self.fail("show model", e);
        }
        self.describe_model(&m, &f.id);
        self.set_norm(if shown.weights.is_some() { shown.normalization.clone() } else { None });
        self.view.mask = shown.mask.clone();
        self.view.goal_sampler = shown.goal.clone();
        self.view.model_uid = shown.uid;
        self.view.training_step = shown.step;
        self.template = shown.template.clone();
        self.view.weights =
            if shown.weights.is_some() { shown.label.clone() } else { format!("{} (untrained)", shown.label) };
        self.events.log(Level::Info, format!("showing {}", shown.label));
        self.model = Some(m);
        self.reset(Some(self.view.seed));
    }

    fn weights(&mut self, w: Weights) {
        self.act_cache = None;
        let Some(m) = self.model.as_mut() else {
            return self.fail("load weights", "no model loaded");
        };
        let desc = m.description();
        if let Err(e) = crate::rollout::check_normalization(&desc.id, &desc.config, w.normalization.as_deref()) {
            return self.fail("load weights", e);
        }
        let Weights { bytes, label, normalization: norm, mask, step, template } = w;
        match m.load(&bytes) {
            Ok(()) => {
                self.view.weights = label;
                self.view.training_step = step;
                if mask.is_some() {
                    self.view.mask = mask;
                }
                if template.is_some() {
                    self.template = template;
                }
                // The episode goes on: the context keeps raw states, only what the model is
                // shown changes.
                self.set_norm(norm);
                if let Some(c) = self.ctx.take() {
                    match self.with_norm(c) {
                        Ok(c) => self.ctx = Some(c),
                        Err(e) => return self.fail("load weights", e),
                    }
                }
                self.predict();
                self.render();
            }
            Err(e) => self.fail("load weights", e),
        }
    }

    /// The statistics the model's contexts are normalised with, and the view's copy of them.
    fn set_norm(&mut self, norm: Option<Arc<Normalization>>) {
        self.view.normalization = norm.clone();
        self.norm = norm;
    }

    /// The env goal in the model's goal space: the one projection scripts and evaluation use.
    fn model_goal(&self, spec: &EnvSpec, env_goal: &[f32]) -> Result<Vec<f32>, String> {
        let gd = self
            .model
            .as_ref()
            .and_then(|m| m.description().config.get("goal_dim").and_then(Value::as_u64))
            .map(|g| g as usize)
            .unwrap_or_else(|| model_goal_dim(spec));
        Ok(eval_projection(spec, gd, self.template.as_deref())?.project(env_goal))
    }

    /// `c` with the model's current statistics attached.
    fn with_norm(&self, c: ContextBuffer) -> Result<ContextBuffer, String> {
        c.with_normalization(self.norm.clone())
    }

    fn reset(&mut self, seed: Option<u64>) {
        self.act_cache = None;
        let seed = seed.unwrap_or_else(|| self.view.seed.wrapping_add(1));
        self.view.seed = seed;
        let Some(env) = self.env.as_mut() else { return };
        let r = env.reset(seed, &Value::Null);
        let (obs, _) = match r {
            Ok(x) => x,
            Err(e) => return self.fail("reset", e),
        };
        let goal = env.goal().unwrap_or_default();
        let spec = env.spec().clone();
        self.obs = obs;
        self.view.goal = goal.clone();
        self.view.goal_set_by_user = false;
        self.view.t = 0;
        self.view.ret = 0.0;
        self.view.reward = 0.0;
        self.view.success = false;
        self.view.done = false;
        self.view.error = None;
        self.view.executed_action = vec![0.0; spec.action.dim];
        self.view.distances.clear();
        self.trail.clear();
        self.history.clear();
        self.trail.extend(position(&spec, &self.obs));
        let ctx = self.model.as_ref().map(|m| {
            let k = m.description().context_length();
            let model_goal = self.model_goal(&spec, &goal)?;
            let mut c = ContextBuffer::new(1, k, spec.observation.dim, spec.action.dim, model_goal.len())
                .with_normalization(self.norm.clone())?;
            c.reset(0, &self.obs, &model_goal, 1.0);
            Ok::<_, String>(c)
        });
        let failed = match ctx.transpose() {
            Ok(c) => {
                self.ctx = c;
                None
            }
            Err(e) => {
                self.ctx = None;
                Some(e)
            }
        };
        self.after_step();
        if let Some(e) = failed {
            self.fail("reset", e);
        }
    }

    /// The action for the current context: the model's, or a seeded random one.
    fn policy_action(&mut self) -> Result<Vec<f32>, String> {
        let spec = self.spec().cloned().ok_or("no env")?;
        let a = match (self.model.as_mut(), self.ctx.as_ref()) {
            (Some(m), Some(c)) => {
                let fields = c.fields(&m.description().context)?;
                match self.act_cache.take() {
                    // The same model and weights (the cache is dropped when they change) on the same
                    // context: the same action.
                    Some(cached) if cached.fields == fields => cached.action,
                    _ => m.act(&fields, 1).map_err(|e| e.to_string())?,
                }
            }
            // Only when building the context failed (see `reset`): never act at random for it.
            (Some(_), None) => {
                return Err("the model has no context (reset the episode after fixing the error above)".into());
            }
            _ => (0..spec.action.dim).map(|_| (self.rng.normal() as f32 * 0.5).clamp(-1.0, 1.0)).collect(),
        };
        Ok(a.iter()
            .enumerate()
            .map(|(i, &v)| if v.is_finite() { v.clamp(spec.action.low(i), spec.action.high(i)) } else { 0.0 })
            .collect())
    }

    fn step(&mut self) {
        self.step_with(None)
    }

    /// One step: the model's action, or a script rollout's (`mirror`), after which the env
    /// takes the script env's state when it sent one.
    fn step_with(&mut self, mirror: Option<MirrorStep>) {
        if self.env.is_none() {
            return self.fail("step", "pick an env first (e)");
        }
        if self.view.done {
            self.view.playing = false;
            return;
        }
        let a = match &mirror {
            Some(m) => m.action.clone(),
            None => match self.policy_action() {
                Ok(a) => a,
                Err(e) => return self.fail("act", e),
            },
        };
        let env = self.env.as_mut().unwrap();
        if self.history.len() >= MAX_HISTORY {
            self.history.remove(0);
        }
        let state = if env.spec().state { env.state().ok() } else { None };
        if let Some(state) = state {
            self.history.push(Snapshot {
                state,
                ctx: self.ctx.clone(),
                obs: self.obs.clone(),
                t: self.view.t,
                ret: self.view.ret,
                success: self.view.success,
                trail: self.trail.len(),
                executed: self.view.executed_action.clone(),
            });
        }
        let mut tr = match env.step(&a) {
            Ok(t) => t,
            Err(e) => return self.fail("step", e),
        };
        if let Some(MirrorStep { state: Some(state), observation, .. }) = mirror {
            if let Err(e) = env.set_state(&state) {
                return self.fail("mirror the script's step", e);
            }
            if observation.len() == tr.observation.len() {
                tr.observation = observation;
            }
        }
        let spec = env.spec().clone();
        self.view.reward = tr.reward;
        let mut tally = Episode { t: self.view.t, ret: self.view.ret, success: self.view.success, done: false };
        tally.record(&spec, &StepOutcome { reward: tr.reward, terminated: tr.terminated, truncated: tr.truncated });
        (self.view.t, self.view.ret, self.view.success, self.view.done) =
            (tally.t, tally.ret, tally.success, tally.done);
        if let Some(tasks) = tr.info.get("tasks_completed").and_then(Value::as_array) {
            let done: Vec<String> = tasks.iter().filter_map(|x| x.as_str().map(String::from)).collect();
            let all = spec.extra.get("tasks").and_then(Value::as_array).cloned().unwrap_or_default();
            self.view.tasks =
                all.iter().filter_map(|x| x.as_str()).map(|t| (t.to_string(), done.iter().any(|d| d == t))).collect();
        }
        if let Some(c) = self.ctx.as_mut() {
            c.record_step(0, &a, tr.reward, &tr.observation);
        }
        self.view.executed_action = a;
        self.obs = tr.observation;
        self.trail.extend(position(&spec, &self.obs));
        if self.view.done {
            self.view.playing = false;
            self.events.log(
                Level::Info,
                format!("episode done at t={} return {:.2} success {}", self.view.t, self.view.ret, self.view.success),
            );
        }
        self.after_step();
    }

    fn step_back(&mut self) {
        let Some(s) = self.history.pop() else {
            self.events.log(Level::Warn, "nothing to step back to");
            return;
        };
        let env = self.env.as_mut().unwrap();
        if let Err(e) = env.set_state(&s.state) {
            return self.fail("step back", e);
        }
        // The snapshot's context may predate the statistics now in use (weights arrived since).
        self.ctx = match s.ctx.map(|c| self.with_norm(c)).transpose() {
            Ok(c) => c,
            Err(e) => return self.fail("step back", e),
        };
        self.obs = s.obs;
        self.view.t = s.t;
        self.view.ret = s.ret;
        self.view.success = s.success;
        self.view.done = false;
        self.view.executed_action = s.executed;
        self.trail.truncate(s.trail);
        self.view.distances.pop();
        self.view.distances.pop();
        self.after_step();
    }

    fn predict(&mut self) {
        self.act_cache = None;
        self.view.predicted_path.clear();
        self.view.z_stats = None;
        let Some(spec) = self.spec().cloned() else { return };
        let (Some(m), Some(c)) = (self.model.as_mut(), self.ctx.as_ref()) else {
            self.view.predicted_action.clear();
            return;
        };
        let Ok(fields) = c.fields(&m.description().context) else { return };
        match m.predict(&fields) {
            Ok(mut preds) => {
                // A model that returns its action among its predictions is not asked twice.
                let action = preds.iter().find(|(n, _)| n == "action").and_then(|(_, t)| match &t.data {
                    TensorData::F32(v) => Some(v.clone()),
                    _ => None,
                });
                match action {
                    Some(a) => self.act_cache = Some(ActCache { fields: fields.clone(), action: a }),
                    None => {
                        if let Ok(a) = m.act(&fields, 1) {
                            self.view.predicted_action = a;
                        }
                    }
                }
                // State-valued outputs back in raw units (what the env draws).
                c.raw_predictions(&mut preds);
                for (name, t) in preds {
                    match (name.as_str(), &t.data) {
                        ("future_states", TensorData::F32(v)) if t.shape.len() == 3 => {
                            let od = t.shape[2] as usize;
                            let l = t.shape[1] as usize;
                            self.view.predicted_path = (0..l)
                                .filter_map(|j| v.get(j * od..(j + 1) * od))
                                .filter_map(|s| if s.len() == spec.observation.dim { position(&spec, s) } else { None })
                                .collect();
                        }
                        ("action", TensorData::F32(v)) => {
                            self.view.predicted_action = v.iter().take(spec.action.dim).copied().collect()
                        }
                        ("latents", TensorData::F32(v)) => self.view.z_stats = ZStats::of(v),
                        _ => {}
                    }
                }
            }
            Err(e) => {
                self.events.log(Level::Warn, format!("predict: {e}"));
                if let Ok(a) = m.act(&fields, 1) {
                    self.view.predicted_action = a;
                }
            }
        }
    }

    fn after_step(&mut self) {
        let Some(spec) = self.spec().cloned() else { return };
        let pos = position(&spec, &self.obs);
        self.view.distance = pos.map(|p| {
            let g = &self.view.goal;
            (0..g.len().min(spec.position_indices.len()))
                .map(|i| (p[i] - g[i]) as f64)
                .map(|d| d * d)
                .sum::<f64>()
                .sqrt()
        });
        if let Some(d) = self.view.distance {
            self.view.distances.push(d);
        }
        self.view.history = self.history.len();
        self.view.trail_len = self.trail.len();
        self.predict();
        self.render();
    }

    fn overlay(&self) -> Vec<AugurOverlayPoint> {
        let pt = |p: &[f32], kind| AugurOverlayPoint {
            x: p[0],
            y: p.get(1).copied().unwrap_or(0.0),
            z: p.get(2).copied().unwrap_or(0.0),
            kind,
        };
        let mut o: Vec<AugurOverlayPoint> = self.trail.iter().map(|p| pt(p, AugurOverlayKind::TRAIL)).collect();
        o.extend(self.view.predicted_path.iter().map(|p| pt(p, AugurOverlayKind::PREDICTED)));
        if (2..=3).contains(&self.view.goal.len()) {
            o.push(pt(&self.view.goal, AugurOverlayKind::GOAL));
        }
        if let Some(c) = &self.view.cursor {
            o.push(pt(c, AugurOverlayKind::CURSOR));
        }
        o
    }

    fn render(&mut self) {
        let (w, h) = self.view.size;
        let overlay = self.overlay();
        let Some(env) = self.env.as_mut() else { return };
        if w == 0 || h == 0 || !env.spec().render_text {
            self.view.text.clear();
            return;
        }
        match env.render_text(w as u32, h as u32, &overlay) {
            Ok(t) => self.view.text = t,
            Err(e) => self.view.text = format!("render failed: {e}"),
        }
    }

    fn move_cursor(&mut self, d: [i32; 3]) {
        let Some(spec) = self.spec().cloned() else { return };
        let gd = spec.goal.dim;
        if !(2..=3).contains(&gd) {
            self.events.log(Level::Warn, format!("goal cursor needs a 2-D or 3-D goal; {} has {gd}", spec.id));
            return;
        }
        let mut c = self.view.cursor.clone().unwrap_or_else(|| self.view.goal.clone());
        for i in 0..gd {
            let (lo, hi) = (spec.goal.low(i), spec.goal.high(i));
            let step = if lo.is_finite() && hi.is_finite() && hi > lo { (hi - lo) / 20.0 } else { 0.25 };
            c[i] += d[i] as f32 * step;
            if lo.is_finite() && hi.is_finite() {
                c[i] = c[i].clamp(lo, hi);
            }
        }
        self.view.cursor = Some(c);
        self.render();
    }

    /// Turns a click on the picture into a goal point (see [`super::goal_pick`]) and reports it;
    /// the UI then sets it like any other goal. Renders only; the env state is not touched.
    fn pick_goal_at(&mut self, col: u16, row: u16) {
        let (w, h) = self.view.size;
        let Some(env) = self.env.as_mut() else {
            return self.events.log(Level::Warn, "pick an env (e) before placing a goal");
        };
        let spec = env.spec().clone();
        let gd = spec.goal.dim;
        if !(2..=3).contains(&gd) || !spec.render_text {
            return self.events.log(
                Level::Warn,
                format!("clicking a goal needs a drawn env with a 2-D or 3-D goal; {} has {gd}", spec.id),
            );
        }
        let base = self.view.cursor.clone().unwrap_or_else(|| self.view.goal.clone());
        if base.len() != gd || w == 0 || h == 0 {
            return;
        }
        let plain = match env.render_text(w as u32, h as u32, &[]) {
            Ok(t) => t,
            Err(e) => return self.events.log(Level::Warn, format!("goal click: render failed: {e}")),
        };
        let low: Vec<f32> = (0..gd).map(|i| spec.goal.low(i)).collect();
        let high: Vec<f32> = (0..gd).map(|i| spec.goal.high(i)).collect();
        let bounds = super::goal_pick::search_bounds(&low, &high, &base);
        let probe = |p: &[f32]| {
            let pt = AugurOverlayPoint {
                x: p[0],
                y: p[1],
                z: p.get(2).copied().unwrap_or(0.0),
                kind: AugurOverlayKind::CURSOR,
            };
            env.render_text(w as u32, h as u32, &[pt])
                .map(|t| super::goal_pick::changed_cells(&plain, &t))
                .unwrap_or_default()
        };
        match super::goal_pick::find_goal_at((col as usize, row as usize), &base, &bounds, probe) {
            Some(p) if p.miss <= super::goal_pick::MAX_MISS => self.events.send(Event::GoalPicked(p.goal)),
            Some(p) => self.events.log(Level::Warn, format!("no goal there: column {col}, row {row} of the picture is outside {}'s goal box (the nearest goal is drawn {:.0} cells away)", spec.id, p.miss)),
            None => self.events.log(Level::Warn, format!("no goal there: {} does not draw the goal cursor at this size", spec.id)),
        }
    }

    fn set_goal(&mut self, g: Option<Vec<f32>>) {
        let Some(g) = g.or_else(|| self.view.cursor.clone()) else {
            self.events.log(Level::Warn, "move the cursor (h/j/k/l) before setting the goal");
            return;
        };
        let Some(env) = self.env.as_mut() else { return };
        let spec = env.spec().clone();
        if let Err(e) = env.set_goal(&g) {
            return self.fail("set goal", e);
        }
        self.view.goal = env.goal().unwrap_or(g);
        self.view.goal_set_by_user = true;
        if self.ctx.is_some() {
            match self.model_goal(&spec, &self.view.goal) {
                Ok(g) => self.ctx.as_mut().unwrap().set_goal(0, &g),
                Err(e) => return self.fail("set goal", e),
            }
        }
        self.events.log(Level::Info, format!("goal set to {}", fmt_vec(&self.view.goal)));
        self.view.cursor = None;
        self.after_step();
    }
}

impl Rollout {
    fn load_checkpoint(&mut self, path: &std::path::Path, models: &[ModelFactory]) {
        let (h, bytes) = match crate::checkpoint::read(path) {
            Ok(x) => x,
            Err(e) => return self.fail("load checkpoint", e),
        };
        let Some(f) = models.iter().find(|f| f.id == h.plugin_id) else {
            return self.fail("load checkpoint", format!("no model plugin '{}' is loaded", h.plugin_id));
        };
        if let Some(spec) = self.spec()
            && spec.id != h.env_id
        {
            self.events.log(Level::Warn, format!("checkpoint was trained on {}, the env is {}", h.env_id, spec.id));
        }
        match ModelInstance::create(f, &h.config).and_then(|mut m| m.load(&bytes).map(|()| m)) {
            Ok(m) => {
                self.describe_model(&m, &f.id);
                // `read` checked the statistics against the config and dims.
                self.set_norm(h.normalization.map(Arc::new));
                self.template = h.goal_template.clone();
                self.view.mask = h.mask.clone();
                self.view.training_step = h.training_step;
                self.view.model_uid = 0;
                self.view.weights = format!(
                    "{} (step {})",
                    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
                    h.training_step
                );
                self.events.log(
                    Level::Info,
                    format!("checkpoint {} loaded: {} trained {} steps", path.display(), h.plugin_id, h.training_step),
                );
                self.model = Some(m);
                self.reset(Some(self.view.seed));
            }
            Err(e) => self.fail("load checkpoint", e),
        }
    }

    fn save_checkpoint(&mut self, path: &std::path::Path) {
        let (Some(m), Some(spec)) = (self.model.as_mut(), self.env.as_ref().map(|e| e.spec().clone())) else {
            return self.fail("save checkpoint", "load an env and a model first");
        };
        let desc = m.description().clone();
        let id = self.view.model_id.clone().unwrap_or_default();
        if StateNormalization::from_config(&id, &desc.config) == Ok(StateNormalization::MeanStd) && self.norm.is_none()
        {
            return self.fail(
                "save checkpoint",
                format!("{id} normalises its states (state_normalization = \"mean_std\") but has no statistics yet: train it (t) or load a checkpoint first"),
            );
        }
        let mut header = crate::checkpoint::CheckpointHeader::for_model(&desc, "", &spec.id);
        header.plugin_id = id.clone();
        if header.goal_dim == 0 {
            header.goal_dim = model_goal_dim(&spec);
        }
        header.normalization = self.norm.as_deref().cloned();
        header.training_step = self.view.training_step;
        header.mask = self.view.mask.clone();
        header.goal_template = self.template.clone();
        match m
            .save()
            .map_err(|e| e.to_string())
            .and_then(|b| crate::checkpoint::write(path, &b, &header).map_err(|e| e.to_string()))
        {
            Ok(()) => self.events.log(Level::Info, format!("checkpoint written to {}", path.display())),
            Err(e) => self.fail("save checkpoint", e),
        }
    }
}

pub fn fmt_vec(v: &[f32]) -> String {
    format!("({})", v.iter().map(|x| format!("{x:.2}")).collect::<Vec<_>>().join(", "))
}

pub struct Worker<C> {
    pub tx: SyncSender<C>,
    pub handle: Option<JoinHandle<()>>,
    /// The worker's play position (what a comparison peer keeps pace with).
    pub clock: Arc<StepClock>,
}

pub fn spawn_rollout(view: Arc<Mailbox<RolloutView>>, events: EventSink) -> Worker<RolloutCmd> {
    let (tx, rx) = sync_channel::<RolloutCmd>(64);
    let clock = Arc::new(StepClock::default());
    let clock_out = clock.clone();
    let handle = std::thread::Builder::new()
        .name("augur-rollout".into())
        .spawn(move || {
            let mut r = Rollout::new(events);
            let mut peer: Option<Arc<StepClock>> = None;
            let mut next_play = Instant::now();
            loop {
                let timeout = if r.view.playing {
                    next_play.saturating_duration_since(Instant::now())
                } else {
                    Duration::from_secs(3600)
                };
                let cmd = match rx.recv_timeout(timeout) {
                    Ok(c) => Some(c),
                    Err(RecvTimeoutError::Timeout) => None,
                    Err(RecvTimeoutError::Disconnected) => return,
                };
                match cmd {
                    // A comparison's side that is a step ahead waits for the other one.
                    None if peer.as_ref().is_some_and(|p| {
                        p.running.load(Ordering::Acquire) && p.t.load(Ordering::Acquire) < r.view.t
                    }) =>
                    {
                        next_play = Instant::now() + Duration::from_millis(2);
                        continue;
                    }
                    None => {
                        r.step();
                        next_play = Instant::now() + Duration::from_secs_f64(1.0 / r.view.speed.max(0.1));
                    }
                    Some(RolloutCmd::Shutdown) => return,
                    Some(c) => {
                        match c {
                            RolloutCmd::LoadEnv(f) => r.load_env(f),
                            RolloutCmd::LoadModel(f) => r.load_model(f),
                            RolloutCmd::Weights(w) => r.weights(*w),
                            RolloutCmd::Show(f, m) => r.show_model(f, *m),
                            RolloutCmd::Mirror(m) => {
                                r.view.playing = false;
                                r.step_with(Some(*m));
                            }
                            RolloutCmd::Step(n) => {
                                r.view.playing = false;
                                for _ in 0..n {
                                    r.step();
                                }
                            }
                            RolloutCmd::Play(p) => r.view.playing = p && r.env.is_some(),
                            RolloutCmd::TogglePlay => r.view.playing = !r.view.playing && r.env.is_some(),
                            RolloutCmd::Speed(s) => r.view.speed = s.clamp(0.5, 240.0),
                            RolloutCmd::StepBack => {
                                r.view.playing = false;
                                r.step_back()
                            }
                            RolloutCmd::Reset(seed) => r.reset(seed),
                            RolloutCmd::MoveCursor(d) => r.move_cursor(d),
                            RolloutCmd::SetGoal(g) => r.set_goal(g),
                            RolloutCmd::PickGoalAt(c, row) => r.pick_goal_at(c, row),
                            RolloutCmd::Peer(p) => peer = p,
                            RolloutCmd::SetCursor(c) => {
                                r.view.cursor = c;
                                r.render();
                            }
                            RolloutCmd::Resize(w, h) => {
                                r.view.size = (w, h);
                                r.render();
                            }
                            RolloutCmd::LoadCheckpoint(p, models) => r.load_checkpoint(&p, &models),
                            RolloutCmd::SaveCheckpoint(p) => r.save_checkpoint(&p),
                            RolloutCmd::Shutdown => unreachable!(),
                        }
                        if r.view.playing && next_play < Instant::now() {
                            next_play = Instant::now();
                        }
                    }
                }
                clock.t.store(r.view.t, Ordering::Release);
                clock.running.store(r.view.playing && !r.view.done, Ordering::Release);
                view.put(r.view.clone());
            }
        })
        .expect("spawn the rollout worker");
    Worker { tx, handle: Some(handle), clock: clock_out }
}

/// The TUI's training mask when the workbench has none scripted: PCDT's paper default, 30% of
/// the valid history states hidden.
pub const TRAIN_MASK_RATIO: f64 = 0.3;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::goal::GoalProjection;
    use crate::plugin_host::Registry;

    fn w(bytes: &[u8], label: &str, normalization: Option<Arc<Normalization>>) -> Weights {
        Weights { bytes: bytes.to_vec(), label: label.into(), normalization, mask: None, step: 7, template: None }
    }

    fn stats(mean: [f32; 4], std: [f32; 4]) -> Arc<Normalization> {
        let mut n = Normalization {
            observation_mean: mean.to_vec(),
            observation_std: std.to_vec(),
            goal_mean: vec![],
            goal_std: vec![],
        };
        n.set_goal_projection(&GoalProjection::Indices(vec![0, 1]), 4).unwrap();
        Arc::new(n)
    }

    /// A rollout worker on the C point mass, with PCDT's factory; the registry and the event
    /// receiver are kept alive with it.
    struct PointMass {
        r: Rollout,
        spec: EnvSpec,
        pcdt: ModelFactory,
        env: EnvFactory,
        _rx: Receiver<Event>,
        _reg: Registry,
    }

    fn pointmass_rollout() -> PointMass {
        let reg = Registry::discover(&[]).unwrap();
        let (Ok(env_f), Ok(pcdt)) = (reg.env("c-pointmass-v0").cloned(), reg.model("pcdt").cloned()) else {
            panic!("build the plugins first (make build)");
        };
        let (events, rx) = EventSink::channel(256);
        let mut r = Rollout::new(events);
        r.load_env(env_f.clone());
        let spec = r.spec().unwrap().clone();
        PointMass { r, spec, pcdt, env: env_f, _rx: rx, _reg: reg }
    }

    /// The positions of PCDT's `future_states` for `ctx`, denormalised with `norm` or not.
    fn path(m: &mut ModelInstance, ctx: &ContextBuffer, spec: &EnvSpec, norm: Option<&Normalization>) -> Vec<[f32; 3]> {
        let mut preds = m.predict(&ctx.fields(&m.description().context.clone()).unwrap()).unwrap();
        if let Some(n) = norm {
            crate::rollout::denormalize_predictions(n, &mut preds);
        }
        let (_, t) = preds.iter().find(|(n, _)| n == "future_states").expect("PCDT predicts future states");
        let TensorData::F32(v) = &t.data else { panic!("f32 future states") };
        v.chunks(spec.observation.dim).filter_map(|s| position(spec, s)).collect()
    }

    /// Each step acts as a fresh `act` on the step's context would, and after a step the
    /// worker holds the action `predict` returned for the new context, so the next step does not
    /// run the model a second time on it.
    #[test]
    fn rollout_steps_with_the_action_predict_returned_for_the_same_context() {
        let PointMass { mut r, spec, pcdt, _rx, .. } = pointmass_rollout();
        let pcdt = &pcdt;
        let cfg = model_config(pcdt, &spec);
        let mut m = ModelInstance::create(pcdt, &cfg).unwrap();
        let bytes = m.save().unwrap();
        let mut probe = ModelInstance::create(pcdt, &cfg).unwrap();
        probe.load(&bytes).unwrap();
        r.describe_model(&m, "pcdt");
        r.model = Some(m);
        r.reset(Some(5));
        for _ in 0..4 {
            let fields = r.ctx.as_ref().unwrap().fields(&probe.description().context.clone()).unwrap();
            let cached = r.act_cache.as_ref().expect("predict left the action for this context");
            assert_eq!(cached.fields, fields);
            let want: Vec<f32> = probe
                .act(&fields, 1)
                .unwrap()
                .iter()
                .enumerate()
                .map(|(i, &v)| v.clamp(spec.action.low(i), spec.action.high(i)))
                .collect();
            r.step();
            assert_eq!(r.view.executed_action, want);
        }
        // New weights drop the cached action (it belonged to the old ones).
        r.act_cache.as_mut().unwrap().action = vec![9.0; spec.action.dim];
        r.weights(w(&bytes, "again", None));
        assert!(r.act_cache.as_ref().is_none_or(|c| c.action != vec![9.0; spec.action.dim]));
    }

    /// A `mean_std` model in the rollout worker: contexts carry the statistics that came with
    /// the weights (also after a step back to a context built before them), the predicted path
    /// is drawn in raw units, and a saved checkpoint carries the statistics and loads back.
    #[test]
    fn rollout_worker_normalises_contexts_draws_raw_predictions_and_checkpoints_the_statistics() {
        let PointMass { mut r, spec, pcdt, env: env_f, _rx, .. } = pointmass_rollout();
        let pcdt = &pcdt;
        let mut cfg = model_config(pcdt, &spec);
        cfg["state_normalization"] = json!("mean_std");
        let mut m = ModelInstance::create(pcdt, &cfg).unwrap();
        let bytes = m.save().unwrap();
        r.describe_model(&m, "pcdt");
        r.model = Some(m);
        r.reset(Some(3));
        assert_eq!(r.view.state_normalization, Some(StateNormalization::MeanStd));
        assert!(r.ctx.as_ref().unwrap().normalization().is_none(), "no statistics before the weights");
        // Weights without statistics are refused for a mean_std model.
        r.weights(w(&bytes, "bad", None));
        assert!(r.view.error.as_deref().is_some_and(|e| e.contains("no statistics were given")), "{:?}", r.view.error);
        assert_ne!(r.view.weights, "bad");

        let a = stats([0.3, -0.2, 0.0, 0.0], [2.0, 3.0, 1.0, 1.0]);
        r.weights(w(&bytes, "trained", Some(a.clone())));
        assert_eq!(r.ctx.as_ref().unwrap().normalization(), Some(&a));
        assert_eq!(r.view.normalization.as_ref(), Some(&a));
        // The drawn path is the model's prediction on the normalised context, in raw units.
        let mut probe = ModelInstance::create(pcdt, &cfg).unwrap();
        probe.load(&bytes).unwrap();
        let ctx = r.ctx.clone().unwrap();
        let raw_units = path(&mut probe, &ctx, &spec, Some(&a));
        let model_units = path(&mut probe, &ctx, &spec, None);
        assert_eq!(r.view.predicted_path.len(), 8);
        assert_eq!(r.view.predicted_path, raw_units);
        assert_ne!(raw_units, model_units);

        // New statistics mid-episode; stepping back restores a context built before them, which
        // must still be shown to the model with the current ones.
        r.step();
        let b = stats([0.1, 0.1, 0.0, 0.0], [0.5, 0.5, 1.0, 1.0]);
        r.weights(w(&bytes, "more", Some(b.clone())));
        r.step();
        r.step_back();
        r.step_back();
        assert_eq!(r.view.t, 0);
        assert_eq!(r.ctx.as_ref().unwrap().normalization(), Some(&b));

        // Checkpoint round trip through the worker.
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("pcdt.augur");
        r.save_checkpoint(&file);
        let (h, _) = crate::checkpoint::read(&file).unwrap();
        assert_eq!(h.normalization.as_ref(), Some(&*b));
        let (events, _rx2) = EventSink::channel(256);
        let mut r2 = Rollout::new(events);
        r2.load_env(env_f.clone());
        r2.load_checkpoint(&file, std::slice::from_ref(pcdt));
        assert_eq!(r2.view.error, None);
        assert_eq!(r2.ctx.as_ref().unwrap().normalization(), Some(&b));
        assert_eq!(r2.view.normalization.as_ref(), Some(&b));
        // A fresh model drops the statistics (it has seen no data).
        r2.load_model(pcdt.clone());
        assert_eq!(r2.view.normalization, None);
        assert!(r2.ctx.as_ref().unwrap().normalization().is_none());
    }
}
