//! The typed script API: objects (`Env`, `Dataset`, `Model`, `Mask`, `Goal`, `GoalSampler`,
//! `Trajectory`, `Rollout`, `Record`) and the functions that make and use them. Property access
//! goes through one indexer per type, so an unknown field is an error that lists the valid ones.
//!
//! State normalisation: a model whose config says `state_normalization: "mean_std"` gets the
//! training dataset's statistics on its first `train` (kept across resumes, saved in its
//! checkpoints, restored by `load`), and every `evaluate`, `rollout` and `predictions` applies
//! them through [`crate::rollout::ContextBuffer`] (predicted states come back in raw units).

use super::convert::*;
use super::goals::{self, Caller, GoalCall, GoalSampler, GoalServer, RemoteGoal, Trajectory};
use super::masks::{self, Mask, MaskSpec, ScriptRng};
use super::{OutputKind, OutputSink};
use crate::checkpoint::{self, CheckpointHeader};
use crate::core::WorkbenchCmd;
use crate::core::command::GoalFnFactory;
use crate::core::jobs::{Job, JobBoard, ProgressFn};
use crate::data::goal::{GoalProjection as TrainProjection, GoalStrategy};
use crate::data::normalize::{Normalization, StateNormalization};
use crate::data::sampler::GoalIndexFn;
use crate::data::{Dataset, LoadOptions};
use crate::plugin_host::{EnvInstance, ModelInstance, Registry};
use crate::rollout::{ContextBuffer, EvalOptions, GoalProjection as EvalProjection, check_normalization};
use crate::runs::progress::Progress;
use crate::runs::{self, RunDir};
use augur_plugin::spec::{EnvSpec, ModelDescription};
use rhai::{Array, Dynamic, Engine, EvalAltResult, FnPtr, ImmutableString, Map, NativeCallContext};
use serde_json::{Value, json};
use std::cell::{Cell, RefCell};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender};

// ---------------------------------------------------------------------------------------------
// Host state shared by every API function of one session.

/// One row of the end-of-session summary.
#[derive(Clone, Debug)]
pub struct RunRow {
    pub kind: String,
    pub dir: PathBuf,
    pub model: String,
    pub detail: String,
    pub wall_s: f64,
}

pub(crate) struct Host {
    pub registry: Registry,
    pub runs_root: PathBuf,
    /// Folders searched for shipped datasets, in order ([`crate::core::data_paths`]).
    pub datasets_dirs: Vec<PathBuf>,
    pub out: OutputSink,
    pub progress: ProgressFn,
    /// Where this session's jobs go (the workbench's board in the TUI).
    pub jobs: Arc<JobBoard>,
    /// Jobs' questions to scripted goal samplers, answered on this thread ([`Host::pump`]).
    pub goal_tx: SyncSender<GoalCall>,
    pub goal_rx: Receiver<GoalCall>,
    pub goal_servers: RefCell<HashMap<u64, GoalServer>>,
    /// Ids of models (their uid) and goal servers.
    pub next_id: Cell<u64>,
    pub wake: Option<Arc<dyn Fn() + Send + Sync>>,
    pub panes: Option<Arc<dyn Fn(WorkbenchCmd) + Send + Sync>>,
    /// Finished jobs' results, by job id (what `wait` and `.result` return).
    pub reaped: RefCell<HashMap<u64, Reaped>>,
    /// The k of the model last shown, for scripted masks shown after it.
    pub shown_k: Cell<Option<usize>>,
    pub cancel: Arc<AtomicBool>,
    /// (file name, source) of the script being run, copied into run directories.
    pub script: RefCell<Option<(String, String)>>,
    pub runs: RefCell<Vec<RunRow>>,
    pub mask_pool: usize,
    pub specs: RefCell<HashMap<String, EnvSpec>>,
}

impl Host {
    pub fn say(&self, s: &str) {
        (self.out)(OutputKind::Print, s)
    }

    fn report(&self, quiet: bool, p: &Progress) {
        if !quiet {
            (self.progress.lock().unwrap_or_else(|e| e.into_inner()))(p)
        }
    }

    pub fn new_id(&self) -> u64 {
        let id = self.next_id.get();
        self.next_id.set(id + 1);
        id
    }

    /// Answers jobs' goal questions: waits up to `wait` for the first, then takes all pending.
    pub fn pump(&self, caller: &Caller, wait: std::time::Duration) {
        let mut next = if wait.is_zero() { self.goal_rx.try_recv().ok() } else { self.goal_rx.recv_timeout(wait).ok() };
        while let Some(call) = next {
            // Out of the map while it runs: a goal function may call back into the API.
            let server = self.goal_servers.borrow_mut().remove(&call.server);
            let answer = match server {
                Some(mut s) => {
                    let a = s.answer(caller, &call.ds, call.episode, call.t, call.len);
                    self.goal_servers.borrow_mut().insert(call.server, s);
                    a
                }
                None => Err("the goal function of this job is gone".to_string()),
            };
            let _ = call.reply.send(answer);
            next = self.goal_rx.try_recv().ok();
        }
    }

    /// A goal server for a scripted goal sampler; jobs reach it through the returned factory.
    pub fn goal_server(&self, f: FnPtr, seed: u64) -> (u64, GoalFnFactory) {
        let id = self.new_id();
        self.goal_servers.borrow_mut().insert(id, GoalServer::new(f, seed));
        let tx = self.goal_tx.clone();
        let wake = self.wake.clone();
        let build: GoalFnFactory = Arc::new(move |ds, cancel| {
            Box::new(RemoteGoal { server: id, ds, tx: tx.clone(), wake: wake.clone(), cancel })
                as Box<dyn GoalIndexFn + Send>
        });
        (id, build)
    }

    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    pub(crate) fn spec_of(&self, env_id: &str) -> Result<EnvSpec, String> {
        if let Some(s) = self.specs.borrow().get(env_id) {
            return Ok(s.clone());
        }
        let f = self.registry.env(env_id)?;
        let inst = EnvInstance::create(f, &json!({})).map_err(|e| e.to_string())?;
        let spec = inst.spec().clone();
        self.specs.borrow_mut().insert(env_id.into(), spec.clone());
        Ok(spec)
    }

    fn open_run(&self, name: &str) -> RR<RunDir> {
        let run = RunDir::create(&self.runs_root, name)
            .map_err(|e| format!("cannot create a run directory in {}: {e}", self.runs_root.display()))?;
        if let Some((file, src)) = &*self.script.borrow() {
            let file = Path::new(file)
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_else(|| "script.rhai".into());
            let file = if file.ends_with(".rhai") { file } else { format!("{file}.rhai") };
            run.copy_script(&file, src).map_err(|e| e.to_string())?;
        }
        Ok(run)
    }
}

// ---------------------------------------------------------------------------------------------
// Objects.

pub struct EnvObj {
    pub id: String,
    pub config: Value,
    pub version: String,
    pub inst: EnvInstance,
    pub obs: Vec<f32>,
    pub info: Value,
    pub t: u32,
    pub ret: f64,
}

#[derive(Clone)]
pub struct Env(pub Rc<RefCell<EnvObj>>);

pub struct DsObj {
    pub ds: Arc<Dataset>,
    pub path: PathBuf,
    pub name: String,
    pub env_id: RefCell<Option<String>>,
    pub hash: RefCell<Option<String>>,
}

#[derive(Clone)]
pub struct Ds(pub Rc<DsObj>);

impl DsObj {
    pub(crate) fn hash(&self) -> Option<String> {
        if self.hash.borrow().is_none() && self.path.is_file() {
            *self.hash.borrow_mut() = runs::file_hash(&self.path).ok();
        }
        self.hash.borrow().clone()
    }
}

pub struct ModelObj {
    pub id: String,
    pub version: String,
    /// The script's config, with PCDT aliases not yet expanded.
    pub user: serde_json::Map<String, Value>,
    /// Config keys the plugin knows (from a probe instance).
    pub known: Vec<String>,
    pub inst: Option<ModelInstance>,
    pub step: u64,
    pub phase: Option<String>,
    pub env_id: Option<String>,
    /// A dataset state for goal templates (AntMaze-style full-state goals).
    pub template: Option<Vec<f32>>,
    pub trained: bool,
    pub last_run: Option<PathBuf>,
    pub dataset_hash: Option<String>,
    /// State statistics of the data it was trained on (models with `state_normalization:
    /// "mean_std"`), from its first training or its checkpoint.
    pub normalization: Option<Arc<Normalization>>,
    /// The mask pattern of its last training (`Mask::describe`), or its checkpoint's.
    pub mask: Option<String>,
    /// The goal sampler of its last training (`GoalSampler::describe`).
    pub goal: Option<String>,
    /// Identity for the panes: a job training this model streams weights to a pane showing it.
    pub uid: u64,
    /// The job training it now (its plugin instance is with the job until it is reaped).
    pub pending: Option<Pending>,
    /// The instance's description while the instance is away training.
    pub desc: Option<ModelDescription>,
}

/// A model's running job and what finishing it needs.
pub struct Pending {
    pub job: Arc<Job>,
    pub quiet: bool,
    pub goal_server: Option<u64>,
    pub run_mask: Option<String>,
    pub goal: String,
}

