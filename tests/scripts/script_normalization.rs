//! State normalisation through the scripting API with the real plugins: DT_G (default
//! `mean_std`) gets the training data's statistics, evaluates and rolls out with them, saves them
//! in its checkpoint and gets them back on load; GCBC (default `none`) has none; PCDT can opt in;
//! checkpoints with missing or wrong statistics are refused; an untrained normalising model
//! cannot act.

use crate::support;

use augur::checkpoint;
use augur::data::LoadOptions;
use augur::data::goal::GoalProjection;
use augur::data::normalize::Normalization;
use augur::plugin_host::Registry;
use augur::scripting::{Session, SessionOptions};
use std::path::{Path, PathBuf};
use std::sync::Arc;

const TINY_DT: &str = r#"#{ k: 4, hidden: 32, layers: 1, heads: 2, max_timestep: 64, warmup_steps: 5 }"#;
use crate::support::script::TINY_PCDT;

fn session(dir: &Path) -> Session {
    let opts = SessionOptions {
        runs_dir: dir.join("runs"),
        datasets_dir: dir.join("datasets"),
        max_operations: 5_000_000,
        output: Arc::new(|_, _| {}),
        progress: Some(Arc::new(|_| {})),
        ..Default::default()
    };
    let reg = Registry::from_files(&[
        support::built_plugin("libaugur_env_mujoco_pointmass.so"),
        support::built_plugin("libaugur_model_pcdt.so"),
        support::built_plugin("libaugur_model_baselines.so"),
    ])
    .unwrap();
    Session::with_registry(reg, opts)
}

/// Six 20-step point-mass episodes, each ending in a timeout.
fn dataset(dir: &Path) -> PathBuf {
    support::script::pointmass_dataset(dir, 6, 20, true)
}

fn floats(v: &rhai::Dynamic) -> Vec<f32> {
    v.clone().into_array().unwrap().iter().map(|x| x.as_float().unwrap() as f32).collect()
}

