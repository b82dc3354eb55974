//! Run directories from `augur run`: the layout, the metrics CSV, TensorBoard events,
//! checkpoints, per-episode results and the summary; script errors exit non-zero with a caret.

use crate::support;

use augur::data::d4rl::{self, WriteOptions};
use augur::data::{DatasetBuilder, SegmentOptions};
use augur::plugin_host::{EnvInstance, Registry};
use serde_json::{Value, json};
use std::path::Path;
use support::*;

fn pointmass_dataset(path: &Path) {
    let reg = Registry::from_files(&[built_plugin("libaugur_env_mujoco_pointmass.so")]).unwrap();
    let mut env = EnvInstance::create(reg.env("mujoco-pointmass-v0").unwrap(), &json!({})).unwrap();
    let mut b = DatasetBuilder::new(4, 2);
    for ep in 0..6 {
        let (mut obs, _) = env.reset(ep, &json!(null)).unwrap();
        let goal = env.goal().unwrap();
        for _ in 0..15 {
            let a: Vec<f32> = (0..2).map(|i| (3.0 * (goal[i] - obs[i]) - obs[2 + i]).clamp(-1.0, 1.0)).collect();
            let t = env.step(&a).unwrap();
            b.push(&obs, &a, t.reward, false, false, &[]);
            obs = t.observation;
        }
        b.end_episode();
    }
    d4rl::write(path, &b.finish(&SegmentOptions::default()), &WriteOptions::default()).unwrap();
}

#[test]
fn augur_run_writes_complete_run_directories() {
    let dir = tempfile::tempdir().unwrap();
    let ds_dir = dir.path().join("datasets");
    std::fs::create_dir_all(&ds_dir).unwrap();
    pointmass_dataset(&ds_dir.join("mujoco-pointmass-v0.hdf5"));
    let script = dir.path().join("exp.rhai");
    std::fs::write(
        &script,
        r#"let ds = dataset("mujoco-pointmass-v0");
let e = env("mujoco-pointmass-v0");
let m = model("pcdt", #{ k: 3, L: 4, hidden: 16, encoder_layers: 1, decoder_layers: 1, ae_heads: 2, policy_layers: 1 });
let r = train(m, ds, #{ steps: 6, batch: 8, checkpoint_every: 3, eval_env: e, eval_every: 3, eval_episodes: 2, name: "tiny" });
let ev = evaluate(m, e, #{ episodes: 2, seeds: [0, 1], goal: goal_xy(0.3, 0.3), parallel: 2 });
print(`mean ${ev.mean} std ${ev.std} n ${ev.episodes.len()}`);
"#,
    )
    .unwrap();
    let runs = dir.path().join("runs");
    let out = augur()
        .arg("run")
        .arg(&script)
        .arg("--runs-dir")
        .arg(&runs)
        .arg("--datasets-dir")
        .arg(&ds_dir)
        .output()
        .unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("n 4"), "{stdout}");
    assert!(
        stderr.contains("runs:") && stderr.contains("train") && stderr.contains("evaluate"),
        "summary table missing:\n{stderr}"
    );
    assert!(stderr.contains("100%"), "no progress lines:\n{stderr}");

    let mut dirs: Vec<_> = std::fs::read_dir(&runs).unwrap().map(|e| e.unwrap().path()).collect();
    dirs.sort();
    assert_eq!(dirs.len(), 2, "{dirs:?}");
    let train = dirs.iter().find(|d| d.file_name().unwrap().to_string_lossy().contains("_tiny_")).unwrap();
    let name = train.file_name().unwrap().to_string_lossy().into_owned();
    assert!(name.len() > 16 && name.as_bytes()[8] == b'-', "{name}");
    for f in ["run.json", "exp.rhai", "metrics.csv", "checkpoints/last.augur", "checkpoints/best.augur", "summary.json"]
    {
        assert!(train.join(f).is_file(), "{f} missing in {}", train.display());
    }
    assert!(
        std::fs::read_dir(train).unwrap().any(|e| e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with("events.out.tfevents."))
    );
    let run: Value = serde_json::from_str(&std::fs::read_to_string(train.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["model"]["plugin_id"], "pcdt");
    assert_eq!(run["env_id"], "mujoco-pointmass-v0");
    assert!(run["dataset"]["hash"].as_str().unwrap().starts_with("fnv1a64:"));
    let csv = std::fs::read_to_string(train.join("metrics.csv")).unwrap();
    assert!(csv.starts_with("step,wall_time,tag,value\n"));
    assert!(
        csv.contains(",autoencoder/loss,") && csv.contains(",policy/loss,") && csv.contains(",eval/score,"),
        "{csv}"
    );
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(train.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["step"], 12);
    assert_eq!(summary["best"]["criterion"], "eval/score (highest)");
    let (h, _) = augur::checkpoint::read(&train.join("checkpoints/last.augur")).unwrap();
    assert_eq!((h.training_step, h.phase.as_deref()), (12, Some("policy")));

    let eval = dirs.iter().find(|d| *d != train).unwrap();
    let eps: Value = serde_json::from_str(&std::fs::read_to_string(eval.join("eval/episodes.json")).unwrap()).unwrap();
    let eps = eps.as_array().unwrap();
    assert_eq!(eps.len(), 4);
    for e in eps {
        assert!(e["goal"].as_array().unwrap().iter().all(|g| (g.as_f64().unwrap() - 0.3).abs() < 1e-6), "{e}");
        assert!(e["final_distance"].as_f64().unwrap() >= 0.0 && !e["path"].as_array().unwrap().is_empty());
    }
    let s: Value = serde_json::from_str(&std::fs::read_to_string(eval.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["per_seed"].as_array().unwrap().len(), 2);
}

#[test]
fn augur_run_reports_script_errors_with_a_caret_and_fails() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("bad.rhai");
    std::fs::write(&script, "let x = 1;\nlet y = x +* 2;\n").unwrap();
    let out = augur().arg("run").arg(&script).arg("--runs-dir").arg(dir.path().join("runs")).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.rhai:2:") && err.contains("2 | let y = x +* 2;") && err.contains('^'), "{err}");
}
