//! `rollout(model, env, opts)` and the `Rollout` object: one episode stepped from the script.

use crate::core::WorkbenchCmd;
use crate::rollout::{ContextBuffer, check_normalization};
use crate::scripting::convert::*;
use rhai::{Dynamic, Engine, ImmutableString, Map};
use serde_json::Value;
use std::cell::RefCell;
use std::rc::Rc;

use super::env::Env;
use super::host::Host;
use super::model::{Model, needs_stats, ready_for_env};
use super::options::goal_from;
use super::record::Record;
use crate::core::command::MirrorStep;
use crate::plugin_host::StepOutcome;
use crate::rollout::{Episode, goal_distance};

pub const ROLLOUT_METHODS: &[&str] = &["step", "run", "predictions", "state"];

pub const ROLLOUT_FIELDS: &[&str] = &["t", "done", "success", "return", "goal", "seed"];
/// One episode of a model in an env, stepped from the script.
pub struct RolloutObj {
    pub(crate) model: Model,
    pub(crate) env: Env,
    ctx: ContextBuffer,
    tally: Episode,
    pub(crate) env_goal: Vec<f32>,
    /// Every action taken, so `show(ro)` can replay the episode on the panes.
    pub(crate) actions: Vec<Vec<f32>>,
    pub(crate) seed: u64,
    /// Whether each step is mirrored on the panes (after `show(ro)`).
    pub(crate) mirrored: bool,
    /// The action `predictions()` reported for the current step, which `step()` then takes: a
    /// model that draws its actions (PCDT's mixture head) would draw another on a second call.
    pending_action: Option<Vec<f32>>,
}

#[derive(Clone)]
pub struct Rollout(pub Rc<RefCell<RolloutObj>>);

/// The keys of `rollout(m, e, #{...})`.
pub const ROLLOUT_OPTS: &[&str] = &["goal", "seed", "target_return"];

pub(crate) fn new_rollout(host: &Host, model: &Model, env: &Env, opts: Map) -> RR<Rollout> {
    check_keys("rollout", &opts, ROLLOUT_OPTS)?;
    let seed = opts.get("seed").map(|s| want_u64("seed", s)).transpose()?.unwrap_or(0);
    let options = opts.get("goal").map(goal_from).transpose()?.map(|g| g.reset_options()).unwrap_or(Value::Null);
    let target = opts.get("target_return").map(|t| want_f64("target_return", t)).transpose()?.unwrap_or(1.0) as f32;
    let spec = env.0.borrow().inst.spec().clone();
    let od = spec.observation.dim;
    let mut mo = model.0.borrow_mut();
    let (gd, proj) = ready_for_env(host, &mut mo, &spec)?;
    let k = mo.inst.as_ref().unwrap().description().context_length();
    needs_stats(&mo, "roll out")?;
    let desc = mo.inst.as_ref().unwrap().description();
    check_normalization(&mo.id, &desc.config, mo.normalization.as_deref())?;
    let norm = mo.normalization.clone();
    drop(mo);
    let mut e = env.0.borrow_mut();
    let (obs, info) = e.inst.reset(seed, &options).map_err(|e| e.to_string())?;
    let env_goal = e.inst.goal().map_err(|e| e.to_string())?;
    crate::rollout::evaluate::check_goal_taken(&e.inst, &options, &env_goal)?;
    e.obs = obs.clone();
    e.info = info;
    e.t = 0;
    e.ret = 0.0;
    let mut ctx = ContextBuffer::new(1, k, od, spec.action.dim, gd).with_normalization(norm)?;
    ctx.reset(0, &obs, &proj.project(&env_goal), target);
    drop(e);
    let ro = Rollout(Rc::new(RefCell::new(RolloutObj {
        model: model.clone(),
        env: env.clone(),
        ctx,
        tally: Episode::default(),
        env_goal,
        actions: Vec::new(),
        seed,
        mirrored: false,
        pending_action: None,
    })));
    // A rollout of the model on the panes plays there too (`show(m)`, then `rollout(m, e)`).
    if host.panes.is_some() && host.shown_model.get() == Some(model.0.borrow().uid) {
        crate::scripting::show::mirror_rollout(host, &ro)?;
    }
    Ok(ro)
}