/// A finished job's result as the script sees it.
pub struct Reaped {
    pub result: Result<Record, String>,
    /// A goal function's own error, position intact (returned once).
    pub goal_error: Option<Box<EvalAltResult>>,
}

#[derive(Clone)]
pub struct Model(pub Rc<RefCell<ModelObj>>);

#[derive(Clone, Debug)]
pub enum Goal {
    Xy(f64, f64),
    Xyz(f64, f64, f64),
    Cell(i64, i64),
    Tasks(Vec<String>),
    Vector(Vec<f32>),
}

impl Goal {
    pub fn reset_options(&self) -> Value {
        match self {
            Goal::Xy(x, y) => json!({ "goal": [x, y] }),
            Goal::Xyz(x, y, z) => json!({ "goal": [x, y, z] }),
            Goal::Cell(r, c) => json!({ "goal_cell": [r, c] }),
            Goal::Tasks(t) => json!({ "tasks": t }),
            Goal::Vector(v) => json!({ "goal": v }),
        }
    }
    fn describe(&self) -> String {
        match self {
            Goal::Xy(x, y) => format!("goal_xy({x}, {y})"),
            Goal::Xyz(x, y, z) => format!("goal_xyz({x}, {y}, {z})"),
            Goal::Cell(r, c) => format!("goal_cell({r}, {c})"),
            Goal::Tasks(t) => format!("goal_tasks({t:?})"),
            Goal::Vector(v) => format!("goal_vec({v:?})"),
        }
    }
}

/// A result or a step: named fields, read-only, typo-checked.
#[derive(Clone)]
pub struct Record {
    pub kind: String,
    pub map: Map,
}

impl Record {
    pub(crate) fn new(kind: &str) -> Self {
        Self { kind: kind.into(), map: Map::new() }
    }
    pub(crate) fn set(&mut self, k: &str, v: impl Into<Dynamic>) -> &mut Self {
        self.map.insert(k.into(), v.into());
        self
    }
}

pub struct RolloutObj {
    pub(crate) model: Model,
    pub(crate) env: Env,
    ctx: ContextBuffer,
    t: u32,
    ret: f64,
    done: bool,
    success: bool,
    pub(crate) env_goal: Vec<f32>,
    last_action: Option<Vec<f32>>,
    pub(crate) seed: u64,
}

#[derive(Clone)]
pub struct Rollout(pub Rc<RefCell<RolloutObj>>);

// ---------------------------------------------------------------------------------------------
// Fields for typo detection and completion.

pub const ENV_FIELDS: &[&str] = &[
    "id",
    "obs_dim",
    "action_dim",
    "goal_dim",
    "max_steps",
    "dt",
    "success",
    "position_indices",
    "extra",
    "spec",
    "obs",
    "config",
    "t",
    "return",
    "info",
    "version",
];
pub const ENV_METHODS: &[&str] = &["reset", "step", "render", "goal", "set_goal"];
pub const DS_FIELDS: &[&str] = &["path", "name", "transitions", "episodes", "obs_dim", "action_dim", "env", "hash"];
pub const MODEL_FIELDS: &[&str] = &[
    "id",
    "version",
    "k",
    "L",
    "step",
    "trained",
    "created",
    "phase",
    "phases",
    "config",
    "env",
    "last_run",
    "normalization",
];
pub const ROLLOUT_FIELDS: &[&str] = &["t", "done", "success", "return", "goal", "seed"];
pub const ROLLOUT_METHODS: &[&str] = &["step", "run", "predictions", "state"];
pub const RNG_METHODS: &[&str] = &["float", "below", "chance", "range"];

/// Every global function the API registers (for completion and `help()`).
pub const FUNCTIONS: &[&str] = &[
    "env",
    "dataset",
    "model",
    "load",
    "save",
    "train",
    "start",
    "show",
    "jobs",
    "evaluate",
    "rollout",
    "sweep",
    "grid",
    "mask_all",
    "mask_random",
    "mask_keep_last",
    "mask_span",
    "mask_released",
    "mask_mix",
    "mask_fn",
    "preview_mask",
    "goal_xy",
    "goal_xyz",
    "goal_cell",
    "goal_tasks",
    "goal_vec",
    "goal_uniform_future",
    "goal_geometric",
    "goal_final",
    "goal_released",
    "goal_fn",
    "preview_goals",
    "table",
    "fmt",
    "has_model",
    "has_env",
    "models",
    "envs",
    "help",
    "to_map",
    "runs_dir",
    "collect",
];

fn pcdt_alias(id: &str, key: &str) -> Vec<String> {
    if id != "pcdt" {
        return vec![key.to_string()];
    }
    match key {
        "layers" => vec!["policy_layers".into()],
        "dropout" => vec!["policy_dropout".into()],
        "lr" => vec!["ae_lr".into(), "policy_lr".into()],
        _ => vec![key.to_string()],
    }
}

/// The paper's k / L per env family (pcdt.md §4).
fn env_horizons(env_id: &str) -> Option<(u64, u64)> {
    if env_id.starts_with("antmaze") {
        Some((10, 100))
    } else if env_id.starts_with("kitchen") {
        Some((5, 40))
    } else if env_id.starts_with("sawyer") {
        Some((3, 8))
    } else {
        None
    }
}

fn expand(id: &str, user: &serde_json::Map<String, Value>) -> serde_json::Map<String, Value> {
    let mut out = serde_json::Map::new();
    for (k, v) in user {
        for key in pcdt_alias(id, k) {
            out.insert(key, v.clone());
        }
    }
    out
}

impl ModelObj {
    fn resolved(&self) -> Option<&Value> {
        self.inst.as_ref().map(|m| &m.description().config).or(self.desc.as_ref().map(|d| &d.config))
    }
    /// The plugin's description (from the instance, or the cached one while it trains).
    pub fn description(&self) -> Option<&ModelDescription> {
        self.inst.as_ref().map(|m| m.description()).or(self.desc.as_ref())
    }
    /// One line for the REPL: `pcdt k=5 L=20 hidden=32, trained 200 steps`.
    pub fn summary(&self) -> String {
        let mut parts = vec![self.id.clone()];
        for key in ["k", "L", "hidden"] {
            if let Some(v) = self.value(key) {
                parts.push(format!("{key}={v}"));
            }
        }
        let state = match &self.pending {
            Some(p) => format!("training in job {} ({} steps so far)", p.job.id, self.step + p.job.view().step),
            None if self.trained => format!("trained {} steps", self.step),
            None => "untrained".into(),
        };
        format!("{}, {state}", parts.join(" "))
    }
    fn value(&self, key: &str) -> Option<Value> {
        if let Some(c) = self.resolved() {
            let k = pcdt_alias(&self.id, key).remove(0);
            if let Some(v) = c.get(&k) {
                return Some(v.clone());
            }
        }
        self.user.get(key).cloned()
    }
    fn k_l(&self) -> String {
        let show = |v: Option<Value>| v.map(|v| v.to_string()).unwrap_or_else(|| "default".into());
        format!("k = {}, L = {}", show(self.value("k")), show(self.value("L")))
    }
}

pub(crate) fn train_projection(spec: Option<&EnvSpec>, obs_dim: usize) -> TrainProjection {
    let Some(spec) = spec else { return TrainProjection::Identity };
    if spec.id.starts_with("kitchen") && obs_dim >= 30 {
        return TrainProjection::kitchen();
    }
    if spec.goal.dim == obs_dim || spec.id.starts_with("antmaze") {
        return TrainProjection::Identity;
    }
    if spec.goal.dim > 0 && spec.position_indices.len() == spec.goal.dim {
        return TrainProjection::Indices(spec.position_indices.clone());
    }
    TrainProjection::Identity
}

pub(crate) fn eval_projection(
    spec: &EnvSpec,
    model_goal_dim: usize,
    template: Option<&[f32]>,
) -> Result<EvalProjection, String> {
    if model_goal_dim == spec.goal.dim {
        return Ok(EvalProjection::EnvGoal);
    }
    let od = spec.observation.dim;
    if model_goal_dim == od && spec.position_indices.len() >= spec.goal.dim {
        let template = template.filter(|t| t.len() == od).map(<[f32]>::to_vec).unwrap_or_else(|| vec![0.0; od]);
        return Ok(EvalProjection::Template { template, indices: spec.position_indices[..spec.goal.dim].to_vec() });
    }
    Err(format!(
        "the model's goal has {model_goal_dim} dims, env '{}' gives a {}-dim goal and no projection fits",
        spec.id, spec.goal.dim
    ))
}

