//! Training from scripts: `start(model, dataset, opts)` begins a background job and returns a
//! `Job` (`.wait()`, `.cancel()`, `.progress`, `.done`, `.result`); `train(...)` is
//! `start(...).wait()`. Every job runs the run-directory training loop on its own thread
//! ([`crate::core::jobs`]) and appears on the session's job board (in the workbench: the
//! Training pane).
//!
//! While a job trains, its model's plugin instance is with the job: using the model (evaluate,
//! save, rollout, another train) is an error that names the job, until the job has ended and its
//! result is taken back (by `wait`, `.result`, `.done` or any use of the model).

use super::api::{self, Ds, Env, Host, Model, ModelObj, Pending, Reaped, Record, RunRow};
use super::convert::*;
use super::goals::{self, Caller, GoalSampler};
use super::masks::{self, Mask, MaskSpec};
use crate::core::jobs::{EvalPlan, Job, Plan, Sinks};
use crate::data::normalize::{Normalization, StateNormalization};
use crate::data::sampler::{SamplerConfig, WindowPolicy};
use crate::plugin_host::EnvInstance;
use crate::rollout::EvalOptions;
use crate::runs::train::{PhasePlan, TrainStatus};
use rhai::{Dynamic, Engine, ImmutableString, Map, NativeCallContext};
use serde_json::{Value, json};
use std::path::Path;
use std::rc::Rc;
use std::sync::Arc;
use std::time::Duration;

/// The options of `train` / `start`, with their defaults (what `help("train")` prints).
pub const TRAIN_OPTIONS: &[(&str, &str)] = &[
    ("steps", "optimiser steps per phase (or epochs)"),
    ("epochs", "passes over the data per phase, instead of steps"),
    ("seconds", "none — a wall-clock budget per phase: it ends then, or at its steps if given and sooner"),
    ("phase", "a phase name or a list; default: all, or the ones after the last trained"),
    ("batch", "256"),
    ("lr", "the plugin's default (fixed once the model exists)"),
    ("seed", "0"),
    ("mask", "mask_released() — a Mask or a closure |k, rng| -> [bool; k]"),
    ("goal", "the model's default (goal_uniform_future() for PCDT) — or goal_fn(|t, len, rng| index)"),
    ("goal_dims", "the env's position indices when the goal is a position, else the full state"),
    ("env", "the dataset's env — an id or env(...)"),
    ("name", "\"train-<model>\" (the run directory's name)"),
    ("checkpoint_every", "steps / 10 (with seconds and no steps: at the phase's end)"),
    ("eval_env", "none — an env(...) to evaluate on during the last phase"),
    ("eval_every", "steps / 5 (with seconds and no steps: at the end)"),
    ("eval_episodes", "10"),
    ("window", "\"any\" (or \"full\": only windows with a full history)"),
    ("released", "false (the released code's sampler variant)"),
    ("quiet", "false (no progress line, no summary line)"),
    ("mask_pool", "4096 (patterns sampled from a mask closure per phase)"),
];

/// A script's handle on a job.
#[derive(Clone)]
pub struct JobRef(pub Rc<JobObj>);

pub struct JobObj {
    pub job: Arc<Job>,
    pub model: Model,
}

pub const JOB_FIELDS: &[&str] = &["id", "done", "progress", "result", "state", "run_dir", "model"];
pub const JOB_METHODS: &[&str] = &["wait", "cancel", "pause"];

/// Takes a finished job's result back into its model (instance, step, statistics) and keeps
/// the script's view of it in `host.reaped`. Does nothing while the job runs.
pub(crate) fn reap(host: &Host, mo: &mut ModelObj) {
    if !mo.pending.as_ref().is_some_and(|p| p.job.is_done()) {
        return;
    }
    let Some(p) = mo.pending.take() else { return };
    p.job.join();
    let goal_error =
        p.goal_server.and_then(|id| host.goal_servers.borrow_mut().remove(&id)).and_then(|mut s| s.take_error());
    let (model, result) = match p.job.take_finished() {
        Some(f) => (f.model, f.result),
        None => (None, Err("the job ended without a result".to_string())),
    };
    if model.is_some() {
        mo.inst = model;
        mo.desc = None;
    }
    let result = result.and_then(|r| finish(host, mo, &p, r));
    host.reaped.borrow_mut().insert(p.job.id, Reaped { result, goal_error });
}

