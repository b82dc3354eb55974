//! Masks and goals: `mask_*`, `goal_*`, `goal_fn` and the `Goal` value.

use super::dataset::Ds;
use super::host::Host;
use crate::data::goal::GoalStrategy;
use crate::scripting::convert::*;
use crate::scripting::goals::{self, GoalSampler, Trajectory};
use crate::scripting::masks::{self, Mask, MaskSpec, ScriptRng};
use rhai::{Array, Dynamic, Engine, FnPtr, ImmutableString, NativeCallContext};
use serde_json::{Value, json};
use std::rc::Rc;

pub const RNG_METHODS: &[&str] = &["float", "below", "chance", "range"];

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
    pub(crate) fn describe(&self) -> String {
        match self {
            Goal::Xy(x, y) => format!("goal_xy({x}, {y})"),
            Goal::Xyz(x, y, z) => format!("goal_xyz({x}, {y}, {z})"),
            Goal::Cell(r, c) => format!("goal_cell({r}, {c})"),
            Goal::Tasks(t) => format!("goal_tasks({t:?})"),
            Goal::Vector(v) => format!("goal_vec({v:?})"),
        }
    }
}

pub(crate) fn register_masks_goals(engine: &mut Engine, host: Rc<Host>) {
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
