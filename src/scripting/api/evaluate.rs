//! `evaluate(model, env, opts)`: batched episodes into a run directory.

use super::env::Env;
use super::host::{Host, RunRow};
use super::model::{Model, needs_stats, ready_for_env};
use super::options::{env_spec_json, goal_from, opt_bool, seeds_from, write_json_or};
use super::record::Record;
use crate::plugin_host::EnvInstance;
use crate::rollout::EvalOptions;
use crate::runs::{self};
use crate::scripting::convert::*;
use rhai::{Dynamic, Engine, Map};
use serde_json::json;
use std::rc::Rc;

pub const EVAL_OPTS: &[&str] =
    &["episodes", "seeds", "seed", "goal", "reset", "target_return", "parallel", "name", "quiet"];

/// `evaluate`'s `reset` option (more of the env's reset options, e.g. AntMaze's
/// `#{ start_cell: [3, 3] }`) merged over the goal's; the env checks the values.
fn with_reset_options(goal: serde_json::Value, reset: &Dynamic) -> RR<serde_json::Value> {
    if !reset.is_map() {
        return fail(format!(
            "evaluate: 'reset' must be a map of the env's reset options (e.g. #{{ start_cell: [3, 3] }}), got {}",
            reset.type_name()
        ));
    }
    let mut out = match goal {
        serde_json::Value::Object(m) => m,
        _ => serde_json::Map::new(),
    };
    if let serde_json::Value::Object(extra) = to_json(reset)? {
        for (k, v) in extra {
            if out.contains_key(&k) {
                return fail(format!("evaluate: reset option '{k}' is also set by 'goal'; give it in one place"));
            }
            out.insert(k, v);
        }
    }
    Ok(serde_json::Value::Object(out))
}

pub(crate) fn do_evaluate(host: &Host, model: &Model, env: &Env, opts: Map) -> RR<Record> {
    check_keys("evaluate", &opts, EVAL_OPTS)?;
    let (env_id, env_cfg, spec) = {
        let e = env.0.borrow();
        (e.id.clone(), e.config.clone(), e.inst.spec().clone())
    };
    let episodes = opts.get("episodes").map(|e| want_u64("episodes", e)).transpose()?.unwrap_or(10).max(1) as usize;
    let seeds = seeds_from(opts.get("seeds"), opts.get("seed"))?;
    let mut mo = model.0.borrow_mut();
    let (_, goal) = ready_for_env(host, &mut mo, &spec)?;
    needs_stats(&mo, "evaluate")?;
    let mut base = EvalOptions { episodes, goal, normalization: mo.normalization.clone(), ..Default::default() };
    if let Some(g) = opts.get("goal") {
        base.reset_options = goal_from(g)?.reset_options();
    }
    if let Some(r) = opts.get("reset") {
        base.reset_options = with_reset_options(base.reset_options, r)?;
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
        runs::eval::evaluate_seeds(inst, &mut envs, &base, &seeds, &mut |p| host.report(quiet, p), &host.cancel)
            .inspect_err(|e| run.set_failure(&e.to_string()))?;
    mo.evaluation = Some(crate::checkpoint::EvaluationNote {
        env_id: env_id.clone(),
        episodes: report.episodes.len(),
        score: report.mean_score,
        success_rate: report.success_rate,
        training_step: step,
    });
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

pub(crate) fn register_eval(engine: &mut Engine, host: Rc<Host>) {
    let h = host.clone();
    engine.register_fn("evaluate", move |m: Model, e: Env| do_evaluate(&h, &m, &e, Map::new()));
    let h = host.clone();
    engine.register_fn("evaluate", move |m: Model, e: Env, opts: Map| do_evaluate(&h, &m, &e, opts));
}