/// Errors when the model's instance is away with a running job (after reaping a finished one).
pub(crate) fn ready(host: &Host, mo: &mut ModelObj) -> RR<()> {
    reap(host, mo);
    match &mo.pending {
        Some(p) => fail(format!(
            "model '{}' is training in job {} ({}); wait for it (j.wait()) or cancel it (j.cancel()) first",
            mo.id,
            p.job.id,
            p.job.view().state.name()
        )),
        None => Ok(()),
    }
}

/// The model's state after its job, the summary row, and the script's result record.
fn finish(host: &Host, mo: &mut ModelObj, p: &Pending, r: crate::core::jobs::Report) -> Result<Record, String> {
    let outcome = r.outcome;
    let start_step = r.start_step;
    mo.step = outcome.step;
    if outcome.step > start_step {
        mo.trained = true;
        mo.phase = r.phases.last().cloned();
        if mo.normalization.is_none() {
            mo.normalization = outcome.normalization.clone();
        }
        mo.mask = p.run_mask.clone();
        mo.goal = Some(p.goal.clone());
    }
    mo.last_run = Some(r.run_dir.clone());
    let last = r.run_dir.join("checkpoints/last.augur");
    let best = r.run_dir.join("checkpoints/best.augur");
    let loss = outcome.final_metrics.iter().rev().find(|(k, _)| k.ends_with("/loss")).map(|(_, v)| *v);
    let detail = format!(
        "{} steps ({} -> {}), {}{}",
        outcome.step - start_step,
        start_step,
        outcome.step,
        outcome.status.name(),
        loss.map(|l| format!(", loss {}", fmt_float(l))).unwrap_or_default()
    );
    host.runs.borrow_mut().push(RunRow {
        kind: "train".into(),
        dir: r.run_dir.clone(),
        model: mo.id.clone(),
        detail: detail.clone(),
        wall_s: outcome.wall_s,
    });
    match &outcome.status {
        TrainStatus::Diverged { step, phase, metric, value } => {
            let last = match outcome.last_checkpoint {
                Some(s) => format!("the last good checkpoint is {} (step {s})", last.display()),
                None => "no checkpoint was written before it".into(),
            };
            return Err(format!(
                "training of '{}' stopped at step {step} (phase {phase}): {metric} is {value}; {last}",
                mo.id
            ));
        }
        TrainStatus::Cancelled => {
            return Err(format!("training cancelled at step {}; {} holds it", outcome.step, last.display()));
        }
        TrainStatus::Completed => {}
    }
    if !p.quiet {
        host.say(&format!("train {}: {detail} in {:.1} s -> {}", mo.id, outcome.wall_s, r.run_dir.display()));
    }
    let metrics: serde_json::Map<String, Value> =
        outcome.final_metrics.iter().map(|(k, v)| (k.clone(), json!(v))).collect();
    let mut rec = Record::new("TrainResult");
    rec.set("run_dir", r.run_dir.display().to_string())
        .set("status", outcome.status.name().to_string())
        .set("step", outcome.step as i64)
        .set("steps", (outcome.step - start_step) as i64)
        .set("samples", ((outcome.step - start_step) * p.batch as u64) as i64)
        .set("loss", loss.map(Dynamic::from_float).unwrap_or(Dynamic::UNIT))
        .set("metrics", from_json(&Value::Object(metrics)))
        .set("best_step", outcome.best.as_ref().map(|b| Dynamic::from_int(b.0 as i64)).unwrap_or(Dynamic::UNIT))
        .set("best_value", outcome.best.as_ref().map(|b| Dynamic::from_float(b.1)).unwrap_or(Dynamic::UNIT))
        .set("last_checkpoint", last.display().to_string())
        .set("best_checkpoint", best.display().to_string())
        .set("wall_s", outcome.wall_s);
    Ok(rec)
}

