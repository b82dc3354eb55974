//! The rhai scripting API end to end: errors with positions, the sandbox, masks, goals,
//! horizons, resume, the NaN guard, typo detection and cancellation.

use crate::support;
use support::script::TINY_PCDT;

use std::path::{Path, PathBuf};

type T = support::script::ScriptSession;

fn session_with(max_ops: u64) -> T {
    support::script::pointmass_pcdt_session(max_ops)
}

fn session() -> T {
    session_with(1_000_000)
}

/// A small goal-reaching dataset in the point-mass env (8 episodes of 20 steps).
fn pointmass_dataset(dir: &Path) -> PathBuf {
    support::script::pointmass_dataset(dir, 8, 20, false)
}

fn setup_lines(t: &T) -> String {
    let ds = pointmass_dataset(t.dir.path());
    format!(
        "let ds = dataset(\"{}\");\nlet e = env(\"mujoco-pointmass-v0\");\nlet m = model(\"pcdt\", {TINY_PCDT});\n",
        ds.display()
    )
}

#[test]
fn a_syntax_error_reports_line_column_and_a_caret() {
    let mut t = session();
    let err = t.s.run_source("broken.rhai", "let a = 1;\nlet b = a +;\nprint(b);\n").unwrap_err();
    assert_eq!(err.source_name, "broken.rhai");
    assert_eq!(err.line, Some(2), "{err}");
    assert_eq!(err.column, Some(12), "{err}");
    let text = err.to_string();
    assert!(text.starts_with("broken.rhai:2:12: "), "{text}");
    assert!(text.contains("2 | let b = a +;") && text.contains("  |            ^"), "{text}");
    // A runtime error points at the call.
    let err = t.s.run_source("rt.rhai", "let x = 1;\n\nlet y = mask_random(2.0);\n").unwrap_err();
    assert_eq!((err.line, err.column), (Some(3), Some(9)), "{err}");
    assert!(err.message.contains("ratio must be in [0, 1]"), "{err}");
}

#[test]
fn an_endless_loop_is_stopped_by_the_operation_limit() {
    let mut t = session_with(50_000);
    let start = std::time::Instant::now();
    let err = t.s.run_source("loop.rhai", "let i = 0;\nloop { i += 1; }\n").unwrap_err();
    assert!(err.message.contains("operation limit"), "{err}");
    assert_eq!(err.line, Some(2));
    assert!(start.elapsed().as_secs() < 5);
    // eval is disabled.
    assert!(t.s.eval_line("eval(\"1 + 1\")").is_err());
}

#[test]
fn the_cancel_flag_interrupts_a_running_script() {
    let mut t = session_with(0);
    let flag = t.s.cancel_flag();
    let h = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(200));
        flag.store(true, std::sync::atomic::Ordering::Relaxed);
    });
    let err = t.s.run_source("spin.rhai", "let x = 0;\nwhile true { x += 1; }\n").unwrap_err();
    h.join().unwrap();
    assert!(err.message.contains("cancelled"), "{err}");
    // The next evaluation starts with the flag cleared; variables survived.
    assert!(t.s.eval_line("x > 0").unwrap().as_bool().unwrap());
}

#[test]
fn mask_previews_match_the_pattern_and_bad_closures_are_rejected() {
    let mut t = session();
    let _ = t.s.eval_line("preview_mask(mask_keep_last(2), 4, 3)").unwrap();
    assert_eq!(*t.out.lock().unwrap(), vec!["..##", "..##", "..##"]);
    t.out.lock().unwrap().clear();
    let rows = t.s.eval_line("preview_mask(mask_random(0.5), 6, 20)").unwrap().into_array().unwrap();
    assert_eq!(rows.len(), 20);
    for r in t.out.lock().unwrap().iter() {
        assert_eq!(r.len(), 6);
        assert_eq!(r.matches('#').count(), 3, "{r}");
    }
    t.out.lock().unwrap().clear();
    // A user closure: keep every other position, newest kept.
    let _ =
        t.s.eval_line("preview_mask(|k, rng| { let m = []; for i in 0..k { m.push((k - 1 - i) % 2 == 0); } m }, 5, 2)")
            .unwrap();
    assert_eq!(*t.out.lock().unwrap(), vec!["#.#.#", "#.#.#"]);
    let err = t.s.eval_line("preview_mask(|k, rng| [true, false], 3, 2)").unwrap_err();
    assert!(err.message.contains("returned an array of 2 values, but k = 3"), "{err}");
    let err = t.s.eval_line("preview_mask(|k, rng| 5, 3, 1)").unwrap_err();
    assert!(err.message.contains("must return an array of k = 3 bools"), "{err}");
    // Mixtures take [weight, mask] pairs.
    let rows =
        t.s.eval_line("preview_mask(mask_mix([[1.0, mask_keep_last(1)], [0.0, mask_all()]]), 3, 4)")
            .unwrap()
            .into_array()
            .unwrap();
    assert!(rows.iter().all(|r| r.clone().into_string().unwrap() == "..#"));
}

