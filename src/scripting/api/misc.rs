//! Helpers for scripts: records as text, sweep grids, tables.

use super::dataset::DS_FIELDS;
use super::env::{ENV_FIELDS, ENV_METHODS};
use super::evaluate::EVAL_OPTS;
use super::host::Host;
use super::model::MODEL_FIELDS;
use super::record::Record;
use super::rollout::{ROLLOUT_FIELDS, ROLLOUT_METHODS};
use crate::scripting::convert::*;
use rhai::{Array, Dynamic, Engine, FnPtr, ImmutableString, Map, NativeCallContext};
use std::rc::Rc;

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

pub(crate) fn record_string(r: &Record) -> String {
    let fields: Vec<String> = r
        .map
        .iter()
        .filter(|(_, v)| !(v.is_array() && Dynamic::clone(v).into_array().map(|a| a.len() > 12).unwrap_or(false)))
        .map(|(k, v)| format!("{k}: {}", show(v)))
        .collect();
    format!("{} {{ {} }}", r.kind, fields.join(", "))
}

/// Cartesian product of a map of arrays (keys in the map's order).
pub(crate) fn grid_of(grid: &Map) -> RR<Vec<Map>> {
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

/// One table row: each cell left-aligned to its column's width, two spaces apart, no trailing
/// blanks (script `table(...)` and the session summary both print rows this way).
pub(crate) fn pad_row<S: AsRef<str>>(cells: &[S], widths: &[usize]) -> String {
    cells
        .iter()
        .enumerate()
        .map(|(i, c)| format!("{:<w$}", c.as_ref(), w = widths.get(i).copied().unwrap_or(0)))
        .collect::<Vec<_>>()
        .join("  ")
        .trim_end()
        .to_string()
}

pub(crate) fn table_of(rows: &Array, columns: &[String]) -> RR<String> {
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
    let line = |cs: &[String]| pad_row(cs, &width);
    let mut out = line(columns);
    out.push('\n');
    out.push_str(&width.iter().map(|w| "-".repeat(*w)).collect::<Vec<_>>().join("  "));
    for r in &cells {
        out.push('\n');
        out.push_str(&line(r));
    }
    Ok(out)
}

pub(crate) fn register_misc(engine: &mut Engine, host: Rc<Host>) {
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
            crate::scripting::jobs::JOB_FIELDS.join(", "),
            crate::scripting::jobs::JOB_METHODS.join(", ")
        ));
        h.say("help(\"train\") lists a function's options with their defaults");
    });
    let h = host.clone();
    engine.register_fn("help", move |name: &str| -> RR<()> {
        let opts: Vec<(&str, &str)> = match name {
            "train" | "start" => crate::scripting::jobs::TRAIN_OPTIONS.to_vec(),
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