/// Creates the plugin instance once the dims are known (or checks them).
#[allow(clippy::too_many_arguments)] // each is one of train's options; a struct would only rename them
pub(crate) fn ensure_model(
    host: &Host,
    m: &mut ModelObj,
    od: usize,
    ad: usize,
    gd: usize,
    env_id: Option<&str>,
    seed: Option<u64>,
    lr: Option<f64>,
) -> RR<()> {
    super::jobs::ready(host, m)?;
    if let Some(inst) = &m.inst {
        let d = inst.description();
        let g = d.config.get("goal_dim").and_then(Value::as_u64).map(|g| g as usize);
        if d.observation_dim != od || d.action_dim != ad || g.is_some_and(|g| g != gd) {
            return fail(format!(
                "model '{}' was created for observation {} / action {} / goal {} dims; this data has {od} / {ad} / {gd}",
                m.id,
                d.observation_dim,
                d.action_dim,
                g.map(|g| g.to_string()).unwrap_or("?".into())
            ));
        }
        if let Some(lr) = lr {
            let have = m.value("lr").and_then(|v| v.as_f64());
            if have.is_some_and(|h| (h - lr).abs() > 1e-15 * lr.abs().max(1.0)) {
                return fail(format!(
                    "lr is fixed once model '{}' exists (it has lr = {}); pass lr in model(...) or in its first train()",
                    m.id,
                    have.unwrap()
                ));
            }
        }
        return Ok(());
    }
    let mut cfg = expand(&m.id, &m.user);
    if let Some(lr) = lr {
        for key in pcdt_alias(&m.id, "lr") {
            cfg.insert(key, json!(lr));
        }
    }
    cfg.insert("observation_dim".into(), json!(od));
    cfg.insert("action_dim".into(), json!(ad));
    cfg.insert("goal_dim".into(), json!(gd));
    if !cfg.contains_key("seed") {
        cfg.insert("seed".into(), json!(seed.unwrap_or(0)));
    }
    if m.id == "pcdt"
        && let Some((k, l)) = env_id.and_then(env_horizons)
    {
        cfg.entry("k").or_insert(json!(k));
        cfg.entry("L").or_insert(json!(l));
    }
    let factory = host.registry.model(&m.id)?;
    let inst = ModelInstance::create(factory, &Value::Object(cfg)).map_err(|e| e.to_string())?;
    m.inst = Some(inst);
    m.desc = None;
    if m.env_id.is_none() {
        m.env_id = env_id.map(str::to_string);
    }
    Ok(())
}

pub(crate) fn header_for(m: &ModelObj) -> RR<CheckpointHeader> {
    let d = m.description().ok_or_else(|| format!("model '{}' has not been created yet", m.id))?;
    let mut h = CheckpointHeader::for_model(d, &m.version, m.env_id.as_deref().unwrap_or_default());
    h.plugin_id = m.id.clone();
    h.normalization = m.normalization.as_deref().cloned();
    h.training_step = m.step;
    h.phase = m.phase.clone();
    h.dataset_hash = m.dataset_hash.clone();
    h.mask = m.mask.clone();
    Ok(h)
}

/// The model's normalisation mode (from its resolved config, else the user's / `none`).
pub(crate) fn norm_mode(m: &ModelObj) -> RR<StateNormalization> {
    match m.resolved() {
        Some(c) => Ok(StateNormalization::from_config(&m.id, c)?),
        None => Ok(StateNormalization::from_config(&m.id, &Value::Object(m.user.clone()))?),
    }
}

/// A `mean_std` model can only act once it has the statistics of its training data.
pub(crate) fn needs_stats(m: &ModelObj, what: &str) -> RR<()> {
    if norm_mode(m)? == StateNormalization::MeanStd && m.normalization.is_none() {
        return fail(format!(
            "cannot {what} model '{}': it normalises states by its training data's mean/std (state_normalization = \"mean_std\") and has none yet; train it (or load a checkpoint) first, or create it with state_normalization: \"none\"",
            m.id
        ));
    }
    Ok(())
}

pub(crate) fn opt_bool(map: &Map, key: &str) -> RR<bool> {
    match map.get(key) {
        None => Ok(false),
        Some(v) => v.as_bool().map_err(|t| format!("option '{key}' must be a bool, got {t}").into()),
    }
}

fn seeds_from(d: Option<&Dynamic>, single: Option<&Dynamic>) -> RR<Vec<u64>> {
    if let Some(d) = d {
        if let Ok(n) = d.as_int() {
            if n <= 0 {
                return fail("seeds must be a positive count or an array of seeds");
            }
            return Ok((0..n as u64).collect());
        }
        let a = d.clone().into_array().map_err(|_| "seeds must be a count or an array of integers")?;
        if a.is_empty() {
            return fail("seeds must not be empty");
        }
        return a.iter().map(|s| want_u64("each seed", s)).collect();
    }
    if let Some(s) = single {
        return Ok(vec![want_u64("seed", s)?]);
    }
    Ok(vec![0])
}

fn goal_from(d: &Dynamic) -> RR<Goal> {
    if let Some(g) = d.clone().try_cast::<Goal>() {
        return Ok(g);
    }
    if d.is_array() {
        return Ok(Goal::Vector(floats("goal", d)?));
    }
    fail(format!(
        "expected a goal (goal_xy, goal_xyz, goal_cell, goal_tasks, goal_vec or an array), got {}",
        d.type_name()
    ))
}

fn write_json_or(run: &RunDir, rel: &str, v: &Value) -> RR<()> {
    run.write_json(rel, v).map_err(|e| format!("{}: {e}", run.path.join(rel).display()).into())
}

fn env_spec_json(spec: &EnvSpec) -> Value {
    serde_json::to_value(spec).unwrap_or(Value::Null)
}

// ---------------------------------------------------------------------------------------------
// Registration.

pub(crate) fn register(engine: &mut Engine, host: Rc<Host>) {
    engine
        .register_type_with_name::<Env>("Env")
        .register_type_with_name::<Ds>("Dataset")
        .register_type_with_name::<Model>("Model")
        .register_type_with_name::<Mask>("Mask")
        .register_type_with_name::<Goal>("Goal")
        .register_type_with_name::<GoalSampler>("GoalSampler")
        .register_type_with_name::<Trajectory>("Trajectory")
        .register_type_with_name::<Record>("Record")
        .register_type_with_name::<Rollout>("Rollout")
        .register_type_with_name::<super::jobs::JobRef>("Job")
        .register_type_with_name::<ScriptRng>("Rng");
    register_env(engine, host.clone());
    register_dataset(engine, host.clone());
    register_model(engine, host.clone());
    register_masks_goals(engine, host.clone());
    super::jobs::register(engine, host.clone());
    super::show::register(engine, host.clone());
    register_eval(engine, host.clone());
    register_rollout(engine, host.clone());
    register_collect(engine, host.clone());
    register_misc(engine, host);
}

fn register_env(engine: &mut Engine, host: Rc<Host>) {
    let h = host.clone();
    let make = move |id: &str, config: Value| -> RR<Env> {
        let f = h.registry.env(id)?;
        let mut inst = EnvInstance::create(f, &config).map_err(|e| e.to_string())?;
        let (obs, info) = inst.reset(0, &Value::Null).map_err(|e| e.to_string())?;
        h.specs.borrow_mut().insert(id.into(), inst.spec().clone());
        Ok(Env(Rc::new(RefCell::new(EnvObj {
            id: id.into(),
            config,
            version: f.version.clone(),
            inst,
            obs,
            info,
            t: 0,
            ret: 0.0,
        }))))
    };
    let mk = Rc::new(make);
    let m1 = mk.clone();
    engine.register_fn("env", move |id: &str| m1(id, json!({})));
    let m2 = mk.clone();
    engine.register_fn("env", move |id: &str, cfg: Map| m2(id, to_json(&Dynamic::from_map(cfg))?));

    fn reset(e: &mut Env, seed: i64, options: Value) -> RR<Array> {
        let mut o = e.0.borrow_mut();
        let (obs, info) = o.inst.reset(seed.max(0) as u64, &options).map_err(|e| e.to_string())?;
        o.obs = obs;
        o.info = info;
        o.t = 0;
        o.ret = 0.0;
        Ok(float_array(&o.obs).into_array().unwrap())
    }
    engine.register_fn("reset", |e: &mut Env| reset(e, 0, Value::Null));
    engine.register_fn("reset", |e: &mut Env, seed: i64| reset(e, seed, Value::Null));
    engine.register_fn("reset", |e: &mut Env, seed: i64, opt: Dynamic| {
        let options = if opt.is_map() { to_json(&opt)? } else { goal_from(&opt)?.reset_options() };
        reset(e, seed, options)
    });
    engine.register_fn("step", |e: &mut Env, action: Array| -> RR<Record> {
        let a = floats("action", &Dynamic::from_array(action))?;
        let mut o = e.0.borrow_mut();
        let t = o.inst.step(&a).map_err(|e| e.to_string())?;
        o.obs = t.observation.clone();
        o.t += 1;
        o.ret += t.reward;
        o.info = t.info.clone();
        let mut r = Record::new("Step");
        r.set("obs", float_array(&t.observation))
            .set("reward", t.reward)
            .set("terminated", t.terminated)
            .set("truncated", t.truncated)
            .set("info", from_json(&t.info));
        Ok(r)
    });
    engine.register_fn("render", |e: &mut Env| -> RR<String> {
        e.0.borrow_mut().inst.render_text(80, 24, &[]).map_err(|e| e.to_string().into())
    });
    engine.register_fn("render", |e: &mut Env, cols: i64, rows: i64| -> RR<String> {
        e.0.borrow_mut()
            .inst
            .render_text(cols.clamp(1, 1000) as u32, rows.clamp(1, 1000) as u32, &[])
            .map_err(|e| e.to_string().into())
    });
    engine.register_fn("goal", |e: &mut Env| -> RR<Array> {
        let g = e.0.borrow_mut().inst.goal().map_err(|e| e.to_string())?;
        Ok(float_array(&g).into_array().unwrap())
    });
    engine.register_fn("set_goal", |e: &mut Env, g: Dynamic| -> RR<()> {
        let v = match goal_from(&g)? {
            Goal::Xy(x, y) => vec![x as f32, y as f32],
            Goal::Xyz(x, y, z) => vec![x as f32, y as f32, z as f32],
            Goal::Vector(v) => v,
            other => {
                return fail(format!(
                    "set_goal takes a goal vector; {} is a reset option: use env.reset(seed, {})",
                    other.describe(),
                    other.describe()
                ));
            }
        };
        e.0.borrow_mut().inst.set_goal(&v).map_err(|e| e.to_string().into())
    });
    engine.register_indexer_get(|e: &mut Env, prop: ImmutableString| -> RR<Dynamic> {
        let o = e.0.borrow();
        let s = o.inst.spec();
        Ok(match prop.as_str() {
            "id" => o.id.clone().into(),
            "version" => o.version.clone().into(),
            "obs_dim" => (s.observation.dim as i64).into(),
            "action_dim" => (s.action.dim as i64).into(),
            "goal_dim" => (s.goal.dim as i64).into(),
            "max_steps" => (s.max_steps as i64).into(),
            "dt" => s.dt.into(),
            "success" => from_json(&serde_json::to_value(&s.success).unwrap_or(Value::Null)),
            "position_indices" => {
                Dynamic::from_array(s.position_indices.iter().map(|&i| Dynamic::from_int(i as i64)).collect())
            }
            "extra" => from_json(&s.extra),
            "spec" => from_json(&env_spec_json(s)),
            "obs" => float_array(&o.obs),
            "config" => from_json(&o.config),
            "t" => (o.t as i64).into(),
            "return" => o.ret.into(),
            "info" => from_json(&o.info),
            other => return Err(unknown_field("Env", other, &[ENV_FIELDS, ENV_METHODS].concat())),
        })
    });
    engine.register_fn("to_string", |e: &mut Env| {
        let o = e.0.borrow();
        let s = o.inst.spec();
        format!(
            "Env({}: obs {} act {} goal {}, max {} steps)",
            o.id, s.observation.dim, s.action.dim, s.goal.dim, s.max_steps
        )
    });
    engine.register_fn("to_debug", |e: &mut Env| format!("Env({})", e.0.borrow().id));
}