/// Checks the options, prepares everything the job needs on this thread (datasets, masks,
/// evaluation envs, the run config), hands the model's instance to the job and starts it.
fn start(host: &Host, ctx: &NativeCallContext, model: &Model, ds: &Ds, opts: Map) -> RR<JobRef> {
    let valid: Vec<&str> = TRAIN_OPTIONS.iter().map(|(k, _)| *k).collect();
    check_keys("train", &opts, &valid)?;
    let data = ds.0.ds.clone();
    let (od, ad) = (data.observation_dim, data.action_dim);
    let env_id = match opts.get("env") {
        Some(e) if e.is::<Env>() => Some(e.clone().cast::<Env>().0.borrow().id.clone()),
        Some(e) => Some(want_str("env", e)?),
        None => ds.0.env_id.borrow().clone().or_else(|| model.0.borrow().env_id.clone()),
    };
    let spec = match &env_id {
        Some(id) => Some(host.spec_of(id)?),
        None => None,
    };
    let projection = match opts.get("goal_dims") {
        Some(d) => crate::data::goal::GoalProjection::Indices(
            floats("goal_dims", d)?.into_iter().map(|x| x as usize).collect(),
        ),
        None => crate::rollout::train_projection(spec.as_ref(), od),
    };
    projection.check(od)?;
    let gd = projection.dim(od);
    let seed = opts.get("seed").map(|s| want_u64("seed", s)).transpose()?;
    let lr = opts.get("lr").map(|s| want_f64("lr", s)).transpose()?;
    let mut mo = model.0.borrow_mut();
    api::model::ensure_model(host, &mut mo, od, ad, gd, env_id.as_deref(), seed, lr)?;
    if mo.template.is_none() && !data.is_empty() {
        mo.template = Some(data.observation(0).to_vec());
    }
    let dataset_hash = ds.0.hash();
    let desc = mo.description().cloned().ok_or("the model has no instance")?;
    let all: Vec<String> = desc.phases.iter().map(|p| p.name.clone()).collect();
    let phases: Vec<String> = match opts.get("phase") {
        Some(p) if p.is_array() => {
            p.clone().into_array().unwrap_or_default().iter().map(|x| want_str("phase", x)).collect::<RR<_>>()?
        }
        Some(p) => vec![want_str("phase", p)?],
        None => match &mo.phase {
            Some(last) if all.contains(last) => all.iter().skip_while(|p| *p != last).cloned().collect(),
            _ => all.clone(),
        },
    };
    for p in &phases {
        if !all.contains(p) {
            return fail(format!(
                "model '{}' has no phase '{p}'{}; its phases: {}",
                mo.id,
                suggest(p, &all.iter().map(String::as_str).collect::<Vec<_>>()),
                all.join(", ")
            ));
        }
    }
    let batch = opts.get("batch").map(|b| want_u64("batch", b)).transpose()?.unwrap_or(256).max(1) as usize;
    let budget = match opts.get("seconds").map(|s| want_f64("seconds", s)).transpose()? {
        Some(s) if s.is_finite() && s > 0.0 => Some(Duration::from_secs_f64(s)),
        Some(s) => return fail(format!("seconds must be a positive number of seconds, got {s}")),
        None => None,
    };
    let steps = match (opts.get("steps"), opts.get("epochs")) {
        (Some(_), Some(_)) => return fail("give train either steps or epochs, not both"),
        (Some(s), None) => want_u64("steps", s)?,
        (None, Some(e)) => (want_f64("epochs", e)? * data.len() as f64 / batch as f64).ceil().max(1.0) as u64,
        // Only the clock ends the phase.
        (None, None) if budget.is_some() => u64::MAX,
        (None, None) => {
            return fail("train needs steps, epochs or seconds, e.g. train(m, ds, #{ steps: 200 })");
        }
    };
    let mut sampler = SamplerConfig {
        batch_size: batch,
        seed: seed.unwrap_or(0).wrapping_add(mo.step),
        projection,
        ..Default::default()
    };
    if api::options::opt_bool(&opts, "released")? {
        sampler = sampler.released_code();
    }
    let goal_sampler = opts.get("goal").map(goals::sampler_from).transpose()?;
    if let Some(GoalSampler::Builtin(g)) = &goal_sampler {
        sampler.goal = g.clone();
    }
    if let Some(w) = opts.get("window") {
        sampler.window = match want_str("window", w)?.as_str() {
            "any" => WindowPolicy::AnyStep,
            "full" => WindowPolicy::FullHistory,
            other => return fail(format!("window must be \"any\" or \"full\", got \"{other}\"")),
        };
    }
    sampler.apply_model(&desc);
    sampler.batch_size = batch;
    // State normalisation (DT normalises states by the dataset mean/std): a model keeps the
    // statistics of its first training data, so a resume on other data stays consistent with
    // its weights.
    let norm_mode = StateNormalization::from_config(&mo.id, &desc.config)?;
    let normalization = match norm_mode {
        StateNormalization::None => None,
        StateNormalization::MeanStd => Some(match &mo.normalization {
            Some(n) => n.clone(),
            None => Arc::new(Normalization::from_dataset(&data, &sampler.projection)?),
        }),
    };
    sampler.normalization = normalization.clone();
    let mask = match opts.get("mask") {
        Some(m) => masks::mask_from(m)?,
        None => Mask(Rc::new(MaskSpec::Released(None))),
    };
    let mask_text = mask.0.label();
    let pool = opts
        .get("mask_pool")
        .map(|p| want_u64("mask_pool", p))
        .transpose()?
        .map(|p| p as usize)
        .unwrap_or(host.mask_pool);
    // Built now: a closure's patterns are sampled here (with clear errors), then per phase.
    let mut generators = Vec::new();
    for i in 0..phases.len() {
        generators.push(mask.0.build(ctx, sampler.k, pool, seed.unwrap_or(0) + i as u64)?);
    }
    let quiet = api::options::opt_bool(&opts, "quiet")?;
    let checkpoint_every = opts
        .get("checkpoint_every")
        .map(|c| want_u64("checkpoint_every", c))
        .transpose()?
        .unwrap_or((steps / 10).max(1));

    // Evaluation during training.
    let eval = match opts.get("eval_env") {
        Some(e) => {
            let env = e.clone().try_cast::<Env>().ok_or("eval_env must be an env(...)")?;
            let eo = env.0.borrow();
            let f = host.registry.env(&eo.id)?;
            let n = opts.get("eval_episodes").map(|c| want_u64("eval_episodes", c)).transpose()?.unwrap_or(10).max(1)
                as usize;
            let mut envs = Vec::new();
            for _ in 0..n.min(8) {
                envs.push(EnvInstance::create(f, &eo.config).map_err(|e| e.to_string())?);
            }
            let opts_eval = EvalOptions {
                episodes: n,
                goal: crate::rollout::eval_projection(eo.inst.spec(), gd, mo.template.as_deref())?,
                normalization: normalization.clone(),
                ..Default::default()
            };
            let every =
                opts.get("eval_every").map(|c| want_u64("eval_every", c)).transpose()?.unwrap_or((steps / 5).max(1));
            Some(EvalPlan { every, envs, opts: opts_eval })
        }
        None => None,
    };
    let goal_text = goal_sampler
        .as_ref()
        .map(GoalSampler::describe)
        .unwrap_or_else(|| GoalSampler::Builtin(sampler.goal.clone()).describe());
    let (goal_server, goal_factory) = match &goal_sampler {
        Some(GoalSampler::Script(f)) => {
            let (id, build) = host.goal_server(f.clone(), sampler.seed);
            (Some(id), Some(build))
        }
        _ => (None, None),
    };

    let name = opts.get("name").map(|n| want_str("name", n)).transpose()?.unwrap_or_else(|| format!("train-{}", mo.id));
    let start_step = mo.step;
    mo.dataset_hash = dataset_hash;
    let mut header = api::model::header_for(&mo)?;
    header.normalization = normalization.as_deref().cloned();
    let run_mask = desc.phases_read(augur_plugin::fields::KEEP).then(|| mask_text.clone());
    header.mask = run_mask.clone();
    let run_json = json!({
        "kind": "train",
        "augur_version": env!("CARGO_PKG_VERSION"),
        "model": { "plugin_id": mo.id, "plugin_version": mo.version, "config": desc.config },
        "env_id": env_id,
        "dataset": { "path": ds.0.path.display().to_string(), "hash": mo.dataset_hash, "transitions": data.len(), "episodes": data.episodes.len() },
        "phases": phases,
        "steps_per_phase": (steps != u64::MAX).then_some(steps),
        "seconds_per_phase": budget.map(|b| b.as_secs_f64()),
        "start_step": start_step,
        "batch": batch,
        "seed": seed.unwrap_or(0),
        "sampler_seed": sampler.seed,
        "k": sampler.k,
        "L": sampler.future_len,
        "mask": mask_text,
        "goal_sampler": goal_text,
        "state_normalization": norm_mode.name(),
        "normalization": normalization.as_deref(),
        "goal_projection": format!("{:?}", sampler.projection),
        "checkpoint_every": checkpoint_every,
        "eval_every": eval.as_ref().map(|e| e.every).unwrap_or(0),
        "resumed_from_step": (start_step > 0).then_some(start_step),
    });
    let script = host.script.borrow().as_ref().map(|(file, src)| {
        let file = Path::new(file)
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| "script.rhai".into());
        let file = if file.ends_with(".rhai") { file } else { format!("{file}.rhai") };
        (file, src.clone())
    });
    let Some(instance) = mo.inst.take() else { return fail("the model has no instance") };
    mo.desc = Some(desc.clone());
    let plan = Plan {
        model: instance,
        data: data.clone(),
        dataset_label: ds.0.name.clone(),
        phases: phases.iter().map(|p| PhasePlan { phase: p.clone(), steps, budget }).collect(),
        sampler,
        masks: generators,
        mask_label: if run_mask.is_some() { mask_text.clone() } else { "none".into() },
        goal_label: goal_text.clone(),
        goal_fn: None,
        checkpoint_every,
        start_step,
        header,
        eval,
        runs_root: host.runs_root.clone(),
        run_name: name,
        script,
        run_json,
    };
    let prepare = Box::new(move |job: &Job| {
        let mut plan = plan;
        plan.goal_fn = goal_factory.map(|build| build(data, job.cancel.clone()));
        Ok(plan)
    });
    let sinks = Sinks {
        progress: (!quiet).then(|| host.progress.clone()),
        log: None,
        weights_every: if host.panes.is_some() { 25 } else { 0 },
    };
    let label = format!("{}@{}", mo.id, env_id.clone().unwrap_or_else(|| ds.0.name.clone()));
    let job = host.jobs.spawn(&label, mo.uid, prepare, sinks);
    mo.pending = Some(Pending { job: job.clone(), quiet, goal_server, run_mask, goal: goal_text, batch });
    drop(mo);
    Ok(JobRef(Rc::new(JobObj { job, model: model.clone() })))
}