#[test]
fn scripted_goals_reach_the_env() {
    let mut t = session();
    let g =
        t.s.eval_line("let e = env(\"mujoco-pointmass-v0\"); e.reset(3, goal_xy(0.5, -0.25)); e.goal()")
            .unwrap()
            .into_array()
            .unwrap();
    let g: Vec<f64> = g.iter().map(|v| v.as_float().unwrap()).collect();
    assert!((g[0] - 0.5).abs() < 1e-6 && (g[1] + 0.25).abs() < 1e-6, "{g:?}");
    // Through a rollout of an (untrained) model, the goal reaches the env and the context.
    let src = format!(
        "let m = model(\"pcdt\", {TINY_PCDT}); let r = rollout(m, e, #{{ goal: goal_xy(-0.4, 0.3), seed: 1 }}); r.step(); [r.state().goal, e.goal(), r.predictions().future_states.len()]"
    );
    let v = t.s.eval_line(&src).unwrap().into_array().unwrap();
    for gv in &v[..2] {
        let g: Vec<f64> = gv.clone().into_array().unwrap().iter().map(|x| x.as_float().unwrap()).collect();
        assert!((g[0] + 0.4).abs() < 1e-6 && (g[1] - 0.3).abs() < 1e-6, "{g:?}");
    }
    assert_eq!(v[2].as_int().unwrap(), 4, "L predicted future states");
}

/// A model that draws its actions (PCDT's mixture head): `predictions().action` is the action
/// the next `step()` takes, however often it is asked, and later steps draw again.
#[test]
fn a_drawn_action_shown_by_predictions_is_the_one_step_takes() {
    let mut t = session();
    let mixture = TINY_PCDT.replace("#{ ", "#{ action_head: \"mixture\", action_components: 8, ");
    let src = format!(
        "let e = env(\"mujoco-pointmass-v0\"); let m = model(\"pcdt\", {mixture}); let r = rollout(m, e, #{{ seed: 1 }});
         let shown = []; let taken = [];
         for i in 0..6 {{ shown.push(r.predictions().action); shown.push(r.predictions().action); taken.push(r.step().action); }}
         [shown, taken]"
    );
    let v = t.s.eval_line(&src).unwrap().into_array().unwrap();
    let floats = |d: &rhai::Dynamic| -> Vec<Vec<f64>> {
        d.clone()
            .into_array()
            .unwrap()
            .iter()
            .map(|a| a.clone().into_array().unwrap().iter().map(|x| x.as_float().unwrap()).collect())
            .collect()
    };
    let (shown, taken) = (floats(&v[0]), floats(&v[1]));
    for (i, a) in taken.iter().enumerate() {
        assert_eq!(&shown[2 * i], a, "step {i}: predictions() showed another action than step() took");
        assert_eq!(&shown[2 * i + 1], a, "step {i}: a second predictions() call drew again");
    }
}

#[test]
fn horizons_are_settable_before_training_and_refused_after() {
    let mut t = session();
    let setup = setup_lines(&t);
    let _ = t.s.run_source("setup.rhai", &setup).unwrap();
    let _ = t.s.eval_line("m.k = 2; m.L = 3;").unwrap();
    assert_eq!(t.s.eval_line("m.k").unwrap().as_int().unwrap(), 2);
    let _ = t.s.eval_line("train(m, ds, #{ steps: 3, batch: 8, quiet: true })").unwrap();
    assert_eq!(
        t.s.eval_line("[m.k, m.L, m.step]")
            .unwrap()
            .into_array()
            .unwrap()
            .iter()
            .map(|x| x.as_int().unwrap())
            .collect::<Vec<_>>(),
        [2, 3, 6]
    );
    let err = t.s.eval_line("m.k = 5;").unwrap_err();
    assert!(
        err.message.contains("cannot change 'k'") && err.message.contains("trained for 6 steps with k = 2, L = 3"),
        "{err}"
    );
    let err = t.s.eval_line("m.L = 50;").unwrap_err();
    assert!(err.message.contains("cannot change 'L'"), "{err}");
    // A custom mask of the wrong length is refused before training starts.
    let err = t.s.eval_line("let m2 = model(\"pcdt\", #{ k: 3, L: 2, hidden: 16, encoder_layers: 1, ae_heads: 2, policy_layers: 1 }); train(m2, ds, #{ steps: 1, batch: 4, mask: |k, rng| [true] })").unwrap_err();
    assert!(err.message.contains("returned an array of 1 values, but k = 3"), "{err}");
}