fn register_dataset(engine: &mut Engine, host: Rc<Host>) {
    let h = host.clone();
    let load = move |name: &str, env: Option<String>| -> RR<Ds> {
        let direct = PathBuf::from(name);
        let path = if direct.exists() {
            direct
        } else if !name.contains('/')
            && let Some(p) = crate::core::data_paths::find_in(&h.datasets_dirs, name)
        {
            p
        } else {
            let dirs: Vec<String> = h.datasets_dirs.iter().map(|d| d.display().to_string()).collect();
            return fail(format!(
                "no dataset '{name}': not a file, and no {name}.hdf5 or {name}/ in the dataset folders ({}; $AUGUR_DATA_PATH adds more)",
                dirs.join(", ")
            ));
        };
        let stem = path.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let stem = stem.strip_suffix(".hdf5").unwrap_or(&stem).to_string();
        let env_id = env.or_else(|| h.registry.find_env(&stem).map(|_| stem.clone()));
        let opts = env_id.as_deref().map(LoadOptions::for_env).unwrap_or_default();
        let ds = crate::data::load(&path, &opts).map_err(|e| e.to_string())?;
        Ok(Ds(Rc::new(DsObj {
            ds: Arc::new(ds),
            path,
            name: stem,
            env_id: RefCell::new(env_id),
            hash: RefCell::new(None),
        })))
    };
    let load = Rc::new(load);
    let l1 = load.clone();
    engine.register_fn("dataset", move |name: &str| l1(name, None));
    let l2 = load.clone();
    engine.register_fn("dataset", move |name: &str, opts: Map| -> RR<Ds> {
        check_keys("dataset", &opts, &["env"])?;
        l2(name, opts.get("env").map(|e| want_str("env", e)).transpose()?)
    });
    engine.register_indexer_get(|d: &mut Ds, prop: ImmutableString| -> RR<Dynamic> {
        let o = &d.0;
        Ok(match prop.as_str() {
            "path" => o.path.display().to_string().into(),
            "name" => o.name.clone().into(),
            "transitions" => (o.ds.len() as i64).into(),
            "episodes" => (o.ds.episodes.len() as i64).into(),
            "obs_dim" => (o.ds.observation_dim as i64).into(),
            "action_dim" => (o.ds.action_dim as i64).into(),
            "env" => o.env_id.borrow().clone().map(Dynamic::from).unwrap_or(Dynamic::UNIT),
            "hash" => o.hash().map(Dynamic::from).unwrap_or(Dynamic::UNIT),
            other => return Err(unknown_field("Dataset", other, DS_FIELDS)),
        })
    });
    engine.register_indexer_set(|d: &mut Ds, prop: ImmutableString, v: Dynamic| -> RR<()> {
        match prop.as_str() {
            "env" => {
                *d.0.env_id.borrow_mut() = Some(want_str("env", &v)?);
                Ok(())
            }
            p if DS_FIELDS.contains(&p) => fail(format!("Dataset field '{p}' is read-only (only 'env' can be set)")),
            other => Err(unknown_field("Dataset", other, DS_FIELDS)),
        }
    });
    engine.register_fn("to_string", |d: &mut Ds| {
        format!(
            "Dataset({}: {} transitions, {} episodes, obs {} act {})",
            d.0.name,
            d.0.ds.len(),
            d.0.ds.episodes.len(),
            d.0.ds.observation_dim,
            d.0.ds.action_dim
        )
    });
    engine.register_fn("to_debug", |d: &mut Ds| format!("Dataset({})", d.0.name));
}

fn new_model(host: &Host, id: &str, cfg: Map) -> RR<Model> {
    let factory = host.registry.model(id)?;
    let user = match to_json(&Dynamic::from_map(cfg))? {
        Value::Object(m) => m,
        _ => unreachable!(),
    };
    for (k, v) in &user {
        if matches!(k.as_str(), "observation_dim" | "action_dim" | "goal_dim") {
            return fail(format!("'{k}' comes from the dataset / env; leave it out of model(...)"));
        }
        if matches!(k.as_str(), "k" | "L") && !v.as_u64().is_some_and(|n| n > 0 || k == "L") {
            return fail(format!("'{k}' must be a positive integer, got {v}"));
        }
    }
    // A probe instance with unit dims checks the config now and lists the plugin's keys.
    let mut probe = expand(id, &user);
    for key in ["observation_dim", "action_dim", "goal_dim"] {
        probe.insert(key.into(), json!(1));
    }
    let inst = ModelInstance::create(factory, &Value::Object(probe))
        .map_err(|e| format!("model(\"{id}\", ...): {}", e.message))?;
    let known = inst.description().config.as_object().map(|o| o.keys().cloned().collect()).unwrap_or_default();
    Ok(Model(Rc::new(RefCell::new(ModelObj {
        id: id.into(),
        version: factory.version.clone(),
        user,
        known,
        inst: None,
        step: 0,
        phase: None,
        env_id: None,
        template: None,
        trained: false,
        last_run: None,
        dataset_hash: None,
        normalization: None,
        mask: None,
        goal: None,
        uid: host.new_id(),
        pending: None,
        desc: None,
    }))))
}

