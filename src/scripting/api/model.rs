//! `model(id, config)`, the `Model` object, and creating its plugin instance once the dims are known.

use super::host::Host;
use crate::checkpoint::{self, CheckpointHeader};
use crate::core::jobs::Job;
use crate::data::normalize::{Normalization, StateNormalization};
use crate::plugin_host::ModelInstance;
use crate::rollout::GoalProjection;
use crate::scripting::convert::*;
use augur_plugin::spec::{EnvSpec, ModelDescription};
use rhai::{Dynamic, Engine, ImmutableString, Map};
use serde_json::{Value, json};
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::Arc;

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

pub struct ModelObj {
    pub id: String,
    pub version: String,
    /// The script's config, with PCDT aliases not yet expanded.
    pub user: serde_json::Map<String, Value>,
    /// Config keys the plugin knows (from a probe instance).
    pub known: Vec<String>,
    /// The probe instance's description: the model's aliases and presets.
    pub schema: ModelDescription,
    pub inst: Option<ModelInstance>,
    pub step: u64,
    pub phase: Option<String>,
    pub env_id: Option<String>,
    /// A dataset state for goal templates (AntMaze-style full-state goals).
    pub template: Option<Vec<f32>>,
    /// Its last evaluation (saved in its checkpoints).
    pub evaluation: Option<crate::checkpoint::EvaluationNote>,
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
    /// Windows per step (the result's `samples`).
    pub batch: usize,
}

#[derive(Clone)]
pub struct Model(pub Rc<RefCell<ModelObj>>);

/// The script's keys as config keys: each through the model's aliases (PCDT's `lr` sets
/// `ae_lr` and `policy_lr`).
pub(crate) fn expand(
    schema: &ModelDescription,
    user: &serde_json::Map<String, Value>,
) -> serde_json::Map<String, Value> {
    let mut out = serde_json::Map::new();
    for (k, v) in user {
        for key in schema.config_keys_of(k) {
            out.insert(key, v.clone());
        }
    }
    out
}

impl ModelObj {
    pub(crate) fn resolved(&self) -> Option<&Value> {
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
    pub(crate) fn value(&self, key: &str) -> Option<Value> {
        if let Some(c) = self.resolved() {
            let k = self.schema.config_keys_of(key).remove(0);
            if let Some(v) = c.get(&k) {
                return Some(v.clone());
            }
        }
        self.user.get(key).cloned()
    }
    pub(crate) fn k_l(&self) -> String {
        let show = |v: Option<Value>| v.map(|v| v.to_string()).unwrap_or_else(|| "default".into());
        format!("k = {}, L = {}", show(self.value("k")), show(self.value("L")))
    }
}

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
    crate::scripting::jobs::ready(host, m)?;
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
    let mut cfg = expand(&m.schema, &m.user);
    if let Some(lr) = lr {
        for key in m.schema.config_keys_of("lr") {
            cfg.insert(key, json!(lr));
        }
    }
    cfg.insert("observation_dim".into(), json!(od));
    cfg.insert("action_dim".into(), json!(ad));
    cfg.insert("goal_dim".into(), json!(gd));
    if !cfg.contains_key("seed") {
        cfg.insert("seed".into(), json!(seed.unwrap_or(0)));
    }
    // The model's own preset for this env family (PCDT: the paper's k and L), under the user's keys.
    if let Some(preset) = env_id.and_then(|e| m.schema.paper_preset(e)).and_then(Value::as_object) {
        for (k, v) in preset {
            cfg.entry(k.clone()).or_insert(v.clone());
        }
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

/// Makes `m` ready to act in `spec`'s env (its instance created for the env's dims when it has
/// none) and returns its goal dim and how the env's goal reaches it.
pub(crate) fn ready_for_env(host: &Host, m: &mut ModelObj, spec: &EnvSpec) -> RR<(usize, GoalProjection)> {
    crate::scripting::jobs::ready(host, m)?;
    let configured = |m: &ModelObj| {
        m.inst.as_ref().and_then(|i| i.description().config.get("goal_dim").and_then(Value::as_u64)).map(|g| g as usize)
    };
    let want = configured(m).unwrap_or_else(|| crate::rollout::model_goal_dim(spec));
    ensure_model(host, m, spec.observation.dim, spec.action.dim, want, Some(&spec.id), None, None)?;
    let gd = configured(m).unwrap_or(want);
    Ok((gd, crate::rollout::eval_projection(spec, gd, m.template.as_deref())?))
}

pub(crate) fn header_for(m: &ModelObj) -> RR<CheckpointHeader> {
    let d = m.description().ok_or_else(|| format!("model '{}' has not been created yet", m.id))?;
    let mut h = CheckpointHeader::for_model(d, &m.version, m.env_id.as_deref().unwrap_or_default());
    h.plugin_id = m.id.clone();
    h.normalization = m.normalization.as_deref().cloned();
    h.goal_template = m.template.clone();
    h.evaluation = m.evaluation.clone().filter(|e| e.training_step == m.step);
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

pub(crate) fn new_model(host: &Host, id: &str, cfg: Map) -> RR<Model> {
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
    // A probe instance with unit dims tells the model's aliases; a second, with the script's
    // keys, checks the config now and lists the plugin's keys.
    let unit = || {
        let mut m = serde_json::Map::new();
        for key in ["observation_dim", "action_dim", "goal_dim"] {
            m.insert(key.into(), json!(1));
        }
        m
    };
    let bare = ModelInstance::create(factory, &Value::Object(unit()))
        .map_err(|e| format!("model(\"{id}\"): {}", e.message))?;
    let mut probe = expand(bare.description(), &user);
    probe.extend(unit());
    let inst = ModelInstance::create(factory, &Value::Object(probe))
        .map_err(|e| format!("model(\"{id}\", ...): {}", e.message))?;
    let known = inst.description().config.as_object().map(|o| o.keys().cloned().collect()).unwrap_or_default();
    let schema = inst.description().clone();
    Ok(Model(Rc::new(RefCell::new(ModelObj {
        id: id.into(),
        version: factory.version.clone(),
        user,
        known,
        schema,
        inst: None,
        step: 0,
        phase: None,
        env_id: None,
        template: None,
        evaluation: None,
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

pub(crate) fn register_model(engine: &mut Engine, host: Rc<Host>) {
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
        let schema = inst.description().clone();
        Ok(Model(Rc::new(RefCell::new(ModelObj {
            id: header.plugin_id.clone(),
            version: header.plugin_version.clone(),
            user,
            known,
            schema,
            inst: Some(inst),
            step: header.training_step,
            phase: header.phase.clone(),
            env_id: (!header.env_id.is_empty()).then(|| header.env_id.clone()),
            template: header.goal_template.clone(),
            evaluation: header.evaluation.clone(),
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
        crate::scripting::jobs::ready(&h, &mut o)?;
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
                } else if o.known.iter().any(|k| k == other) || o.schema.aliases.contains_key(other) {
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
        let known = o.known.iter().any(|k| k == p) || o.schema.aliases.contains_key(p) || matches!(p, "k" | "L");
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
