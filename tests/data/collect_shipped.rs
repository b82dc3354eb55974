//! The shipped `datasets/sawyer-reach-v0.hdf5`: it loads with the reader, has the paper's 120
//! trajectories of 20 steps (110 play, then 10 completed), and passes the replay check.

use crate::support;

use augur::collect::replay::{self, VerifyOptions};
use augur::data::stats::DatasetStats;
use augur::data::{LoadOptions, load};
use augur::plugin_host::{EnvInstance, Registry};
use serde_json::json;
use support::*;

#[test]
fn shipped_sawyer_dataset_loads_has_120_episodes_of_20_steps_and_replays() {
    let path = repo_root().join("datasets/sawyer-reach-v0.hdf5");
    let ds = load(&path, &LoadOptions::for_env("sawyer-reach-v0")).unwrap();
    assert_eq!((ds.observation_dim, ds.action_dim), (6, 3));
    assert_eq!(ds.len(), 2400);
    assert_eq!(ds.episodes.len(), 120);
    assert!(ds.episodes.iter().all(|e| e.len() == 20));
    let kinds: Vec<f32> = ds.episodes.iter().map(|e| ds.info("episode_kind").unwrap().data[e.start]).collect();
    assert_eq!(kinds.iter().filter(|&&k| k == 0.0).count(), 110);
    assert_eq!(kinds.iter().filter(|&&k| k == 1.0).count(), 10);
    assert!(kinds[110..].iter().all(|&k| k == 1.0));
    assert_collected_keys(&ds, &["infos/reset_start"]);
    assert_eq!(ds.stored_dtypes["terminals"], "bool");
    let stats = DatasetStats::compute(&ds);
    assert!(stats.success_rate >= 0.9, "{}", stats.success_rate);

    let reg = Registry::from_files(&[built_plugin("libaugur_env_sawyer.so")]).unwrap();
    let mut env = EnvInstance::create(reg.env("sawyer-reach-v0").unwrap(), &json!({})).unwrap();
    ds.check_env(env.spec()).unwrap();
    let report = replay::verify(&ds, &mut env, &VerifyOptions::default(), &mut |_, _| {}).unwrap();
    assert_eq!((report.episodes, report.transitions), (120, 2400));
    assert!(report.max_observation_error <= 1e-5, "{report:?}");
}
