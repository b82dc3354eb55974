//! Env and model instances through the ABI: the C example, the MuJoCo env, and the fixtures
//! that misbehave on purpose.

use crate::support;

use augur::plugin_host::{EnvInstance, ModelInstance, Registry, load_plugin};
use augur_plugin::Tensor;
use serde_json::json;
use support::*;

#[test]
fn a_panicking_step_is_an_error_the_instance_is_retired_and_the_host_goes_on() {
    let plugin = load_plugin(&built_plugin("libfixture_plugins.so")).unwrap();
    let factory = plugin.envs.iter().find(|f| f.id == "fixture-panic-on-step").unwrap();
    let mut env = EnvInstance::create(factory, &json!({})).unwrap();
    env.reset(0, &json!(null)).unwrap();
    let err = env.step(&[0.0]).unwrap_err();
    assert!(err.is_panic(), "{err:?}");
    assert!(err.message.contains("deliberate panic in step"), "{err}");
    assert!(env.is_unusable());
    let again = env.reset(0, &json!(null)).unwrap_err();
    assert!(again.message.contains("unusable"), "{again}");
    // The host is fine and so is a fresh instance.
    let mut fresh = EnvInstance::create(factory, &json!({})).unwrap();
    assert_eq!(fresh.reset(1, &json!(null)).unwrap().0, vec![0.0, 0.0]);
}

#[test]
fn a_wrong_sized_action_is_an_error_not_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let lib = compile_c_plugin(&[&c_example()], dir.path(), "libaugur_c_pointmass.so");
    let reg = Registry::from_files(&[lib, built_plugin("libaugur_env_mujoco_pointmass.so")]).unwrap();
    for id in ["c-pointmass-v0", "mujoco-pointmass-v0"] {
        let mut env = EnvInstance::create(reg.env(id).unwrap(), &json!({})).unwrap();
        env.reset(0, &json!(null)).unwrap();
        let err = env.step(&[0.0, 0.0, 0.0]).unwrap_err();
        assert!(!err.is_panic() && err.message.contains("3 values"), "{id}: {err}");
        assert!(env.step(&[0.0, 0.0]).is_ok(), "{id}: the instance stays usable");
    }
}

#[test]
fn the_mujoco_env_runs_through_the_abi() {
    let reg = Registry::from_files(&[built_plugin("libaugur_env_mujoco_pointmass.so")]).unwrap();
    let mut env = EnvInstance::create(reg.env("mujoco-pointmass-v0").unwrap(), &json!({})).unwrap();
    assert_eq!(env.spec().observation.dim, 4);
    let (start, _) = env.reset(3, &json!({"start": [-0.5, 0.0], "goal": [0.7, 0.0]})).unwrap();
    assert!((start[0] + 0.5).abs() < 1e-3, "{start:?}");
    let mut last = start.clone();
    let mut reached = false;
    for _ in 0..200 {
        let t = env.step(&[1.0, 0.0]).unwrap();
        last = t.observation;
        if t.terminated {
            assert_eq!(t.reward, 1.0);
            reached = true;
            break;
        }
    }
    assert!(reached, "pushing +x from x=-0.5 should reach the goal at x=0.7; ended at {last:?}");
    let picture = env.render_text(30, 10, &[]).unwrap();
    assert!(picture.contains('@'), "{picture}");
}

#[test]
fn the_model_abi_trains_acts_predicts_and_round_trips_checkpoints() {
    let reg = Registry::from_files(&[built_plugin("libfixture_plugins.so")]).unwrap();
    let factory = reg.model("fixture-linear").unwrap();
    let config = json!({"observation_dim": 3, "goal_dim": 1, "action_dim": 2, "lr": 0.1});
    let mut model = ModelInstance::create(factory, &config).unwrap();
    assert_eq!(model.description().phases[0].name, "policy");

    // Target policy: a = (s0 + g, -s1).
    let mut rng = augur_plugin::Rng::new(9);
    let n = 64;
    let s: Vec<f32> = (0..n * 3).map(|_| rng.normal() as f32).collect();
    let g: Vec<f32> = (0..n).map(|_| rng.normal() as f32).collect();
    let a: Vec<f32> = (0..n).flat_map(|i| [s[i * 3] + g[i], -s[i * 3 + 1]]).collect();
    let batch = vec![
        ("states".to_string(), Tensor::f32(vec![n as i64, 1, 3], s.clone())),
        ("goals".to_string(), Tensor::f32(vec![n as i64, 1], g.clone())),
        ("actions".to_string(), Tensor::f32(vec![n as i64, 1, 2], a)),
    ];
    let loss = |m: &[(String, f64)]| m.iter().find(|(k, _)| k == "loss").unwrap().1;
    let first = loss(&model.train_step("policy", &batch).unwrap());
    let mut last = first;
    for _ in 0..300 {
        last = loss(&model.train_step("policy", &batch).unwrap());
    }
    assert!(last < first * 0.01, "loss {first} -> {last}");

    let ctx = batch[..2].to_vec();
    let acts = model.act(&ctx, n).unwrap();
    let predicted = model.predict(&ctx).unwrap();
    assert_eq!(predicted[0].1.as_f32().unwrap(), acts.as_slice());

    let bytes = model.save().unwrap();
    let mut restored = ModelInstance::create(factory, &config).unwrap();
    assert_ne!(restored.act(&ctx, n).unwrap(), acts);
    restored.load(&bytes).unwrap();
    assert_eq!(restored.act(&ctx, n).unwrap(), acts);

    let err = restored.load(&bytes[..5]).unwrap_err();
    assert!(!err.is_panic(), "{err}");
    let err = model.train_step("autoencoder", &batch).unwrap_err();
    assert!(err.message.contains("unknown phase 'autoencoder'"), "{err}");
}
