//! User-defined training goal samplers (`goal_fn`): the indices a rhai goal function returns are
//! the goals the sampler uses, in training and in `preview_goals`; wrong types, out-of-range
//! indices and wrong signatures are refused naming the function, the value and the valid range;
//! an endless loop inside one is stopped by the operation limit.

use crate::support;
use support::script::TINY_PCDT;

use std::path::{Path, PathBuf};

const EPISODES: u64 = 6;
const STEPS: usize = 20;

type T = support::script::ScriptSession;

fn session_with(max_ops: u64) -> T {
    support::script::pointmass_pcdt_session(max_ops)
}

/// Goal-reaching episodes of exactly `STEPS` steps in the point-mass env, named after the env.
fn pointmass_dataset(dir: &Path) -> PathBuf {
    support::script::pointmass_dataset(dir, EPISODES, STEPS, true)
}

fn setup(t: &mut T) {
    let ds = pointmass_dataset(t.dir.path());
    let _ =
        t.s.eval_line(&format!("let ds = dataset(\"{}\"); let m = model(\"pcdt\", {TINY_PCDT});", ds.display()))
            .unwrap();
}

fn ints(v: &rhai::Dynamic, key: &str) -> Vec<i64> {
    v.clone().into_array().unwrap().iter().map(|r| r.clone().cast::<rhai::Map>()[key].as_int().unwrap()).collect()
}

#[test]
fn training_calls_the_goal_function_once_per_window_and_uses_its_index() {
    let mut t = session_with(5_000_000);
    setup(&mut t);
    // Two phases × 3 steps × batch 8 = 48 windows; every call sees 0 <= t < len = 20.
    let src = r#"
        let calls = 0;
        let bad = 0;
        let g = goal_fn(|t, len, rng| { calls += 1; if t < 0 || t >= len || len != 20 { bad += 1; } len - 1 });
        let r = train(m, ds, #{ steps: 3, batch: 8, goal: g, quiet: true });
        [calls, bad, r.step, `${g}`]
    "#;
    let v = t.s.eval_line(src).unwrap().into_array().unwrap();
    assert_eq!(v[0].as_int().unwrap(), 48, "one call per sampled window");
    assert_eq!(v[1].as_int().unwrap(), 0);
    assert_eq!(v[2].as_int().unwrap(), 6);
    assert_eq!(v[3].clone().into_string().unwrap(), "goal_fn(closure)");
    // The run records which sampler it used.
    let run = t.s.eval_line("m.last_run").unwrap().into_string().unwrap();
    let run_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(Path::new(&run).join("run.json")).unwrap()).unwrap();
    assert_eq!(run_json["goal_sampler"], "goal_fn(closure)");

    // The same path, observed: preview_goals draws windows with the real sampler and returns the
    // index the function chose and the goal vector that went into the batch.
    let rows = t.s.eval_line("preview_goals(goal_fn(|t, len, rng| t + (len - 1 - t) / 2), ds, 64)").unwrap();
    let (ts, lens, goals) = (ints(&rows, "t"), ints(&rows, "len"), ints(&rows, "goal"));
    assert_eq!(ts.len(), 64);
    for i in 0..64 {
        assert_eq!(lens[i], STEPS as i64);
        assert_eq!(goals[i], ts[i] + (lens[i] - 1 - ts[i]) / 2, "row {i}");
    }
    // goal_state is the dataset state at that index: with a final-step goal, every window of one
    // episode has the same goal vector, and a goal at t is that window's own state.
    let same = t.s.eval_line("let a = preview_goals(goal_fn(|t, len, rng| len - 1), ds, 40); let b = preview_goals(goal_final(), ds, 40); [a, b]").unwrap().into_array().unwrap();
    let (fa, fb) = (ints(&same[0], "goal"), ints(&same[1], "goal"));
    assert!(fa.iter().chain(&fb).all(|&g| g == STEPS as i64 - 1));
    let by_episode = |rows: &rhai::Dynamic| -> Vec<(i64, Vec<f64>)> {
        rows.clone()
            .into_array()
            .unwrap()
            .iter()
            .map(|r| {
                let m = r.clone().cast::<rhai::Map>();
                (
                    m["episode"].as_int().unwrap(),
                    m["goal_state"].clone().into_array().unwrap().iter().map(|x| x.as_float().unwrap()).collect(),
                )
            })
            .collect()
    };
    let a = by_episode(&same[0]);
    for (e, g) in &a {
        for (e2, g2) in &a {
            assert_eq!(e == e2, g == g2, "final goals are per episode");
        }
        assert_eq!(g.len(), 4);
    }
    // A 4-argument goal function gets the trajectory (raw states, its length and episode).
    let v = t.s.eval_line("preview_goals(|t, len, rng, traj| { if traj.len != len { throw \"len\"; } let s = traj.state(t); if s.len() != 4 { throw \"dims\"; } t }, ds, 16)").unwrap();
    assert_eq!(ints(&v, "goal"), ints(&v, "t"));
    // The preview prints one line per window.
    assert!(t.out.lock().unwrap().iter().any(|l| l.contains("-> goal")));
}