fn register_model(engine: &mut Engine, host: Rc<Host>) {
    let h = host.clone();
    engine.register_fn("model", move |id: &str| new_model(&h, id, Map::new()));
    let h = host.clone();
    engine.register_fn("model", move |id: &str, cfg: Map| new_model(&h, id, cfg));
    let h = host.clone();
    engine.register_fn("load", move |path: &str| -> RR<Model> {
        let (header, bytes) = checkpoint::read(Path::new(path)).map_err(|e| e.to_string())?;
        let factory = h.registry.model(&header.plugin_id)?;
        let mut inst = ModelInstance::create(factory, &header.config).map_err(|e| e.to_string())?;
        inst.load(&bytes).map_err(|e| e.to_string())?;
        let user = header.config.as_object().cloned().unwrap_or_default();
        let known = user.keys().cloned().collect();
        Ok(Model(Rc::new(RefCell::new(ModelObj {
            id: header.plugin_id.clone(),
            version: header.plugin_version.clone(),
            user,
            known,
            inst: Some(inst),
            step: header.training_step,
            phase: header.phase.clone(),
            env_id: (!header.env_id.is_empty()).then(|| header.env_id.clone()),
            template: None,
            trained: true,
            last_run: None,
            dataset_hash: header.dataset_hash.clone(),
            // checkpoint::read has checked them against the config and the dims.
            normalization: header.normalization.clone().map(Arc::new),
            mask: header.mask.clone(),
            goal: None,
            uid: h.new_id(),
            pending: None,
            desc: None,
        }))))
    });
    let h = host.clone();
    engine.register_fn("save", move |m: &mut Model, path: &str| -> RR<()> {
        let mut o = m.0.borrow_mut();
        super::jobs::ready(&h, &mut o)?;
        if o.inst.is_none() {
            return fail(format!("model '{}' has not been created yet (train or evaluate it first)", o.id));
        }
        needs_stats(&o, "save")?;
        let header = header_for(&o)?;
        let bytes = o.inst.as_mut().unwrap().save().map_err(|e| e.to_string())?;
        checkpoint::write(Path::new(path), &bytes, &header).map_err(|e| e.to_string().into())
    });
    engine.register_indexer_get(|m: &mut Model, prop: ImmutableString| -> RR<Dynamic> {
        let o = m.0.borrow();
        let opt = |v: Option<Value>| v.as_ref().map(from_json).unwrap_or(Dynamic::UNIT);
        Ok(match prop.as_str() {
            "id" => o.id.clone().into(),
            "version" => o.version.clone().into(),
            "k" => opt(o.value("k")),
            "L" => opt(o.value("L")),
            "step" => (o.step as i64).into(),
            "trained" => o.trained.into(),
            "created" => o.description().is_some().into(),
            "training" => o.pending.as_ref().is_some_and(|p| !p.job.is_done()).into(),
            "phase" => o.phase.clone().map(Dynamic::from).unwrap_or(Dynamic::UNIT),
            "phases" => match o.description() {
                Some(d) => Dynamic::from_array(d.phases.iter().map(|p| Dynamic::from(p.name.clone())).collect()),
                None => Dynamic::from_array(vec![]),
            },
            "config" => from_json(o.resolved().unwrap_or(&Value::Object(o.user.clone()))),
            "env" => o.env_id.clone().map(Dynamic::from).unwrap_or(Dynamic::UNIT),
            "last_run" => o.last_run.as_ref().map(|p| Dynamic::from(p.display().to_string())).unwrap_or(Dynamic::UNIT),
            "normalization" => match &o.normalization {
                Some(n) => {
                    let mut m = Map::new();
                    m.insert("mean".into(), float_array(&n.observation_mean));
                    m.insert("std".into(), float_array(&n.observation_std));
                    m.insert("goal_mean".into(), float_array(&n.goal_mean));
                    m.insert("goal_std".into(), float_array(&n.goal_std));
                    Dynamic::from_map(m)
                }
                None => Dynamic::UNIT,
            },
            other => {
                if let Some(v) = o.value(other) {
                    from_json(&v)
                } else if o.known.iter().any(|k| k == other)
                    || (o.id == "pcdt" && matches!(other, "layers" | "dropout" | "lr"))
                {
                    Dynamic::UNIT
                } else {
                    let mut valid: Vec<&str> = MODEL_FIELDS.to_vec();
                    valid.extend(o.known.iter().map(String::as_str).filter(|k| !MODEL_FIELDS.contains(k)));
                    return Err(unknown_field(&format!("Model '{}'", o.id), other, &valid));
                }
            }
        })
    });
    engine.register_indexer_set(|m: &mut Model, prop: ImmutableString, v: Dynamic| -> RR<()> {
        let mut o = m.0.borrow_mut();
        let p = prop.as_str();
        if MODEL_FIELDS.contains(&p) && !matches!(p, "k" | "L") {
            return fail(format!("Model field '{p}' is read-only"));
        }
        let known = o.known.iter().any(|k| k == p) || (o.id == "pcdt" && matches!(p, "layers" | "dropout" | "lr")) || matches!(p, "k" | "L");
        if !known {
            let mut valid: Vec<&str> = vec!["k", "L"];
            valid.extend(o.known.iter().map(String::as_str).filter(|k| !MODEL_FIELDS.contains(k)));
            return Err(unknown_field(&format!("Model '{}'", o.id), p, &valid));
        }
        if o.trained {
            return fail(format!(
                "cannot change '{p}' of model '{}' after training: it was trained for {} steps with {} and its checkpoint fixes them; create a new model(\"{}\", #{{ {p}: ... }}) instead",
                o.id,
                o.step,
                o.k_l(),
                o.id
            ));
        }
        if matches!(p, "k" | "L") && !v.as_int().is_ok_and(|n| n > 0 || (p == "L" && n == 0)) {
            return fail(format!("'{p}' must be a positive integer, got {v}"));
        }
        if let Some(j) = &o.pending {
            return fail(format!("cannot change '{p}' of model '{}' while job {} trains it", o.id, j.job.id));
        }
        let value = to_json(&v)?;
        o.inst = None; // recreated with the new config when next needed
        o.user.insert(p.to_string(), value);
        Ok(())
    });
    engine.register_fn("to_string", |m: &mut Model| format!("Model({})", m.0.borrow().summary()));
    engine.register_fn("to_debug", |m: &mut Model| format!("Model({})", m.0.borrow().id));
}

fn register_masks_goals(engine: &mut Engine, host: Rc<Host>) {
    let mk = |s: MaskSpec| -> RR<Mask> {
        s.check()?;
        Ok(Mask(Rc::new(s)))
    };
    engine.register_fn("mask_all", move || mk(MaskSpec::All));
    engine.register_fn("mask_random", move |r: f64| mk(MaskSpec::Random(r)));
    engine.register_fn("mask_keep_last", move |n: i64| mk(MaskSpec::KeepLast(n.max(0) as usize)));
    engine.register_fn("mask_span", move |n: i64| mk(MaskSpec::Span(n.max(0) as usize, n.max(0) as usize)));
    engine.register_fn("mask_span", move |a: i64, b: i64| mk(MaskSpec::Span(a.max(0) as usize, b.max(0) as usize)));
    engine.register_fn("mask_released", move || mk(MaskSpec::Released(None)));
    engine.register_fn("mask_released", move |r: Array, hp: Array, rp: Array| -> RR<Mask> {
        let f = |what: &str, a: Array| -> RR<Vec<f64>> {
            Ok(floats(what, &Dynamic::from_array(a))?.into_iter().map(f64::from).collect())
        };
        mk(MaskSpec::Released(Some((f("ratios", r)?, f("history_probs", hp)?, f("random_probs", rp)?))))
    });
    engine.register_fn("mask_mix", masks::mix_from);
    engine.register_fn("mask_fn", |f: FnPtr| Mask(Rc::new(MaskSpec::Script(f))));
    engine.register_fn("to_string", |m: &mut Mask| m.0.describe());
    engine.register_fn("to_debug", |m: &mut Mask| m.0.describe());
    engine.register_fn("float", |r: &mut ScriptRng| r.0.borrow_mut().f64());
    engine.register_fn("below", |r: &mut ScriptRng, n: i64| -> RR<i64> {
        if n <= 0 {
            return fail("rng.below(n) needs n > 0");
        }
        Ok(r.0.borrow_mut().below(n as usize) as i64)
    });
    engine.register_fn("chance", |r: &mut ScriptRng, p: f64| r.0.borrow_mut().chance(p));
    engine.register_fn("range", |r: &mut ScriptRng, lo: i64, hi: i64| -> RR<i64> {
        if lo > hi {
            return fail("rng.range(lo, hi) needs lo <= hi");
        }
        Ok(lo + r.0.borrow_mut().below((hi - lo + 1) as usize) as i64)
    });
    let h = host.clone();
    engine.register_fn("preview_mask", move |ctx: NativeCallContext, m: Dynamic, k: i64, n: i64| -> RR<Array> {
        let mask = masks::mask_from(&m)?;
        let rows = masks::preview(&ctx, &mask, k.max(0) as usize, n.clamp(0, 10_000) as usize, 0)?;
        for r in &rows {
            h.say(r);
        }
        Ok(rows.into_iter().map(Dynamic::from).collect())
    });

    engine.register_fn("goal_xy", |x: f64, y: f64| Goal::Xy(x, y));
    engine.register_fn("goal_xy", |x: i64, y: i64| Goal::Xy(x as f64, y as f64));
    engine.register_fn("goal_xyz", |x: f64, y: f64, z: f64| Goal::Xyz(x, y, z));
    engine.register_fn("goal_cell", |r: i64, c: i64| Goal::Cell(r, c));
    engine.register_fn("goal_tasks", |t: Array| -> RR<Goal> {
        let tasks = t.iter().map(|d| want_str("each task", d)).collect::<RR<Vec<_>>>()?;
        if tasks.is_empty() {
            return fail("goal_tasks needs at least one task");
        }
        Ok(Goal::Tasks(tasks))
    });
    engine.register_fn("goal_vec", |v: Array| -> RR<Goal> {
        Ok(Goal::Vector(floats("goal_vec", &Dynamic::from_array(v))?))
    });
    engine.register_fn("to_string", |g: &mut Goal| g.describe());
    engine.register_fn("to_debug", |g: &mut Goal| g.describe());
    engine.register_fn("goal_uniform_future", || GoalSampler::Builtin(GoalStrategy::UniformFuture));
    engine.register_fn("goal_final", || GoalSampler::Builtin(GoalStrategy::Final));
    engine.register_fn("goal_released", || GoalSampler::Builtin(GoalStrategy::ReleasedCode));
    engine.register_fn("goal_geometric", |p: f64| -> RR<GoalSampler> {
        let g = GoalStrategy::Geometric { p };
        g.check()?;
        Ok(GoalSampler::Builtin(g))
    });
    engine.register_fn("goal_fn", |f: FnPtr| GoalSampler::Script(f));
    engine.register_fn("to_string", |g: &mut GoalSampler| g.describe());
    engine.register_fn("to_debug", |g: &mut GoalSampler| g.describe());
    let h = host.clone();
    engine.register_fn("preview_goals", move |ctx: NativeCallContext, g: Dynamic, d: Ds, n: i64| -> RR<Array> {
        let g = goals::sampler_from(&g)?;
        let rows = goals::preview(&ctx, &g, d.0.ds.clone(), n.clamp(0, 100_000) as usize, 0)?;
        for r in &rows {
            let get = |k: &str| r.get(k).and_then(|v| v.as_int().ok()).unwrap_or(-1);
            h.say(&format!(
                "episode {:>4}  t {:>5} / len {:<5} -> goal {}",
                get("episode"),
                get("t"),
                get("len"),
                get("goal")
            ));
        }
        Ok(rows.into_iter().map(Dynamic::from_map).collect())
    });
    engine.register_indexer_get(|tr: &mut Trajectory, prop: ImmutableString| tr.get(prop.as_str()));
    engine.register_fn("state", |tr: &mut Trajectory, i: i64| tr.state(i));
    engine.register_fn("action", |tr: &mut Trajectory, i: i64| tr.action(i));
    engine.register_fn("reward", |tr: &mut Trajectory, i: i64| tr.reward(i));
    engine.register_fn("to_string", |tr: &mut Trajectory| {
        format!("Trajectory(episode {}, {} steps)", tr.episode, tr.len)
    });
}

