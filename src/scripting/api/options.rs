//! Option parsing shared by the API functions (booleans, seeds, goals) and run-directory JSON.

use super::goal::Goal;
use crate::runs::RunDir;
use crate::scripting::convert::*;
use augur_plugin::spec::EnvSpec;
use rhai::{Dynamic, Map};
use serde_json::Value;

pub(crate) fn opt_bool(map: &Map, key: &str) -> RR<bool> {
    match map.get(key) {
        None => Ok(false),
        Some(v) => v.as_bool().map_err(|t| format!("option '{key}' must be a bool, got {t}").into()),
    }
}

/// The most evaluation seeds a count may ask for (each seed is a full evaluation).
const MAX_SEEDS: i64 = 10_000;

pub(crate) fn seeds_from(d: Option<&Dynamic>, single: Option<&Dynamic>) -> RR<Vec<u64>> {
    if let Some(d) = d {
        if let Ok(n) = d.as_int() {
            if n <= 0 {
                return fail("seeds must be a positive count or an array of seeds");
            }
            if n > MAX_SEEDS {
                return fail(format!("seeds: {n} is too many (at most {MAX_SEEDS} evaluation seeds)"));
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

pub(crate) fn goal_from(d: &Dynamic) -> RR<Goal> {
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

pub(crate) fn write_json_or(run: &RunDir, rel: &str, v: &Value) -> RR<()> {
    run.write_json(rel, v).map_err(|e| format!("{}: {e}", run.path.join(rel).display()).into())
}

pub(crate) fn env_spec_json(spec: &EnvSpec) -> Value {
    serde_json::to_value(spec).unwrap_or(Value::Null)
}