#[test]
fn wrong_types_out_of_range_indices_and_bad_signatures_are_refused() {
    let mut t = session_with(5_000_000);
    setup(&mut t);
    let err =
        t.s.eval_line("train(m, ds, #{ steps: 2, batch: 4, goal: goal_fn(|t, len, rng| \"far\"), quiet: true })")
            .unwrap_err();
    assert!(
        err.message.contains("the goal closure returned a string (far)")
            && err.message.contains("integer goal index")
            && err.message.contains("t..=len − 1"),
        "{err}"
    );
    // The error names the range for the window it happened in.
    assert!(err.message.contains("..=19"), "{err}");
    // A named function is named; a float gets a hint.
    let _ = t.s.eval_line("fn my_goal(t, len, rng) { t + 0.5 }").unwrap();
    let err = t.s.eval_line("preview_goals(goal_fn(Fn(\"my_goal\")), ds, 4)").unwrap_err();
    assert!(err.message.contains("goal function 'my_goal' returned") && err.message.contains(".to_int()"), "{err}");
    // Past the end, and before t.
    let err =
        t.s.eval_line("train(m, ds, #{ steps: 1, batch: 4, goal: goal_fn(|t, len, rng| len), quiet: true })")
            .unwrap_err();
    assert!(
        err.message.contains("returned 20") && err.message.contains("must be in") && err.message.contains("..=19"),
        "{err}"
    );
    let err = t.s.eval_line("preview_goals(goal_fn(|t, len, rng| t - 1), ds, 4)").unwrap_err();
    assert!(err.message.contains("the goal index must be in"), "{err}");
    // Wrong arity.
    let err = t.s.eval_line("preview_goals(goal_fn(|t| t), ds, 2)").unwrap_err();
    assert!(err.message.contains("must take (t, len, rng) or (t, len, rng, traj)"), "{err}");
    // Out-of-range trajectory access inside the function.
    let err = t.s.eval_line("preview_goals(|t, len, rng, traj| { traj.state(len); t }, ds, 2)").unwrap_err();
    assert!(err.message.contains("traj.state(20)") && err.message.contains("0..=19"), "{err}");
    // Nothing was trained by the failed runs.
    assert_eq!(t.s.eval_line("m.step").unwrap().as_int().unwrap(), 0);
    // Not a goal sampler at all.
    let err = t.s.eval_line("train(m, ds, #{ steps: 1, goal: 3, quiet: true })").unwrap_err();
    assert!(err.message.contains("goal_fn(|t, len, rng| index)"), "{err}");
}

#[test]
fn an_endless_loop_in_a_goal_function_is_stopped_by_the_operation_limit() {
    let mut t = session_with(200_000);
    setup(&mut t);
    let start = std::time::Instant::now();
    let err = t.s.run_source("goals.rhai", "let g = goal_fn(|t, len, rng| {\n  let i = 0;\n  loop { i += 1; }\n});\ntrain(m, ds, #{ steps: 2, batch: 4, goal: g, quiet: true });\n").unwrap_err();
    assert!(err.message.contains("operation limit") && err.message.contains("goal_fn"), "{err}");
    // rhai passes system errors (the operation limit) out of a function call at the call site:
    // the `train(...)` line, marked as coming from the goal function.
    assert_eq!(err.line, Some(5), "{err}");
    assert!(start.elapsed().as_secs() < 20);
    assert_eq!(t.s.eval_line("m.step").unwrap().as_int().unwrap(), 0);
}