const EVAL_OPTS: &[&str] = &["episodes", "seeds", "seed", "goal", "target_return", "parallel", "name", "quiet"];

fn do_evaluate(host: &Host, model: &Model, env: &Env, opts: Map) -> RR<Record> {
    check_keys("evaluate", &opts, EVAL_OPTS)?;
    let (env_id, env_cfg, spec) = {
        let e = env.0.borrow();
        (e.id.clone(), e.config.clone(), e.inst.spec().clone())
    };
    let episodes = opts.get("episodes").map(|e| want_u64("episodes", e)).transpose()?.unwrap_or(10).max(1) as usize;
    let seeds = seeds_from(opts.get("seeds"), opts.get("seed"))?;
    let mut mo = model.0.borrow_mut();
    super::jobs::ready(host, &mut mo)?;
    let od = spec.observation.dim;
    let default_gd = train_projection(Some(&spec), od).dim(od);
    let want_gd = mo
        .inst
        .as_ref()
        .and_then(|i| i.description().config.get("goal_dim").and_then(Value::as_u64))
        .map(|g| g as usize)
        .unwrap_or(default_gd);
    ensure_model(host, &mut mo, od, spec.action.dim, want_gd, Some(&env_id), None, None)?;
    let gd = mo
        .inst
        .as_ref()
        .unwrap()
        .description()
        .config
        .get("goal_dim")
        .and_then(Value::as_u64)
        .unwrap_or(default_gd as u64) as usize;
    needs_stats(&mo, "evaluate")?;
    let mut base = EvalOptions {
        episodes,
        goal: eval_projection(&spec, gd, mo.template.as_deref())?,
        normalization: mo.normalization.clone(),
        ..Default::default()
    };
    if let Some(g) = opts.get("goal") {
        base.reset_options = goal_from(g)?.reset_options();
    }
    if let Some(t) = opts.get("target_return") {
        base.target_return = want_f64("target_return", t)? as f32;
    }
    let parallel =
        opts.get("parallel").map(|p| want_u64("parallel", p)).transpose()?.unwrap_or(10).clamp(1, 256) as usize;
    let f = host.registry.env(&env_id)?;
    let mut envs = Vec::new();
    for _ in 0..parallel.min(episodes) {
        envs.push(EnvInstance::create(f, &env_cfg).map_err(|e| e.to_string())?);
    }
    let quiet = opt_bool(&opts, "quiet")?;
    let name = opts.get("name").map(|n| want_str("name", n)).transpose()?.unwrap_or_else(|| format!("eval-{}", mo.id));
    let mut run = host.open_run(&name)?;
    write_json_or(
        &run,
        "run.json",
        &json!({
            "kind": "evaluate",
            "augur_version": env!("CARGO_PKG_VERSION"),
            "model": { "plugin_id": mo.id, "plugin_version": mo.version, "config": mo.resolved(), "training_step": mo.step },
            "env": { "id": env_id, "plugin_version": f.version, "config": env_cfg },
            // `augur plot` draws evaluation paths over the maze from the spec's extra.maze.
            "env_spec": env_spec_json(&spec),
            "episodes_per_seed": episodes,
            "seeds": seeds,
            "reset_options": base.reset_options,
            "goal_projection": format!("{:?}", base.goal),
            "target_return": base.target_return,
            "parallel_envs": envs.len(),
            "normalization": base.normalization.as_deref(),
        }),
    )?;
    let step = mo.step;
    let id = mo.id.clone();
    let inst = mo.inst.as_mut().unwrap();
    let report =
        runs::eval::evaluate_seeds(inst, &mut envs, &base, &seeds, &mut |p| host.report(quiet, p), &host.cancel)?;
    drop(mo);
    let io = |e: std::io::Error| -> Box<rhai::EvalAltResult> { e.to_string().into() };
    run.scalar(step, "eval/score", report.mean_score).map_err(io)?;
    run.scalar(step, "eval/score_std", report.std_score).map_err(io)?;
    run.scalar(step, "eval/success_rate", report.success_rate).map_err(io)?;
    if let Some(d) = report.final_distance {
        run.scalar(step, "eval/final_distance", d).map_err(io)?;
    }
    run.flush().map_err(io)?;
    write_json_or(&run, "eval/episodes.json", &serde_json::to_value(&report.episodes).unwrap())?;
    let summary = json!({
        "kind": "evaluate",
        "status": "completed",
        "model": id,
        "env_id": env_id,
        "training_step": step,
        "mean_score": report.mean_score,
        "std_score": report.std_score,
        "success_rate": report.success_rate,
        "success_std": report.success_std,
        "final_distance": report.final_distance,
        "final_distance_std": report.final_distance_std,
        "per_seed": report.per_seed,
        "wall_s": report.wall_s,
    });
    write_json_or(&run, "summary.json", &summary)?;
    let detail = format!(
        "score {} ± {}, success {}{} ({} seed(s) × {episodes} episodes)",
        fmt_float(report.mean_score),
        fmt_float(report.std_score),
        fmt_float(report.success_rate),
        report.final_distance.map(|d| format!(", final distance {}", fmt_float(d))).unwrap_or_default(),
        seeds.len()
    );
    host.runs.borrow_mut().push(RunRow {
        kind: "evaluate".into(),
        dir: run.path.clone(),
        model: id.clone(),
        detail: detail.clone(),
        wall_s: report.wall_s,
    });
    if !quiet {
        host.say(&format!("evaluate {id} on {env_id}: {detail} in {:.1} s -> {}", report.wall_s, run.path.display()));
    }
    let opt = |v: Option<f64>| v.map(Dynamic::from_float).unwrap_or(Dynamic::UNIT);
    let mut r = Record::new("EvalResult");
    r.set("mean", report.mean_score)
        .set("std", report.std_score)
        .set("success_rate", report.success_rate)
        .set("success_std", report.success_std)
        .set("final_distance", opt(report.final_distance))
        .set("final_distance_std", opt(report.final_distance_std))
        .set("per_seed", from_json(&serde_json::to_value(&report.per_seed).unwrap()))
        .set(
            "episodes",
            Dynamic::from_array(
                report
                    .episodes
                    .iter()
                    .map(|e| {
                        let mut v = serde_json::to_value(e).unwrap();
                        v.as_object_mut().unwrap().remove("path");
                        from_json(&v)
                    })
                    .collect(),
            ),
        )
        .set("run_dir", run.path.display().to_string())
        .set("wall_s", report.wall_s);
    Ok(r)
}

fn register_eval(engine: &mut Engine, host: Rc<Host>) {
    let h = host.clone();
    engine.register_fn("evaluate", move |m: Model, e: Env| do_evaluate(&h, &m, &e, Map::new()));
    let h = host.clone();
    engine.register_fn("evaluate", move |m: Model, e: Env, opts: Map| do_evaluate(&h, &m, &e, opts));
}

