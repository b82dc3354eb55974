//! Batched evaluation of a model in an env, through the real plugins.

use crate::support;

use augur::plugin_host::{EnvInstance, ModelInstance, Registry};
use augur::rollout::{EvalOptions, evaluate};
use augur_plugin::{Rng, Tensor};
use serde_json::json;
use support::*;

/// Trains `fixture-linear` to imitate a = 3·(g − p) − v on the C point mass, then evaluates it.
#[test]
fn a_trained_policy_reaches_goals_and_evaluation_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let c = compile_c_plugin(&[&c_example()], dir.path(), "libaugur_c_pointmass.so");
    let reg = Registry::from_files(&[c, built_plugin("libfixture_plugins.so")]).unwrap();
    let config = json!({"observation_dim": 4, "goal_dim": 2, "action_dim": 2, "lr": 0.2});
    let mut model = ModelInstance::create(reg.model("fixture-linear").unwrap(), &config).unwrap();

    let mut rng = Rng::new(4);
    let n = 256;
    let mut s = Vec::new();
    let mut g = Vec::new();
    let mut a = Vec::new();
    for _ in 0..n {
        let st: Vec<f32> = (0..4).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
        let gl: Vec<f32> = (0..2).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
        a.extend([3.0 * (gl[0] - st[0]) - st[2], 3.0 * (gl[1] - st[1]) - st[3]]);
        s.extend(st);
        g.extend(gl);
    }
    let batch = vec![
        ("states".to_string(), Tensor::f32(vec![n, 1, 4], s)),
        ("goals".to_string(), Tensor::f32(vec![n, 2], g)),
        ("actions".to_string(), Tensor::f32(vec![n, 1, 2], a)),
    ];
    let mut loss = f64::INFINITY;
    for _ in 0..400 {
        loss = model.train_step("policy", &batch).unwrap()[0].1;
    }
    assert!(loss < 1e-3, "loss {loss}");

    let factory = reg.env("c-pointmass-v0").unwrap();
    let mut envs: Vec<EnvInstance> = (0..6).map(|_| EnvInstance::create(factory, &json!({})).unwrap()).collect();
    let opts = EvalOptions { episodes: 20, seed: 100, ..Default::default() };
    let mut calls = 0;
    let report = evaluate(&mut model, &mut envs, &opts, |done, total| {
        calls += 1;
        assert!(done <= total);
        true
    })
    .unwrap();
    assert_eq!(report.episodes.len(), 20);
    assert_eq!(calls, 20);
    assert!(
        report.episodes.iter().enumerate().all(|(i, e)| e.episode == i && e.seed == 100 + i as u64 && e.length <= 100)
    );
    assert!(report.success_rate >= 0.8, "success rate {}: {:?}", report.success_rate, report.episodes);
    assert!((report.mean_score - 100.0 * report.success_rate).abs() < 1e-9);
    // Paths and distances are recorded per episode (the point mass's position is obs[0..2]).
    for e in &report.episodes {
        assert_eq!(e.path.len(), e.length as usize + 1);
        let (last, min) = (e.final_distance.unwrap(), e.min_distance.unwrap());
        assert!(min <= last && (!e.success || min <= 0.1 + 1e-6), "{e:?}");
    }

    // Same seeds, different parallelism: the same episodes.
    let mut fewer: Vec<EnvInstance> = (0..3).map(|_| EnvInstance::create(factory, &json!({})).unwrap()).collect();
    let again = evaluate(&mut model, &mut fewer, &opts, |_, _| true).unwrap();
    assert_eq!(again.episodes, report.episodes);

    let cancelled = evaluate(&mut model, &mut fewer, &opts, |done, _| done < 5).unwrap_err();
    assert!(cancelled.contains("cancelled after 5 of 20"), "{cancelled}");
}

/// Every pretrained checkpoint in the box (datasets/pretrained/, made by scripts/pretrain.rhai
/// and scripts/pretrain_kitchen.rhai) loads through the real plugins and still does its task: a
/// short fixed-seed evaluation on seeds it was not scored on must stay above a floor well below
/// its recorded result (success rate for goal reaching; for Kitchen, where the recorded success
/// rate is 0, the normalised score: the shipped one scored 51 over 50 episodes, 2 or 3 of the 4
/// targets in most; the floor asks for half that over its 10 episodes).
#[test]
fn pretrained_checkpoints_load_and_score_above_a_floor() {
    use augur::checkpoint;
    use augur::rollout::eval_projection;
    use std::sync::Arc;

    let reg = Registry::discover(&[]).unwrap();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/pretrained");
    // (file, episodes, floor on the success rate, floor on the score): small enough for a debug build.
    let expected = [
        ("pcdt-sawyer-reach-v0.augur", 20, 0.8, 0.0),
        ("pcdt-antmaze-umaze-v2.augur", 10, 0.5, 0.0),
        ("pcdt-kitchen-mixed-v0.augur", 10, 0.0, 25.0),
    ];
    for (file, episodes, floor, score_floor) in expected {
        let path = dir.join(file);
        let (h, bytes) = checkpoint::read(&path).unwrap_or_else(|e| panic!("{file}: {e}"));
        let recorded = h.evaluation.as_ref().unwrap_or_else(|| panic!("{file} records no evaluation"));
        assert_eq!(recorded.env_id, h.env_id);
        assert!(recorded.success_rate >= floor, "{file} was saved with success {}", recorded.success_rate);
        assert!(recorded.score >= score_floor, "{file} was saved with score {}", recorded.score);
        let Some(env_f) = reg.find_env(&h.env_id) else { panic!("build the plugins first (make build): {}", h.env_id) };
        let mut model = ModelInstance::create(reg.model(&h.plugin_id).unwrap(), &h.config).unwrap();
        model.load(&bytes).unwrap();
        let mut envs: Vec<EnvInstance> =
            (0..episodes.min(10)).map(|_| EnvInstance::create(env_f, &json!({})).unwrap()).collect();
        let spec = envs[0].spec().clone();
        let opts = EvalOptions {
            episodes,
            seed: 50_000,
            goal: eval_projection(&spec, h.goal_dim, h.goal_template.as_deref()).unwrap(),
            normalization: h.normalization.clone().map(Arc::new),
            ..Default::default()
        };
        let r = evaluate(&mut model, &mut envs, &opts, |_, _| true).unwrap();
        assert!(
            r.success_rate >= floor && r.mean_score >= score_floor,
            "{file}: success {} / score {} over {episodes} episodes (floors {floor} / {score_floor}, recorded {} / {})",
            r.success_rate,
            r.mean_score,
            recorded.success_rate,
            recorded.score
        );
    }
}
