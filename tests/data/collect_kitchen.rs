//! The Kitchen demonstrator (plugins/envs/kitchen/src/collection.rs) through the real `kitchen-*` plugin: scripted
//! multi-task episodes, determinism, episode kinds per variant, partial and mixed sharing their
//! demonstrations, the D4RL-style orders, and the replay check.

use crate::support;

use augur::collect::replay::{self, VerifyOptions};
use augur::collect::{self, Amount, CollectOptions, Collection};
use augur::plugin_host::{EnvInstance, Registry};
use support::*;

fn run(id: &str, variant: Option<&str>, episodes: usize, seed: u64) -> (Collection, EnvInstance) {
    let reg = Registry::from_files(&[built_plugin("libaugur_env_kitchen.so")]).unwrap();
    let collect::Setup { mut env, mut demonstrator } = collect::setup(reg.env(id).unwrap(), variant, seed).unwrap();
    let col = collect::collect(
        &mut env,
        demonstrator.as_mut(),
        &CollectOptions { amount: Amount::Episodes(episodes), seed, ..Default::default() },
        &mut |_| {},
    )
    .unwrap();
    (col, env)
}

#[test]
fn complete_episodes_do_the_target_tasks_deterministically_and_replay_exactly() {
    let (col, mut env) = run("kitchen-complete-v0", None, 2, 3);
    let ds = &col.dataset;
    assert_eq!(ds.episodes.len(), 2);
    assert_eq!(ds.observation_dim, 60);
    assert_eq!(ds.action_dim, 9);
    // The scripted tasks complete: rewards count newly completed target tasks.
    let total: f64 = ds.rewards.iter().sum();
    assert!(total >= 4.0, "2 complete-set episodes completed only {total} target tasks");
    assert!(ds.episodes.iter().all(|e| e.len() <= 450));
    let report = replay::verify(ds, &mut env, &VerifyOptions::default(), &mut |_, _| {})
        .unwrap_or_else(|e| panic!("replay: {e}"));
    assert_eq!(report.episodes, 2);
    let (again, _) = run("kitchen-complete-v0", None, 2, 3);
    assert_eq!(again.dataset.observations, ds.observations);
    assert_eq!(again.dataset.actions, ds.actions);
}

/// Mixed's episodes never attempt its whole target set (the orders are checked in the plugin's
/// own tests), and an unknown variant is refused with the known ones named.
#[test]
fn mixed_episodes_are_never_of_the_target_kind() {
    let (col, _) = run("kitchen-mixed-v0", None, 2, 5);
    let kinds = col.dataset.info("episode_kind").expect("episode kinds");
    assert_eq!(col.kinds, ["target", "other"]);
    for e in &col.dataset.episodes {
        assert_eq!(kinds.row(e.start)[0], 1.0, "kind 'other'");
    }
    let reg = Registry::from_files(&[built_plugin("libaugur_env_kitchen.so")]).unwrap();
    let e = collect::setup(reg.env("kitchen-mixed-v0").unwrap(), Some("sideways"), 0).err().unwrap().to_string();
    assert!(e.contains("unknown variant 'sideways'") && e.contains("complete, partial, mixed"), "{e}");
}

/// Partial and mixed with one seed hold the same demonstrations (robot and object states,
/// actions, orders), each with its own env id's goal in obs[30:60]; an episode that partial's
/// env ends early (its targets done) leaves the later episodes identical.
#[test]
fn partial_and_mixed_share_their_demonstrations() {
    let (p, _) = run("kitchen-partial-v0", None, 3, 11);
    let (m, _) = run("kitchen-mixed-v0", None, 3, 11);
    let (pd, md) = (&p.dataset, &m.dataset);
    assert_eq!(pd.episodes.len(), 3);
    for (e, (pe, me)) in pd.episodes.iter().zip(&md.episodes).enumerate() {
        let n = pe.len().min(me.len());
        assert!(n > 100, "episode {e}: {n} steps");
        assert_eq!(pd.info("demo_tasks").unwrap().row(pe.start), md.info("demo_tasks").unwrap().row(me.start));
        for t in 0..n {
            let (rp, rm) = (pe.start + t, me.start + t);
            assert_eq!(pd.observation(rp)[..30], md.observation(rm)[..30], "episode {e}, step {t}: states differ");
            assert_eq!(pd.action(rp), md.action(rm), "episode {e}, step {t}: actions differ");
        }
        assert_ne!(pd.observation(pe.start)[30..], md.observation(me.start)[30..], "each file has its own goal");
        // D4RL's observation noise is on: the robot's observed joints move off the fixed reset.
        assert!(pd.observation(pe.start)[..9] != pd.observation(pd.episodes[(e + 1) % 3].start)[..9]);
    }
}