/// Waits for the job, answering its goal questions; Ctrl-C (the session's cancel flag) cancels
/// it. Returns the train result record, or the job's error.
fn wait(host: &Host, ctx: &NativeCallContext, j: &JobRef) -> RR<Record> {
    let caller = Caller::Ctx(ctx);
    while !j.0.job.is_done() {
        if host.cancel.load(std::sync::atomic::Ordering::Relaxed) {
            j.0.job.request_cancel();
        }
        host.pump(&caller, Duration::from_millis(20));
    }
    result(host, j).unwrap_or_else(|| fail("the job ended without a result"))
}

/// The finished job's result (reaping it first); `None` while it runs.
fn result(host: &Host, j: &JobRef) -> Option<RR<Record>> {
    if !j.0.job.is_done() {
        return None;
    }
    reap(host, &mut j.0.model.0.borrow_mut());
    let mut reaped = host.reaped.borrow_mut();
    let r = reaped.get_mut(&j.0.job.id)?;
    Some(match &r.result {
        Ok(rec) => Ok(rec.clone()),
        Err(msg) => Err(r.goal_error.take().unwrap_or_else(|| msg.clone().into())),
    })
}

fn describe(j: &JobObj) -> String {
    let v = j.job.view();
    let loss = v.last_loss.map(|l| format!(", loss {}", fmt_float(l))).unwrap_or_default();
    let eval = v.last_eval.map(|e| format!(", eval {:.1}", e.score)).unwrap_or_default();
    let why = v.message.map(|m| format!(": {m}")).unwrap_or_default();
    format!("Job({} {}: {} {}/{}{loss}{eval}{why})", j.job.id, j.job.name, v.state.name(), v.step, v.total)
}

