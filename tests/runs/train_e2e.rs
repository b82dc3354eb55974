//! The whole chain through the real plugins: collect episodes in an env, sample PCDT batches
//! with the host's sampler, train both phases through the model ABI, write a checkpoint, load
//! it into a fresh instance and act identically, then evaluate.

use crate::support;

use augur::checkpoint::{self, CheckpointHeader};
use augur::data::mask::RandomRatio;
use augur::data::sampler::{Sampler, SamplerConfig};
use augur::data::{DatasetBuilder, SegmentOptions};
use augur::plugin_host::{EnvInstance, ModelInstance, Registry};
use augur::rollout::{ContextBuffer, EvalOptions, GoalProjection, evaluate};
use augur_plugin::Rng;
use serde_json::json;
use std::sync::Arc;
use support::*;

#[test]
fn collect_sample_train_checkpoint_reload_and_evaluate_pcdt() {
    let dir = tempfile::tempdir().unwrap();
    let c = compile_c_plugin(&[&c_example()], dir.path(), "libaugur_c_pointmass.so");
    let reg = Registry::from_files(&[c, built_plugin("libaugur_model_pcdt.so")]).unwrap();
    let env_factory = reg.env("c-pointmass-v0").unwrap();

    // 12 noisy goal-reaching episodes from a proportional controller.
    let mut env = EnvInstance::create(env_factory, &json!({})).unwrap();
    let mut builder = DatasetBuilder::new(4, 2);
    let mut rng = Rng::new(3);
    for ep in 0..12 {
        let (mut obs, _) = env.reset(ep, &json!(null)).unwrap();
        let goal = env.goal().unwrap();
        for _ in 0..30 {
            let a: Vec<f32> = (0..2)
                .map(|i| (3.0 * (goal[i] - obs[i]) - obs[2 + i] + 0.2 * rng.normal() as f32).clamp(-1.0, 1.0))
                .collect();
            let t = env.step(&a).unwrap();
            builder.push(&obs, &a, t.reward, t.terminated, false, &[]);
            obs = t.observation;
            if t.terminated || t.truncated {
                break;
            }
        }
        builder.end_episode();
    }
    let ds = Arc::new(builder.finish(&SegmentOptions::default()));
    assert_eq!(ds.episodes.len(), 12);

    let config = json!({
        "observation_dim": 4, "action_dim": 2, "goal_dim": 4, "k": 3, "L": 4, "hidden": 32,
        "encoder_layers": 1, "decoder_layers": 1, "ae_heads": 2, "policy_layers": 1, "ae_dropout": 0.0,
        "policy_dropout": 0.0, "ae_lr": 3e-3, "policy_lr": 3e-3, "seed": 1
    });
    let factory = reg.model("pcdt").unwrap();
    let mut model = ModelInstance::create(factory, &config).unwrap();
    let desc = model.description().clone();
    assert_eq!(desc.phases.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(), ["autoencoder", "policy"]);

    let loss = |m: &[(String, f64)]| m.iter().find(|(k, _)| k == "loss").unwrap().1;
    for (phase, steps) in [("autoencoder", 60), ("policy", 60)] {
        let cfg = SamplerConfig { batch_size: 32, seed: 9, ..Default::default() };
        let mut sampler = Sampler::for_model(ds.clone(), cfg, &desc, phase, Box::new(RandomRatio { ratio: 0.3 }))
            .unwrap()
            .prefetch(2);
        let first = loss(&model.train_step(phase, &sampler.next_batch().unwrap()).unwrap());
        let mut last = first;
        for _ in 0..steps {
            last = loss(&model.train_step(phase, &sampler.next_batch().unwrap()).unwrap());
        }
        assert!(last.is_finite() && last < first * 0.7, "{phase}: loss {first} -> {last}");
    }

    // Checkpoint: header + the plugin's safetensors stream, then a fresh instance from it.
    let header = CheckpointHeader {
        format: checkpoint::FORMAT.into(),
        plugin_id: "pcdt".into(),
        plugin_version: factory.version.clone(),
        config: desc.config.clone(),
        env_id: "c-pointmass-v0".into(),
        observation_dim: 4,
        action_dim: 2,
        goal_dim: 4,
        normalization: None,
        training_step: 122,
        phase: Some("policy".into()),
        dataset_hash: None,
        mask: None,
        goal_template: None,
        evaluation: None,
    };
    let path = dir.path().join("pcdt.augur");
    checkpoint::write(&path, &model.save().unwrap(), &header).unwrap();
    if let Some(copy) = std::env::var_os("AUGUR_CHECKPOINT_CROSSCHECK") {
        // For the manual check that Python's safetensors reads the file (tests/checkpoint_crosscheck.py).
        std::fs::copy(&path, copy).unwrap();
    }
    let (read_header, bytes) = checkpoint::read(&path).unwrap();
    assert_eq!(read_header, header);
    let mut restored = ModelInstance::create(factory, &read_header.config).unwrap();
    restored.load(&bytes).unwrap();

    let mut ctx = ContextBuffer::new(2, 3, 4, 2, 4);
    ctx.reset(0, &[0.1, 0.2, 0.0, 0.0], &[0.5, -0.5, 0.0, 0.0], 1.0);
    ctx.reset(1, &[-0.3, 0.4, 0.0, 0.0], &[0.0, 0.0, 0.0, 0.0], 1.0);
    ctx.record_step(0, &[0.3, -0.2], 0.0, &[0.12, 0.19, 0.1, -0.1]);
    let fields = ctx.fields(&desc.context).unwrap();
    let a = model.act(&fields, 2).unwrap();
    assert_eq!(restored.act(&fields, 2).unwrap(), a);
    let predicted = restored.predict(&fields).unwrap();
    let future = predicted.iter().find(|(n, _)| n == "future_states").expect("PCDT predicts future states");
    assert_eq!(future.1.shape, vec![2, 4, 4]);

    // A truncated checkpoint is refused by the host before the plugin sees it.
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    assert!(checkpoint::read(&path).unwrap_err().to_string().contains("truncated"));

    // Evaluation runs (goals: the env's 2-D goal written into a 4-D state template).
    let mut envs: Vec<EnvInstance> = (0..4).map(|_| EnvInstance::create(env_factory, &json!({})).unwrap()).collect();
    let opts = EvalOptions {
        episodes: 4,
        goal: GoalProjection::Template { template: vec![0.0; 4], indices: vec![0, 1] },
        ..Default::default()
    };
    let report = evaluate(&mut restored, &mut envs, &opts, |_, _| true).unwrap();
    assert_eq!(report.episodes.len(), 4);
    assert!(report.episodes.iter().all(|e| e.length >= 1 && e.length <= 100 && e.score.is_finite()));
}