fn new_rollout(host: &Host, model: &Model, env: &Env, opts: Map) -> RR<Rollout> {
    check_keys("rollout", &opts, &["goal", "seed", "target_return"])?;
    let seed = opts.get("seed").map(|s| want_u64("seed", s)).transpose()?.unwrap_or(0);
    let options = opts.get("goal").map(goal_from).transpose()?.map(|g| g.reset_options()).unwrap_or(Value::Null);
    let target = opts.get("target_return").map(|t| want_f64("target_return", t)).transpose()?.unwrap_or(1.0) as f32;
    let spec = env.0.borrow().inst.spec().clone();
    let od = spec.observation.dim;
    let mut mo = model.0.borrow_mut();
    super::jobs::ready(host, &mut mo)?;
    let default_gd = train_projection(Some(&spec), od).dim(od);
    let gd = mo
        .inst
        .as_ref()
        .and_then(|i| i.description().config.get("goal_dim").and_then(Value::as_u64))
        .map(|g| g as usize)
        .unwrap_or(default_gd);
    ensure_model(host, &mut mo, od, spec.action.dim, gd, Some(&spec.id), None, None)?;
    let proj = eval_projection(&spec, gd, mo.template.as_deref())?;
    let k =
        mo.inst.as_ref().unwrap().description().config.get("k").and_then(Value::as_u64).unwrap_or(1).max(1) as usize;
    needs_stats(&mo, "roll out")?;
    let desc = mo.inst.as_ref().unwrap().description();
    check_normalization(&mo.id, &desc.config, mo.normalization.as_deref())?;
    let norm = mo.normalization.clone();
    drop(mo);
    let mut e = env.0.borrow_mut();
    let (obs, info) = e.inst.reset(seed, &options).map_err(|e| e.to_string())?;
    let env_goal = e.inst.goal().map_err(|e| e.to_string())?;
    e.obs = obs.clone();
    e.info = info;
    e.t = 0;
    e.ret = 0.0;
    let mut ctx = ContextBuffer::new(1, k, od, spec.action.dim, gd).with_normalization(norm)?;
    ctx.reset(0, &obs, &proj.project(&env_goal), target);
    drop(e);
    Ok(Rollout(Rc::new(RefCell::new(RolloutObj {
        model: model.clone(),
        env: env.clone(),
        ctx,
        t: 0,
        ret: 0.0,
        done: false,
        success: false,
        env_goal,
        last_action: None,
        seed,
    }))))
}

fn distance(spec: &EnvSpec, obs: &[f32], goal: &[f32]) -> Option<f64> {
    let ix = &spec.position_indices;
    (!ix.is_empty() && ix.len() == goal.len())
        .then(|| ix.iter().zip(goal).map(|(&i, &g)| ((obs[i] - g) as f64).powi(2)).sum::<f64>().sqrt())
}

fn rollout_step(r: &mut RolloutObj) -> RR<Record> {
    if r.done {
        return fail(format!(
            "the rollout is over (after {} steps); start a new one with rollout(model, env, ...)",
            r.t
        ));
    }
    let mut mo = r.model.0.borrow_mut();
    let inst = mo.inst.as_mut().ok_or("the rollout's model is training in a job or was reset (its config changed)")?;
    let fields = r.ctx.fields(&inst.description().context)?;
    let action = inst.act(&fields, 1).map_err(|e| e.to_string())?;
    drop(mo);
    let mut e = r.env.0.borrow_mut();
    let t = e.inst.step(&action).map_err(|e| e.to_string())?;
    let spec = e.inst.spec().clone();
    e.obs = t.observation.clone();
    e.t += 1;
    e.ret += t.reward;
    e.info = t.info.clone();
    drop(e);
    r.ctx.record_step(0, &action, t.reward, &t.observation);
    r.t += 1;
    r.ret += t.reward;
    r.success |= (t.reward > 0.0 && spec.success.kind == "goal_distance")
        || (spec.success.kind != "goal_distance" && t.terminated);
    r.done = t.terminated || t.truncated || r.t >= spec.max_steps;
    r.last_action = Some(action.clone());
    let mut rec = Record::new("Step");
    rec.set("t", r.t as i64)
        .set("action", float_array(&action))
        .set("obs", float_array(&t.observation))
        .set("reward", t.reward)
        .set("terminated", t.terminated)
        .set("truncated", t.truncated)
        .set("done", r.done)
        .set(
            "distance",
            distance(&spec, &t.observation, &r.env_goal).map(Dynamic::from_float).unwrap_or(Dynamic::UNIT),
        );
    Ok(rec)
}

fn rollout_state(r: &RolloutObj) -> Record {
    let e = r.env.0.borrow();
    let spec = e.inst.spec();
    let mut rec = Record::new("RolloutState");
    rec.set("t", r.t as i64)
        .set("obs", float_array(&e.obs))
        .set("goal", float_array(&r.env_goal))
        .set("return", r.ret)
        .set("done", r.done)
        .set("success", r.success)
        .set("seed", r.seed as i64)
        .set("distance", distance(spec, &e.obs, &r.env_goal).map(Dynamic::from_float).unwrap_or(Dynamic::UNIT))
        .set("last_action", r.last_action.as_deref().map(float_array).unwrap_or(Dynamic::UNIT));
    rec
}

fn register_rollout(engine: &mut Engine, host: Rc<Host>) {
    let h = host.clone();
    engine.register_fn("rollout", move |m: Model, e: Env| new_rollout(&h, &m, &e, Map::new()));
    let h = host.clone();
    engine.register_fn("rollout", move |m: Model, e: Env, opts: Map| new_rollout(&h, &m, &e, opts));
    engine.register_fn("step", |r: &mut Rollout| rollout_step(&mut r.0.borrow_mut()));
    let h = host.clone();
    engine.register_fn("run", move |r: &mut Rollout, n: i64| -> RR<Record> {
        let mut o = r.0.borrow_mut();
        let mut steps = 0;
        while steps < n && !o.done {
            if h.cancelled() {
                return fail("rollout cancelled");
            }
            rollout_step(&mut o)?;
            steps += 1;
        }
        let mut rec = rollout_state(&o);
        rec.kind = "RolloutState".into();
        rec.set("steps", steps);
        Ok(rec)
    });
    engine.register_fn("state", |r: &mut Rollout| rollout_state(&r.0.borrow()));
    engine.register_fn("predictions", |r: &mut Rollout| -> RR<Record> {
        let o = r.0.borrow();
        let mut mo = o.model.0.borrow_mut();
        let inst =
            mo.inst.as_mut().ok_or("the rollout's model is training in a job or was reset (its config changed)")?;
        let fields = o.ctx.fields(&inst.description().context)?;
        let action = inst.act(&fields, 1).map_err(|e| e.to_string())?;
        let mut preds = inst.predict(&fields).map_err(|e| e.to_string())?;
        // Predicted states (PCDT's future, WT's waypoint) in raw units, as the env shows them.
        o.ctx.raw_predictions(&mut preds);
        let mut rec = Record::new("Predictions");
        rec.set("action", float_array(&action));
        for (name, t) in preds {
            let shape: Vec<usize> = t.shape.iter().skip(1).map(|&d| d.max(0) as usize).collect();
            match t.as_f32() {
                Some(data) => rec.set(&name, nested(data, &shape)),
                None => rec.set(&name, Dynamic::UNIT),
            };
        }
        Ok(rec)
    });
    engine.register_indexer_get(|r: &mut Rollout, prop: ImmutableString| -> RR<Dynamic> {
        let o = r.0.borrow();
        Ok(match prop.as_str() {
            "t" => (o.t as i64).into(),
            "done" => o.done.into(),
            "success" => o.success.into(),
            "return" => o.ret.into(),
            "goal" => float_array(&o.env_goal),
            "seed" => (o.seed as i64).into(),
            other => return Err(unknown_field("Rollout", other, &[ROLLOUT_FIELDS, ROLLOUT_METHODS].concat())),
        })
    });
    engine.register_fn("to_string", |r: &mut Rollout| {
        let o = r.0.borrow();
        format!("Rollout(t = {}, return = {}, done = {}, success = {})", o.t, fmt_float(o.ret), o.done, o.success)
    });
}

const COLLECT_OPTS: &[&str] = &["episodes", "steps", "seed", "variant", "out", "force", "quiet"];

/// `collect(env_id, #{ out, episodes | steps, seed, variant, force, quiet })`: runs the env's
/// scripted collector (as `augur collect`), writes `out` in the D4RL layout and returns it loaded.
fn do_collect(host: &Host, env_id: &str, opts: Map) -> RR<Ds> {
    use crate::collect::{self, Amount, CollectOptions};
    check_keys("collect", &opts, COLLECT_OPTS)?;
    let out = PathBuf::from(want_str(
        "out",
        opts.get("out")
            .ok_or("collect needs an output file, e.g. collect(\"sawyer-reach-v0\", #{ out: \"sawyer.hdf5\" })")?,
    )?);
    let count = |key: &str| -> RR<Option<usize>> {
        match opts.get(key).map(|v| want_u64(key, v)).transpose()? {
            Some(0) => fail(format!("collect: '{key}' must be at least 1")),
            n => Ok(n.map(|n| n as usize)),
        }
    };
    let amount = match (count("episodes")?, count("steps")?) {
        (Some(_), Some(_)) => return fail("give collect either episodes or steps, not both"),
        (Some(n), None) => Amount::Episodes(n),
        (None, Some(n)) => Amount::Steps(n),
        (None, None) => Amount::Default,
    };
    let seed = opts.get("seed").map(|s| want_u64("seed", s)).transpose()?.unwrap_or(0);
    let variant = opts.get("variant").map(|v| want_str("variant", v)).transpose()?;
    let quiet = opt_bool(&opts, "quiet")?;
    if out.exists() && !opt_bool(&opts, "force")? {
        return fail(format!("{} already exists (pass force: true to overwrite it)", out.display()));
    }
    let mut collector = collect::collector_for(env_id, variant.as_deref()).map_err(|e| e.to_string())?;
    collect::check_writable(&out, true).map_err(|e| e.to_string())?;
    let factory = host.registry.env(env_id)?;
    let mut env = EnvInstance::create(factory, &collector.env_config()).map_err(|e| e.to_string())?;
    let label = format!("collect {env_id}");
    let mut on_progress = |p: &collect::Progress| {
        let (done, total) = match p.planned_transitions {
            Some(n) => (p.transitions as u64, n as u64),
            None => (p.episodes as u64, p.planned_episodes as u64),
        };
        host.report(
            quiet,
            &Progress {
                label: label.clone(),
                done,
                total,
                elapsed: p.elapsed,
                metrics: vec![],
                finished: done >= total,
            },
        );
    };
    let options = CollectOptions { amount, seed, obs_noise: None };
    let collection =
        collect::collect(&mut env, collector.as_mut(), &options, &mut on_progress).map_err(|e| e.to_string())?;
    if host.cancelled() {
        return fail("collect cancelled");
    }
    collect::write(&out, &collection).map_err(|e| format!("{e:#}"))?;
    if !quiet {
        host.say(&format!(
            "collect {env_id}: {} episodes, {} transitions (variant {}, seed {seed}) in {:.1} s -> {}",
            collection.episodes.len(),
            collection.dataset.len(),
            collection.variant,
            collection.elapsed.as_secs_f64(),
            out.display()
        ));
    }
    let ds = crate::data::load(&out, &LoadOptions::for_env(env_id)).map_err(|e| e.to_string())?;
    let name = out.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = name.strip_suffix(".hdf5").unwrap_or(&name).to_string();
    Ok(Ds(Rc::new(DsObj {
        ds: Arc::new(ds),
        path: out,
        name,
        env_id: RefCell::new(Some(env_id.to_string())),
        hash: RefCell::new(None),
    })))
}