#[test]
fn typos_in_fields_and_options_list_the_valid_names() {
    let mut t = session();
    let setup = setup_lines(&t);
    let _ = t.s.run_source("setup.rhai", &setup).unwrap();
    let err = t.s.eval_line("m.kk").unwrap_err();
    assert!(
        err.message.contains("no field 'kk'")
            && err.message.contains("did you mean 'k'")
            && err.message.contains("valid fields: id, version, k, L"),
        "{err}"
    );
    let err = t.s.eval_line("e.obs_dimm").unwrap_err();
    assert!(err.message.contains("did you mean 'obs_dim'") && err.message.contains("action_dim"), "{err}");
    let err = t.s.eval_line("ds.transitons").unwrap_err();
    assert!(err.message.contains("did you mean 'transitions'"), "{err}");
    // max_return is the best episode return of the loaded data.
    let path = t.s.eval_line("ds.path").unwrap().into_string().unwrap();
    let data = augur::data::load(std::path::Path::new(&path), &augur::data::LoadOptions::default()).unwrap();
    let best = data.episodes.iter().map(|e| data.rewards[e.clone()].iter().sum::<f64>()).fold(f64::MIN, f64::max);
    assert_eq!(t.s.eval_line("ds.max_return").unwrap().as_float().unwrap(), best);
    let err = t.s.eval_line("train(m, ds, #{ stesp: 3 })").unwrap_err();
    assert!(
        err.message.contains("unknown train option 'stesp'") && err.message.contains("did you mean 'steps'"),
        "{err}"
    );
    let err = t.s.eval_line("m.hiden = 8;").unwrap_err();
    assert!(err.message.contains("did you mean 'hidden'"), "{err}");
    let err = t.s.eval_line("model(\"pcdt\", #{ hiddn: 8 })").unwrap_err();
    assert!(err.message.contains("hiddn"), "{err}");
    // A misspelt plugin id lists the loaded ones and suggests the closest.
    let err = t.s.eval_line("model(\"pcdtt\", #{})").unwrap_err();
    assert!(
        err.message.contains("no model plugin provides 'pcdtt'") && err.message.contains("did you mean 'pcdt'"),
        "{err}"
    );
    // Completion knows the API and the variables' fields.
    assert!(t.s.completions("mask_k").contains(&"mask_keep_last".to_string()));
    assert!(t.s.completions("m.enc").contains(&"m.encoder_layers".to_string()));
    assert!(t.s.completions("e.re").contains(&"e.reset".to_string()));
}