#[test]
fn dt_goal_trains_evaluates_saves_and_loads_with_the_dataset_statistics() {
    let dir = tempfile::tempdir().unwrap();
    let path = dataset(dir.path());
    let mut s = session(dir.path());
    // The expected statistics: every observation; the point mass's goal is its xy (dims 0, 1).
    let ds = augur::data::load(&path, &LoadOptions::default()).unwrap();
    let want = Normalization::from_dataset(&ds, &GoalProjection::Indices(vec![0, 1])).unwrap();

    let src = format!(
        r#"
        let ds = dataset("{}");
        let e = env("mujoco-pointmass-v0");
        let m = model("dt-goal", {TINY_DT});
        let before = m.normalization;
        train(m, ds, #{{ steps: 3, batch: 8, quiet: true, eval_env: e, eval_every: 3, eval_episodes: 2 }});
        let ev = evaluate(m, e, #{{ episodes: 2, quiet: true }});
        let r = rollout(m, e, #{{ seed: 2 }});
        r.step();
        save(m, "{}");
        [before, m.state_normalization, m.normalization, ev.mean, r.t]
        "#,
        path.display(),
        dir.path().join("dt.augur").display()
    );
    let v = s.run_source("dt.rhai", &src).unwrap_or_else(|e| panic!("{e}")).into_array().unwrap();
    assert!(v[0].is_unit(), "no statistics before training");
    assert_eq!(v[1].clone().into_string().unwrap(), "mean_std", "DT_G's default");
    let stats = v[2].clone().cast::<rhai::Map>();
    assert_eq!(floats(&stats["mean"]), want.observation_mean);
    assert_eq!(floats(&stats["std"]), want.observation_std);
    assert_eq!(floats(&stats["goal_mean"]), want.goal_mean);
    assert!(v[3].as_float().unwrap().is_finite());
    assert_eq!(v[4].as_int().unwrap(), 1);

    // The checkpoint carries them; load restores them.
    let ck = dir.path().join("dt.augur");
    let (h, bytes) = checkpoint::read(&ck).unwrap();
    assert_eq!(h.normalization.as_ref(), Some(&want));
    assert_eq!(h.config["state_normalization"], "mean_std");
    let v = s
        .eval_line(&format!(
            "let l = load(\"{}\"); [l.normalization.std, evaluate(l, e, #{{ episodes: 1, quiet: true }}).mean]",
            ck.display()
        ))
        .unwrap()
        .into_array()
        .unwrap();
    assert_eq!(floats(&v[0]), want.observation_std);
    // The training run and the evaluation record the statistics.
    let runs: Vec<PathBuf> = std::fs::read_dir(dir.path().join("runs")).unwrap().map(|e| e.unwrap().path()).collect();
    let train_run = runs.iter().find(|p| p.file_name().unwrap().to_string_lossy().contains("train-dt-goal")).unwrap();
    let rj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(train_run.join("run.json")).unwrap()).unwrap();
    assert_eq!(rj["state_normalization"], "mean_std");
    assert_eq!(rj["normalization"]["observation_std"].as_array().unwrap().len(), 4);
    let (last, _) = checkpoint::read(&train_run.join("checkpoints/last.augur")).unwrap();
    assert_eq!(last.normalization.as_ref(), Some(&want));

    // `augur model checkpoint` shows them per dimension; `augur model info` names the mode.
    let out = support::augur().args(["model", "checkpoint"]).arg(&ck).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text} {}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("model 'dt-goal'") && text.contains("state normalisation: mean_std"), "{text}");
    assert!(
        text.contains("obs[3]")
            && text.contains("goal[1]")
            && text.contains(&format!("{:.6}", want.observation_mean[0])),
        "{text}"
    );
    let out = support::augur().args(["model", "info", "gcbc"]).output().unwrap();
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("state normalisation: none"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // A checkpoint whose statistics were stripped or cut is refused at load, saying why.
    let mut stripped = h.clone();
    stripped.normalization = None;
    let bad = dir.path().join("stripped.augur");
    std::fs::write(&bad, checkpoint::wrap(&bytes, &stripped).unwrap()).unwrap();
    let err = s.eval_line(&format!("load(\"{}\")", bad.display())).unwrap_err();
    assert!(err.message.contains("stripped.augur") && err.message.contains("no normalisation statistics"), "{err}");
    let mut cut = h.clone();
    cut.normalization.as_mut().unwrap().goal_mean.push(0.0);
    std::fs::write(&bad, checkpoint::wrap(&bytes, &cut).unwrap()).unwrap();
    let err = s.eval_line(&format!("load(\"{}\")", bad.display())).unwrap_err();
    assert!(err.message.contains("goal_mean has 3 entries") && err.message.contains("goal dim is 2"), "{err}");
}

#[test]
fn raw_state_models_have_no_statistics_and_pcdt_can_opt_in() {
    let dir = tempfile::tempdir().unwrap();
    let path = dataset(dir.path());
    let mut s = session(dir.path());
    let src = format!(
        r#"
        let ds = dataset("{p}");
        let e = env("mujoco-pointmass-v0");
        let g = model("gcbc", #{{ hidden: [32, 32] }});
        train(g, ds, #{{ steps: 2, batch: 8, quiet: true }});
        let p = model("pcdt", {TINY_PCDT});
        p.state_normalization = "mean_std";
        train(p, ds, #{{ steps: 2, batch: 8, quiet: true }});
        let r = rollout(p, e, #{{ seed: 1 }});
        r.step();
        let fut = r.predictions().future_states;
        [g.state_normalization, g.normalization, p.state_normalization, p.normalization.mean, fut.len(), fut[0].len()]
        "#,
        p = path.display()
    );
    let v = s.run_source("raw.rhai", &src).unwrap_or_else(|e| panic!("{e}")).into_array().unwrap();
    assert_eq!(v[0].clone().into_string().unwrap(), "none");
    assert!(v[1].is_unit());
    assert_eq!(v[2].clone().into_string().unwrap(), "mean_std");
    assert_eq!(floats(&v[3]).len(), 4);
    assert_eq!((v[4].as_int().unwrap(), v[5].as_int().unwrap()), (4, 4));

    // An untrained normalising model cannot act (it has no statistics), with a clear message.
    let err = s.eval_line("evaluate(model(\"dt-goal\", #{ k: 4, hidden: 32, layers: 1, heads: 2 }), e, #{ episodes: 1, quiet: true })").unwrap_err();
    assert!(
        err.message.contains("dt-goal") && err.message.contains("mean_std") && err.message.contains("train it"),
        "{err}"
    );
    let err = s.eval_line("model(\"gcbc\", #{ state_normalization: \"zscore\" })").unwrap_err();
    assert!(err.message.contains("zscore"), "{err}");
}
