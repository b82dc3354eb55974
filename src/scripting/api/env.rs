//! `env(id, config)` and the `Env` object: reset, step, render, goals.

use super::goal::Goal;
use super::host::Host;
use super::options::{env_spec_json, goal_from};
use super::record::Record;
use crate::plugin_host::EnvInstance;
use crate::scripting::convert::*;
use rhai::{Array, Dynamic, Engine, ImmutableString, Map};
use serde_json::{Value, json};
use std::cell::RefCell;
use std::rc::Rc;

pub const ENV_METHODS: &[&str] = &["reset", "step", "render", "goal", "set_goal"];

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

pub(crate) fn register_env(engine: &mut Engine, host: Rc<Host>) {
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

    pub(crate) fn reset(e: &mut Env, seed: i64, options: Value) -> RR<Array> {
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