#[test]
fn resume_continues_the_step_count_and_nan_stops_cleanly() {
    let mut t = session();
    let setup = setup_lines(&t);
    let _ = t.s.run_source("setup.rhai", &setup).unwrap();
    let ckpt = t.dir.path().join("m.augur");
    let src = format!(
        "train(m, ds, #{{ phase: \"autoencoder\", steps: 4, batch: 8, quiet: true }});\nsave(m, \"{0}\");\nlet m2 = load(\"{0}\");\nlet r = train(m2, ds, #{{ phase: \"autoencoder\", steps: 3, batch: 8, quiet: true }});\n[m2.step, r.run_dir]",
        ckpt.display()
    );
    let v = t.s.eval_line(&src).unwrap().into_array().unwrap();
    assert_eq!(v[0].as_int().unwrap(), 7);
    let run = PathBuf::from(v[1].clone().into_string().unwrap());
    let csv = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let steps: Vec<u64> = csv
        .lines()
        .skip(1)
        .filter(|l| l.contains("autoencoder/loss"))
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(steps, [5, 6, 7]);
    let (h, _) = augur::checkpoint::read(&run.join("checkpoints/last.augur")).unwrap();
    assert_eq!(h.training_step, 7);
    // PCDT reads a keep mask: the checkpoint records the pattern it was trained with.
    let mask = h.mask.expect("the checkpoint records the training mask");
    assert!(!mask.is_empty() && mask != "-", "{mask}");

    // lr = 1e30: the first update blows the weights up, a later loss is not finite.
    let err = t.s.eval_line("let m3 = model(\"pcdt\", #{ k: 3, L: 4, hidden: 16, encoder_layers: 1, ae_heads: 2, policy_layers: 1, ae_grad_clip: () }); train(m3, ds, #{ phase: \"autoencoder\", steps: 20, batch: 8, lr: 1e30, checkpoint_every: 1, quiet: true })").unwrap_err();
    assert!(err.message.contains("stopped at step") && err.message.contains("loss is"), "{err}");
    let step: u64 = err.message.split("stopped at step ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(step >= 2, "{err}");
    let runs: Vec<PathBuf> = std::fs::read_dir(t.dir.path().join("runs")).unwrap().map(|e| e.unwrap().path()).collect();
    let diverged = runs
        .iter()
        .find(|r| std::fs::read_to_string(r.join("summary.json")).is_ok_and(|s| s.contains("\"diverged\"")))
        .expect("a diverged run");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(diverged.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "diverged");
    assert_eq!(summary["diverged"]["step"], step);
    let (h, _) = augur::checkpoint::read(&diverged.join("checkpoints/last.augur")).unwrap();
    assert_eq!(h.training_step, step - 1, "the last good step is kept");
    // The model keeps its last good step count.
    assert_eq!(t.s.eval_line("m3.step").unwrap().as_int().unwrap(), (step - 1) as i64);
}

/// `start` trains in the background: the model is busy (an error names the job) until the job
/// ends, `wait` answers the job's goal-function questions and returns the train record, and the
/// job, the model and the record print as one readable line each.
#[test]
fn start_trains_in_the_background_and_wait_returns_the_result() {
    let mut t = session_with(5_000_000);
    let setup = setup_lines(&t);
    let _ = t.s.eval_line(&setup).unwrap();
    let src = r#"
        let calls = 0;
        let j = start(m, ds, #{ steps: 20, batch: 8, quiet: true, goal: goal_fn(|t, len, rng| { calls += 1; len - 1 }) });
        let busy = "";
        try { evaluate(m, e, #{ episodes: 1 }); } catch (err) { busy = `${err}`; }
        let r = j.wait();
        [busy, r.steps, j.done, `${j}`, calls, m.step]
    "#;
    let v = t.s.eval_line(src).unwrap().into_array().unwrap();
    let busy = v[0].clone().into_string().unwrap();
    assert!(busy.contains("is training in job 1"), "{busy}");
    assert_eq!(v[1].as_int().unwrap(), 40, "two phases of 20 steps");
    assert!(v[2].as_bool().unwrap());
    let job = v[3].clone().into_string().unwrap();
    assert!(job.starts_with("Job(1 pcdt@mujoco-pointmass-v0: done 40/40, loss "), "{job}");
    assert_eq!(v[4].as_int().unwrap(), 40 * 8, "one goal question per window, answered while waiting");
    assert_eq!(v[5].as_int().unwrap(), 40);
    let m = t.s.eval_line("m").unwrap();
    assert_eq!(t.s.display(&m), "Model(pcdt k=3 L=4 hidden=16, trained 40 steps)");
    let r = t.s.eval_line("j.result").unwrap();
    assert!(t.s.display(&r).starts_with("TrainResult { "), "{}", t.s.display(&r));
    // The model is usable again: evaluation runs.
    let _ = t.s.eval_line("evaluate(m, e, #{ episodes: 1, quiet: true })").unwrap();
    // help lists train's options with their defaults.
    let _ = t.s.eval_line("help(\"train\")").unwrap();
    assert!(t.printed().contains("batch              256"), "{}", t.printed());
}

/// `evaluate`'s `reset` option passes more of the env's reset options (here the point mass's
/// start) to every episode; a non-map, or a key the goal also sets, is an error naming it.
#[test]
fn evaluate_passes_reset_options_to_every_episode() {
    let mut t = session();
    let setup = setup_lines(&t);
    let _ = t.s.eval_line(&setup).unwrap();
    let dir = t
        .s
        .eval_line("train(m, ds, #{ steps: 2, batch: 8, quiet: true }); evaluate(m, e, #{ episodes: 3, quiet: true, reset: #{ start: [0.5, -0.25] } }).run_dir")
        .unwrap()
        .into_string()
        .unwrap();
    let eps: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(std::path::Path::new(&dir).join("eval/episodes.json")).unwrap())
            .unwrap();
    let eps = eps.as_array().unwrap();
    assert_eq!(eps.len(), 3);
    for e in eps {
        let p0 = &e["path"][0];
        let (x, y) = (p0[0].as_f64().unwrap(), p0[1].as_f64().unwrap());
        assert!((x - 0.5).abs() < 1e-6 && (y + 0.25).abs() < 1e-6, "episode starts at ({x}, {y})");
    }
    let err = t.s.eval_line("evaluate(m, e, #{ episodes: 1, quiet: true, reset: 3 })").unwrap_err();
    assert!(err.message.contains("'reset' must be a map of the env's reset options"), "{err}");
    let err =
        t.s.eval_line(
            "evaluate(m, e, #{ episodes: 1, quiet: true, goal: goal_xy(0.1, 0.1), reset: #{ goal: [0.2, 0.2] } })",
        )
        .unwrap_err();
    assert!(err.message.contains("reset option 'goal' is also set by 'goal'"), "{err}");
}

/// A cancelled job stops at its next step, keeps `last.augur`, and `wait` says so.
#[test]
fn a_cancelled_job_stops_and_keeps_its_last_checkpoint() {
    let mut t = session();
    let setup = setup_lines(&t);
    let _ = t.s.eval_line(&setup).unwrap();
    let err =
        t.s.eval_line("let j = start(m, ds, #{ steps: 1000000, batch: 8, quiet: true }); j.cancel(); j.wait()")
            .unwrap_err();
    assert!(err.message.contains("training cancelled at step") && err.message.contains("last.augur"), "{err}");
    let state = t.s.eval_line("j.state").unwrap().into_string().unwrap();
    assert_eq!(state, "stopped");
    // The model came back from the job and trains again.
    let v = t.s.eval_line("train(m, ds, #{ steps: 2, batch: 8, quiet: true }).status").unwrap();
    assert_eq!(v.into_string().unwrap(), "completed");
}

/// A wall-clock budget ends each phase (methods compared at the same budget), steps or not;
/// the result says how many windows the model saw.
#[test]
fn a_seconds_budget_ends_each_phase_and_the_result_counts_samples() {
    let mut t = session();
    let setup = setup_lines(&t);
    let _ = t.s.eval_line(&setup).unwrap();
    let r = t.s.eval_line("let r = train(m, ds, #{ seconds: 0.6, batch: 8, quiet: true }); [r.status, r.steps, r.samples, r.wall_s, r.run_dir]").unwrap();
    let r = r.into_array().unwrap();
    assert_eq!(r[0].clone().into_string().unwrap(), "completed");
    let (steps, samples, wall) = (r[1].as_int().unwrap(), r[2].as_int().unwrap(), r[3].as_float().unwrap());
    // Two phases (autoencoder, policy) of 0.6 s each: a few steps each, then done.
    assert!(steps >= 2, "steps {steps}");
    assert_eq!(samples, steps * 8);
    assert!((1.2..30.0).contains(&wall), "wall {wall} s");
    let run: std::path::PathBuf = r[4].clone().into_string().unwrap().into();
    assert!(run.join("checkpoints/last.augur").is_file());
    let cfg: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(cfg["seconds_per_phase"], 0.6, "{cfg}");
    assert!(cfg["steps_per_phase"].is_null(), "{cfg}");
    // With steps too, whichever comes first: 3 steps end it long before the budget.
    let steps =
        t.s.eval_line("train(m, ds, #{ phase: \"policy\", steps: 3, seconds: 600, batch: 8, quiet: true }).steps")
            .unwrap();
    assert_eq!(steps.as_int().unwrap(), 3);
    let err = t.s.eval_line("train(m, ds, #{ seconds: -1, batch: 8 })").unwrap_err();
    assert!(err.message.contains("seconds must be a positive number"), "{err}");
}

/// Found by `make fuzz` (rhai harness): a huge seed count allocated a range of that many seeds
/// and panicked with "capacity overflow"; it is an error now.
#[test]
fn a_huge_evaluation_seed_count_is_an_error_not_a_panic() {
    let mut t = session();
    let e = t
        .s
        .eval_line(r#"let e = env("mujoco-pointmass-v0"); let m = model("pcdt", #{k: 3}); evaluate(m, e, #{seeds: 9223372036854775807})"#)
        .unwrap_err();
    assert!(e.message.contains("seeds: 9223372036854775807 is too many"), "{}", e.message);
}