fn rollout_step(host: &Host, r: &mut RolloutObj) -> RR<Record> {
    if r.tally.done {
        return fail(format!(
            "the rollout is over (after {} steps); start a new one with rollout(model, env, ...)",
            r.tally.t
        ));
    }
    let mut mo = r.model.0.borrow_mut();
    let inst = mo.inst.as_mut().ok_or("the rollout's model is training in a job or was reset (its config changed)")?;
    let fields = r.ctx.fields(&inst.description().context)?;
    let action = match r.pending_action.take() {
        Some(a) => a,
        None => inst.act(&fields, 1).map_err(|e| e.to_string())?,
    };
    drop(mo);
    let mut e = r.env.0.borrow_mut();
    let t = e.inst.step(&action).map_err(|e| e.to_string())?;
    let spec = e.inst.spec().clone();
    e.obs = t.observation.clone();
    e.t += 1;
    e.ret += t.reward;
    e.info = t.info.clone();
    // The panes step their own copy with this action, then take this env's exact state.
    let state = if r.mirrored && spec.state { e.inst.state().ok() } else { None };
    drop(e);
    r.ctx.record_step(0, &action, t.reward, &t.observation);
    let outcome = StepOutcome { reward: t.reward, terminated: t.terminated, truncated: t.truncated };
    r.tally.record(&spec, &outcome);
    r.actions.push(action.clone());
    if r.mirrored
        && let Some(panes) = &host.panes
    {
        panes(WorkbenchCmd::Mirror(Box::new(MirrorStep {
            action: action.clone(),
            state,
            observation: t.observation.clone(),
        })));
    }
    let mut rec = Record::new("Step");
    rec.set("t", r.tally.t as i64)
        .set("action", float_array(&action))
        .set("obs", float_array(&t.observation))
        .set("reward", t.reward)
        .set("terminated", t.terminated)
        .set("truncated", t.truncated)
        .set("done", r.tally.done)
        .set(
            "distance",
            goal_distance(&spec, &t.observation, &r.env_goal).map(Dynamic::from_float).unwrap_or(Dynamic::UNIT),
        );
    Ok(rec)
}

fn rollout_state(r: &RolloutObj) -> Record {
    let e = r.env.0.borrow();
    let spec = e.inst.spec();
    let mut rec = Record::new("RolloutState");
    rec.set("t", r.tally.t as i64)
        .set("obs", float_array(&e.obs))
        .set("goal", float_array(&r.env_goal))
        .set("return", r.tally.ret)
        .set("done", r.tally.done)
        .set("success", r.tally.success)
        .set("seed", r.seed as i64)
        .set("distance", goal_distance(spec, &e.obs, &r.env_goal).map(Dynamic::from_float).unwrap_or(Dynamic::UNIT))
        .set("last_action", r.actions.last().map(|a| float_array(a)).unwrap_or(Dynamic::UNIT));
    rec
}

pub(crate) fn register_rollout(engine: &mut Engine, host: Rc<Host>) {
    let h = host.clone();
    engine.register_fn("rollout", move |m: Model, e: Env| new_rollout(&h, &m, &e, Map::new()));
    let h = host.clone();
    engine.register_fn("rollout", move |m: Model, e: Env, opts: Map| new_rollout(&h, &m, &e, opts));
    let h = host.clone();
    engine.register_fn("step", move |r: &mut Rollout| rollout_step(&h, &mut r.0.borrow_mut()));
    let h = host.clone();
    engine.register_fn("run", move |r: &mut Rollout, n: i64| -> RR<Record> {
        let mut o = r.0.borrow_mut();
        let mut steps = 0;
        while steps < n && !o.tally.done {
            if h.cancelled() {
                return fail("rollout cancelled");
            }
            rollout_step(&h, &mut o)?;
            steps += 1;
        }
        let mut rec = rollout_state(&o);
        rec.kind = "RolloutState".into();
        rec.set("steps", steps);
        Ok(rec)
    });
    engine.register_fn("state", |r: &mut Rollout| rollout_state(&r.0.borrow()));
    engine.register_fn("predictions", |r: &mut Rollout| -> RR<Record> {
        let mut o = r.0.borrow_mut();
        let model = o.model.clone();
        let mut mo = model.0.borrow_mut();
        let inst =
            mo.inst.as_mut().ok_or("the rollout's model is training in a job or was reset (its config changed)")?;
        let fields = o.ctx.fields(&inst.description().context)?;
        let action = match &o.pending_action {
            Some(a) => a.clone(),
            None => inst.act(&fields, 1).map_err(|e| e.to_string())?,
        };
        o.pending_action = Some(action.clone());
        let mut preds = inst.predict(&fields).map_err(|e| e.to_string())?;
        preds.retain(|(name, _)| name != "action");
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
            "t" => (o.tally.t as i64).into(),
            "done" => o.tally.done.into(),
            "success" => o.tally.success.into(),
            "return" => o.tally.ret.into(),
            "goal" => float_array(&o.env_goal),
            "seed" => (o.seed as i64).into(),
            other => return Err(unknown_field("Rollout", other, &[ROLLOUT_FIELDS, ROLLOUT_METHODS].concat())),
        })
    });
    engine.register_fn("to_string", |r: &mut Rollout| {
        let o = r.0.borrow();
        let t = &o.tally;
        format!("Rollout(t = {}, return = {}, done = {}, success = {})", t.t, fmt_float(t.ret), t.done, t.success)
    });
}