fn register_collect(engine: &mut Engine, host: Rc<Host>) {
    let h = host.clone();
    engine.register_fn("collect", move |env_id: &str, opts: Map| do_collect(&h, env_id, opts));
}

fn record_string(r: &Record) -> String {
    let fields: Vec<String> = r
        .map
        .iter()
        .filter(|(_, v)| !(v.is_array() && Dynamic::clone(v).into_array().map(|a| a.len() > 12).unwrap_or(false)))
        .map(|(k, v)| format!("{k}: {}", show(v)))
        .collect();
    format!("{} {{ {} }}", r.kind, fields.join(", "))
}

/// Cartesian product of a map of arrays (keys in the map's order).
fn grid_of(grid: &Map) -> RR<Vec<Map>> {
    let mut combos = vec![Map::new()];
    for (k, v) in grid {
        let values = v.clone().into_array().map_err(|_| format!("sweep / grid: '{k}' must be an array of values"))?;
        if values.is_empty() {
            return fail(format!("sweep / grid: '{k}' has no values"));
        }
        let mut next = Vec::with_capacity(combos.len() * values.len());
        for c in &combos {
            for val in &values {
                let mut m = c.clone();
                m.insert(k.clone(), val.clone());
                next.push(m);
            }
        }
        combos = next;
    }
    Ok(combos)
}

fn table_of(rows: &Array, columns: &[String]) -> RR<String> {
    let cells: Vec<Vec<String>> = rows
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let map = if let Some(r) = row.clone().try_cast::<Record>() {
                r.map
            } else {
                row.clone().try_cast::<Map>().ok_or_else(|| -> Box<rhai::EvalAltResult> {
                    format!("table: row {i} must be a map or a result, got {}", row.type_name()).into()
                })?
            };
            Ok(columns.iter().map(|c| map.get(c.as_str()).map(show).unwrap_or_else(|| "-".into())).collect())
        })
        .collect::<RR<_>>()?;
    let mut width: Vec<usize> = columns.iter().map(|c| c.chars().count()).collect();
    for r in &cells {
        for (i, c) in r.iter().enumerate() {
            width[i] = width[i].max(c.chars().count());
        }
    }
    let line = |cs: &[String]| {
        cs.iter()
            .enumerate()
            .map(|(i, c)| format!("{c:<w$}", w = width[i]))
            .collect::<Vec<_>>()
            .join("  ")
            .trim_end()
            .to_string()
    };
    let mut out = line(columns);
    out.push('\n');
    out.push_str(&width.iter().map(|w| "-".repeat(*w)).collect::<Vec<_>>().join("  "));
    for r in &cells {
        out.push('\n');
        out.push_str(&line(r));
    }
    Ok(out)
}

fn register_misc(engine: &mut Engine, host: Rc<Host>) {
    engine.register_indexer_get(|r: &mut Record, prop: ImmutableString| -> RR<Dynamic> {
        match r.map.get(prop.as_str()) {
            Some(v) => Ok(v.clone()),
            None => {
                let keys: Vec<&str> = r.map.keys().map(|k| k.as_str()).collect();
                Err(unknown_field(&r.kind, &prop, &keys))
            }
        }
    });
    engine.register_fn("to_map", |r: &mut Record| r.map.clone());
    engine.register_fn("keys", |r: &mut Record| -> Array {
        r.map.keys().map(|k| Dynamic::from(k.to_string())).collect()
    });
    engine.register_fn("to_string", |r: &mut Record| record_string(r));
    engine.register_fn("to_debug", |r: &mut Record| record_string(r));

    engine.register_fn("grid", |g: Map| -> RR<Array> { Ok(grid_of(&g)?.into_iter().map(Dynamic::from_map).collect()) });
    engine.register_fn("sweep", |ctx: NativeCallContext, g: Map, f: FnPtr| -> RR<Array> {
        let mut out = Array::new();
        for params in grid_of(&g)? {
            let result: Dynamic = f.call_within_context(&ctx, (Dynamic::from_map(params.clone()),))?;
            let mut row = params;
            if let Some(r) = result.clone().try_cast::<Record>() {
                row.extend(r.map);
            } else if result.is_map() {
                row.extend(result.cast::<Map>());
            } else {
                row.insert("result".into(), result);
            }
            out.push(Dynamic::from_map(row));
        }
        Ok(out)
    });
    engine.register_fn("table", |rows: Array, cols: Array| -> RR<String> {
        let cols = cols.iter().map(|c| want_str("each column", c)).collect::<RR<Vec<_>>>()?;
        table_of(&rows, &cols)
    });
    engine.register_fn("fmt", |x: f64, digits: i64| format!("{x:.*}", digits.clamp(0, 12) as usize));
    engine.register_fn("fmt", |x: i64, _digits: i64| x.to_string());
    engine.register_fn("fmt", |_x: (), _digits: i64| "-".to_string());
    let h = host.clone();
    engine.register_fn("has_model", move |id: &str| h.registry.find_model(id).is_some());
    let h = host.clone();
    engine.register_fn("has_env", move |id: &str| h.registry.find_env(id).is_some());
    let h = host.clone();
    engine
        .register_fn("models", move || -> Array { h.registry.models().map(|f| Dynamic::from(f.id.clone())).collect() });
    let h = host.clone();
    engine.register_fn("envs", move || -> Array { h.registry.envs().map(|f| Dynamic::from(f.id.clone())).collect() });
    let h = host.clone();
    engine.register_fn("runs_dir", move || h.runs_root.display().to_string());
    let h = host.clone();
    engine.register_fn("help", move || {
        h.say(&format!("functions: {}", FUNCTIONS.join(", ")));
        h.say(&format!("Env: {} | methods {}", ENV_FIELDS.join(", "), ENV_METHODS.join(", ")));
        h.say(&format!("Dataset: {}", DS_FIELDS.join(", ")));
        h.say(&format!("Model: {} (+ the plugin's config keys)", MODEL_FIELDS.join(", ")));
        h.say(&format!("Rollout: {} | methods {}", ROLLOUT_FIELDS.join(", "), ROLLOUT_METHODS.join(", ")));
        h.say(&format!(
            "Job: {} | methods {}",
            super::jobs::JOB_FIELDS.join(", "),
            super::jobs::JOB_METHODS.join(", ")
        ));
        h.say("help(\"train\") lists a function's options with their defaults");
    });
    let h = host.clone();
    engine.register_fn("help", move |name: &str| -> RR<()> {
        let opts: Vec<(&str, &str)> = match name {
            "train" | "start" => super::jobs::TRAIN_OPTIONS.to_vec(),
            "evaluate" => EVAL_OPTS.iter().map(|k| (*k, "")).collect(),
            "show" => vec![
                ("show(m)", "step model m in the Rollout pane, watch its predictions"),
                ("show(ds)", "t (train key) trains on this dataset"),
                ("show(mask)", "t trains with this mask; draws its patterns"),
                ("show(goal_sampler)", "t trains with this goal sampler"),
                ("show(job)", "the Training pane shows this job"),
                ("show(env(id))", "the panes load this env"),
                ("show(rollout)", "the Rollout pane takes its model, seed and goal"),
                ("show(preview_mask(mask, k, n))", "draws these patterns"),
            ],
            other if FUNCTIONS.contains(&other) => {
                h.say(&format!("{other}: no options table; help() lists every function and field"));
                return Ok(());
            }
            other => {
                return fail(format!("help: no function '{other}'{}", suggest(other, FUNCTIONS)));
            }
        };
        h.say(&format!("{name}(...) options:"));
        for (k, d) in opts {
            h.say(&format!("  {k:<18} {d}"));
        }
        Ok(())
    });
}