#[test]
fn the_shipped_kitchen_file_loads_and_its_first_episodes_replay() {
    use augur::data::{LoadOptions, load};
    let path = repo_root().join("datasets/kitchen-mixed-v0-small.hdf5");
    let mut ds = load(&path, &LoadOptions::for_env("kitchen-mixed-v0")).unwrap();
    assert_eq!((ds.episodes.len(), ds.len()), (50, 15676));
    assert_eq!(ds.metadata["env_id"], serde_json::json!("kitchen-mixed-v0"));
    // Replaying all 50 episodes takes ~35 s in debug; the first 3 show the file is consistent.
    let keep = ds.episodes[2].end;
    ds.episodes.truncate(3);
    ds.observations.truncate(keep * 60);
    ds.actions.truncate(keep * 9);
    ds.rewards.truncate(keep);
    ds.terminals.truncate(keep);
    ds.timeouts.truncate(keep);
    for a in ds.infos.values_mut() {
        let w = a.row_len();
        a.data.truncate(keep * w);
        a.shape[0] = keep;
    }
    let reg = Registry::from_files(&[built_plugin("libaugur_env_kitchen.so")]).unwrap();
    let factory = reg.env("kitchen-mixed-v0").unwrap();
    let mut env = EnvInstance::create(factory, &collect::offer_for(factory).env_config).unwrap();
    let report = replay::verify(&ds, &mut env, &VerifyOptions::default(), &mut |_, _| {})
        .unwrap_or_else(|e| panic!("replay: {e}"));
    assert_eq!(report.episodes, 3);
    assert_eq!(report.max_observation_error, 0.0);
}

/// Partial made the D4RL way, by relabelling mixed's file (`augur collect kitchen-partial-v0
/// --relabel-from`), is the file a partial collection writes, array for array: here with an
/// episode of partial's target order, which partial's env ends at its terminal. The result
/// replays in partial's env; a file of the wrong env is refused with both named.
#[test]
fn partial_relabelled_from_mixed_is_partial_collected() {
    let (p, _) = run("kitchen-partial-v0", None, 2, 3);
    let (m, _) = run("kitchen-mixed-v0", None, 2, 3);
    assert_eq!(p.by_kind()[0].episodes, 1, "seed 3 draws one episode of partial's target order");
    let reg = Registry::from_files(&[built_plugin("libaugur_env_kitchen.so")]).unwrap();
    let collect::Setup { mut env, mut demonstrator } =
        collect::setup(reg.env("kitchen-partial-v0").unwrap(), None, 0).unwrap();
    let spec = env.spec().clone();
    let r = collect::relabel::relabel(&m.dataset, &spec, demonstrator.as_mut(), &mut |_| {}).unwrap();
    let (pd, rd) = (&p.dataset, &r.dataset);
    assert_eq!(rd.episodes, pd.episodes);
    assert_eq!(rd.observations, pd.observations);
    assert_eq!(rd.actions, pd.actions);
    assert_eq!(rd.rewards, pd.rewards);
    assert_eq!(rd.terminals, pd.terminals);
    assert_eq!(rd.timeouts, pd.timeouts);
    assert_eq!(rd.infos, pd.infos);
    assert!(rd.terminals.contains(&1), "the target-order episode ends at partial's terminal");
    assert_eq!(r.by_kind(), p.by_kind());
    assert_eq!(rd.metadata["collection"]["relabelled_from"]["env_id"], "kitchen-mixed-v0");
    let report = replay::verify(rd, &mut env, &VerifyOptions::default(), &mut |_, _| {}).unwrap();
    assert_eq!((report.episodes, report.max_observation_error), (2, 0.0));

    let e = collect::relabel::relabel(pd, &spec, demonstrator.as_mut(), &mut |_| {}).unwrap_err().to_string();
    assert!(
        e.contains("holds kitchen-partial-v0 (partial)") && e.contains("`augur collect kitchen-mixed-v0` wrote"),
        "{e}"
    );
    let collect::Setup { env: menv, demonstrator: mut mixed } =
        collect::setup(reg.env("kitchen-mixed-v0").unwrap(), None, 0).unwrap();
    let e = collect::relabel::relabel(&m.dataset, menv.spec(), mixed.as_mut(), &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("relabels no other collection"), "{e}");
}