fn progress_record(j: &JobObj) -> Record {
    let v = j.job.view();
    let mut r = Record::new("JobProgress");
    r.set("state", v.state.name().to_string())
        .set("step", v.step as i64)
        .set("total", v.total as i64)
        .set("phase", v.phases.get(v.phase).cloned().map(Dynamic::from).unwrap_or(Dynamic::UNIT))
        .set("loss", v.last_loss.map(Dynamic::from_float).unwrap_or(Dynamic::UNIT))
        .set("steps_per_sec", v.steps_per_sec)
        .set("eval_score", v.last_eval.map(|e| Dynamic::from_float(e.score)).unwrap_or(Dynamic::UNIT));
    r
}

pub(crate) fn register(engine: &mut Engine, host: Rc<Host>) {
    let h = host.clone();
    engine
        .register_fn("start", move |ctx: NativeCallContext, m: Model, d: Ds, opts: Map| start(&h, &ctx, &m, &d, opts));
    let h = host.clone();
    engine.register_fn("train", move |ctx: NativeCallContext, m: Model, d: Ds, opts: Map| -> RR<Record> {
        let j = start(&h, &ctx, &m, &d, opts)?;
        wait(&h, &ctx, &j)
    });
    let h = host.clone();
    engine.register_fn("wait", move |ctx: NativeCallContext, j: &mut JobRef| wait(&h, &ctx, j));
    engine.register_fn("cancel", |j: &mut JobRef| {
        j.0.job.request_cancel();
    });
    engine.register_fn("pause", |j: &mut JobRef| -> bool { j.0.job.toggle_pause() });
    let h = host.clone();
    engine.register_indexer_get(move |j: &mut JobRef, prop: ImmutableString| -> RR<Dynamic> {
        Ok(match prop.as_str() {
            "id" => (j.0.job.id as i64).into(),
            "done" => {
                // Taking the result back here makes the model usable as soon as a script sees it.
                let done = j.0.job.is_done();
                if done {
                    reap(&h, &mut j.0.model.0.borrow_mut());
                }
                done.into()
            }
            "state" => j.0.job.view().state.name().to_string().into(),
            "progress" => Dynamic::from(progress_record(&j.0)),
            "result" => match result(&h, j) {
                Some(Ok(r)) => Dynamic::from(r),
                Some(Err(e)) => return Err(e),
                None => Dynamic::UNIT,
            },
            "run_dir" => {
                j.0.job.view().run_dir.map(|p| Dynamic::from(p.display().to_string())).unwrap_or(Dynamic::UNIT)
            }
            "model" => Dynamic::from(j.0.model.clone()),
            other => return Err(unknown_field("Job", other, &[JOB_FIELDS, JOB_METHODS].concat())),
        })
    });
    engine.register_fn("to_string", |j: &mut JobRef| describe(&j.0));
    engine.register_fn("to_debug", |j: &mut JobRef| describe(&j.0));
    let h = host;
    engine.register_fn("jobs", move || -> rhai::Array {
        h.jobs.jobs().iter().map(|j| Dynamic::from(format!("{} {} {}", j.id, j.name, j.view().state.name()))).collect()
    });
}
