//! The collection framework and the Sawyer demonstrator, through the real `sawyer-reach-v0`
//! plugin: the paper's 110 + 10 protocol, determinism, `--steps`, variants, and the replay
//! consistency check (passing, and failing on tampered data with the episode and step named).

use crate::support;

use augur::collect::replay::{self, ReplayError, VerifyOptions};
use augur::collect::{self, Amount, CollectOptions, Collection};
use augur::data::{Dataset, LoadOptions, load};
use augur::plugin_host::{EnvInstance, Registry};
use serde_json::json;
use std::ops::Range;
use support::*;

/// The demonstrator's protocol as the test expects it (plugins/envs/sawyer/src/demonstrator.rs:
/// its landmarks and episode kinds); the env's boxes come from its spec ([`boxes`]).
mod sawyer {
    pub const ENV_ID: &str = "sawyer-reach-v0";
    pub const PLAY: usize = 0;
    pub const COMPLETED: usize = 1;
    pub const LANDMARKS: [[f64; 3]; 10] = [
        [-0.15, 0.50, 0.08],
        [0.15, 0.50, 0.08],
        [-0.15, 0.55, 0.28],
        [0.15, 0.55, 0.28],
        [-0.15, 0.72, 0.15],
        [0.15, 0.72, 0.15],
        [0.00, 0.72, 0.30],
        [0.00, 0.70, 0.06],
        [-0.14, 0.86, 0.10],
        [0.14, 0.86, 0.24],
    ];
}

/// The env spec's workspace box and evaluation goal region: (workspace low, high, goal low, high).
fn boxes() -> [[f64; 3]; 4] {
    let x = sawyer_env().spec().extra.clone();
    let v = |a: &serde_json::Value| -> [f64; 3] {
        let n: Vec<f64> = a.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        [n[0], n[1], n[2]]
    };
    [v(&x["workspace"]["low"]), v(&x["workspace"]["high"]), v(&x["goal_region"]["low"]), v(&x["goal_region"]["high"])]
}

fn registry() -> Registry {
    Registry::from_files(&[built_plugin("libaugur_env_sawyer.so")]).unwrap()
}

fn sawyer_env() -> EnvInstance {
    EnvInstance::create(registry().env(sawyer::ENV_ID).unwrap(), &json!({})).unwrap()
}

fn run(env: &mut EnvInstance, variant: Option<&str>, amount: Amount, seed: u64, obs_noise: Option<f64>) -> Collection {
    let reg = registry();
    let factory = reg.env(sawyer::ENV_ID).unwrap();
    let variant = collect::offer_for(factory).resolve(variant).unwrap();
    let mut c = augur::plugin_host::DemonstratorInstance::create(factory, &variant, seed, env.spec()).unwrap();
    let mut calls = 0;
    let col =
        collect::collect(env, &mut c, &CollectOptions { amount, seed, obs_noise, ..Default::default() }, &mut |p| {
            calls += 1;
            assert_eq!(p.episodes, calls);
        })
        .unwrap();
    assert_eq!(calls, col.episodes.len(), "one progress call per episode");
    col
}

fn info_at(ds: &Dataset, key: &str, row: usize) -> Vec<f32> {
    ds.info(key).unwrap_or_else(|| panic!("no infos/{key}")).row(row).to_vec()
}

fn in_box(p: &[f32], lo: [f64; 3], hi: [f64; 3]) -> bool {
    (0..3).all(|k| p[k] as f64 >= lo[k] - 1e-6 && p[k] as f64 <= hi[k] + 1e-6)
}

fn dist(a: &[f32], b: &[f64]) -> f64 {
    (0..3).map(|k| (a[k] as f64 - b[k]).powi(2)).sum::<f64>().sqrt()
}

fn verify(ds: &Dataset) -> Result<replay::ReplayReport, ReplayError> {
    let mut env = sawyer_env();
    replay::verify(ds, &mut env, &VerifyOptions::default(), &mut |_, _| {})
}

/// The paper's dataset: 120 episodes of 20 steps, 110 play then 10 completed, which reach their
/// goals, with the starts and goals where the protocol puts them; and it replays exactly.
#[test]
fn full_protocol_collects_110_play_and_10_completed_trajectories() {
    let mut env = sawyer_env();
    let col = run(&mut env, None, Amount::Default, 0, None);
    let ds = &col.dataset;
    let [workspace_low, workspace_high, goal_low, goal_high] = boxes();
    assert_eq!(col.variant, "paper");
    assert_eq!(ds.len(), 2400);
    assert_eq!(ds.episodes.len(), 120);
    assert!(ds.episodes.iter().all(|e| e.len() == 20));
    assert_eq!(col.episodes.len(), 120);
    for (i, e) in ds.episodes.iter().enumerate() {
        let kind = info_at(ds, "episode_kind", e.start)[0];
        assert_eq!(kind, if i < 110 { 0.0 } else { 1.0 }, "episode {i}");
        assert_eq!(col.episodes[i].kind as f32, kind);
        assert!(e.clone().all(|r| ds.info("episode").unwrap().data[r] == i as f32));
        // Only the last row of each episode is a timeout; nothing terminates.
        assert!(e.clone().all(|r| ds.timeouts[r] == (r + 1 == e.end) as u8 && ds.terminals[r] == 0));
        let goal = info_at(ds, "goal", e.start);
        assert_eq!(info_at(ds, "reset_goal", e.start), goal, "the goal option is the env's goal");
        assert_eq!(info_at(ds, "reset_goal_given", e.start), vec![1.0]);
        let start_given = info_at(ds, "reset_start_given", e.start)[0];
        if i < 110 {
            // Play: start and goal are noisy landmarks, different ones, inside the workspace.
            assert_eq!(start_given, 1.0);
            let start = info_at(ds, "reset_start", e.start);
            assert!(in_box(&start, workspace_low, workspace_high) && in_box(&goal, workspace_low, workspace_high));
            let near = |p: &[f32]| {
                (0..sawyer::LANDMARKS.len())
                    .min_by(|&a, &b| dist(p, &sawyer::LANDMARKS[a]).total_cmp(&dist(p, &sawyer::LANDMARKS[b])))
                    .unwrap()
            };
            let (s, g) = (near(&start), near(&goal));
            assert!(
                dist(&start, &sawyer::LANDMARKS[s]) < 0.1 && dist(&goal, &sawyer::LANDMARKS[g]) < 0.1,
                "episode {i}: {start:?} → {goal:?}"
            );
            assert_ne!(s, g, "episode {i}: start and goal landmarks differ");
            // The reset put the end effector at the requested start (within the env's settling error).
            assert!(
                dist(ds.observation(e.start), &start.iter().map(|&v| v as f64).collect::<Vec<_>>()) < 0.006,
                "episode {i}"
            );
        } else {
            // Completed: from the robot's initial position (no start option) to the evaluation region.
            assert_eq!(start_given, 0.0);
            assert!(in_box(&goal, goal_low, goal_high), "episode {i}: goal {goal:?}");
            assert_eq!(
                ds.observation(e.start),
                ds.observation(ds.episodes[110].start),
                "every completed episode starts at the same initial state"
            );
        }
        assert_eq!(&ds.observation(e.start)[3..], &[0.0; 3], "at rest after the reset");
    }
    // Starts and goals vary (the noise), and play goals avoid the initial position.
    let goals: std::collections::BTreeSet<Vec<u32>> =
        ds.episodes.iter().map(|e| info_at(ds, "goal", e.start).iter().map(|v| v.to_bits()).collect()).collect();
    assert_eq!(goals.len(), 120);

    let by_kind = col.by_kind();
    let (play, completed) = (&by_kind[0], &by_kind[1]);
    eprintln!(
        "sawyer paper dataset: play {}/{} ({:.1}%), completed {}/{} ({:.1}%) reached their goals",
        play.successes,
        play.episodes,
        100.0 * play.success_rate(),
        completed.successes,
        completed.episodes,
        100.0 * completed.success_rate()
    );
    assert_eq!(
        (play.kind.as_str(), play.episodes, completed.kind.as_str(), completed.episodes),
        ("play", 110, "completed", 10)
    );
    assert!(completed.successes >= 9, "completed success {}/10", completed.successes);
    assert!(play.successes >= 100, "play success {}/110", play.successes);
    // Success is what the rewards say.
    for (i, e) in ds.episodes.iter().enumerate() {
        assert_eq!(col.episodes[i].success, ds.rewards[e.clone()].iter().any(|&r| r > 0.0));
        assert_eq!(col.episodes[i].length, 20);
    }

    let report = verify(ds).unwrap();
    assert_eq!((report.episodes, report.transitions), (120, 2400));
    // This is the README's command for the shipped file (seed 0, default protocol): same bytes.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sawyer-reach-v0.hdf5");
    collect::write(&path, &col).unwrap();
    let shipped = repo_root().join("datasets/sawyer-reach-v0.hdf5");
    assert!(
        std::fs::read(&path).unwrap() == std::fs::read(&shipped).unwrap(),
        "regenerating {} gives different bytes: the env changed? regenerate it with the command in datasets/README.md",
        shipped.display()
    );
    assert!(report.checked_next_observations);
    assert!(report.max_observation_error <= 1e-5, "{report:?}");
}

#[test]
fn same_seed_same_file_and_another_seed_differs() {
    let dir = tempfile::tempdir().unwrap();
    let mut env = sawyer_env();
    let mut files = Vec::new();
    for (i, seed) in [5u64, 5, 6].into_iter().enumerate() {
        let col = run(&mut env, None, Amount::Episodes(12), seed, None);
        let path = dir.path().join(format!("{i}.hdf5"));
        collect::write(&path, &col).unwrap();
        files.push((col, std::fs::read(&path).unwrap()));
    }
    let (a, b, c) = (&files[0], &files[1], &files[2]);
    assert_eq!(a.0.dataset.observations, b.0.dataset.observations);
    assert_eq!(a.0.dataset.actions, b.0.dataset.actions);
    assert_eq!(a.0.dataset.infos, b.0.dataset.infos);
    assert_eq!(a.1, b.1, "same seed: byte-identical files");
    assert_ne!(a.0.dataset.actions, c.0.dataset.actions);
    assert_ne!(a.0.dataset.info("goal"), c.0.dataset.info("goal"));
    // 12 episodes in the paper's ratio: round(12 / 12) = 1 completed, last.
    let kinds: Vec<usize> = a.0.episodes.iter().map(|e| e.kind).collect();
    assert_eq!(kinds, [vec![0; 11], vec![1]].concat());
}

#[test]
fn steps_cut_the_last_episode_and_variants_pick_the_kind() {
    let mut env = sawyer_env();
    let col = run(&mut env, None, Amount::Steps(50), 1, None);
    let ds = &col.dataset;
    assert_eq!(ds.len(), 50);
    let want: Vec<Range<usize>> = vec![0..20, 20..40, 40..50];
    assert_eq!(ds.episodes, want);
    assert_eq!(
        ds.timeouts.iter().enumerate().filter(|(_, t)| **t != 0).map(|(i, _)| i).collect::<Vec<_>>(),
        vec![19, 39, 49]
    );
    // ceil(50 / 20) = 3 planned episodes: round(3/12) = 0 completed.
    assert!(col.episodes.iter().all(|e| e.kind == sawyer::PLAY));
    verify(ds).unwrap();

    let play = run(&mut env, Some("play"), Amount::Episodes(3), 1, None);
    assert!(play.episodes.iter().all(|e| e.kind == sawyer::PLAY));
    let done = run(&mut env, Some("completed"), Amount::Episodes(3), 1, None);
    assert!(done.episodes.iter().all(|e| e.kind == sawyer::COMPLETED && e.success));
    assert!(done.dataset.info("reset_start_given").unwrap().data.iter().all(|&g| g == 0.0));
    // The same seed gives the same first play episode whatever the variant's mix.
    assert_eq!(play.dataset.observations[..120], col.dataset.observations[..120]);
}

#[test]
fn written_files_reload_and_replay_and_tampering_is_caught_at_its_episode_and_step() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sawyer.hdf5");
    let mut env = sawyer_env();
    let col = run(&mut env, None, Amount::Episodes(6), 3, None);
    collect::write(&path, &col).unwrap();
    let ds = load(&path, &LoadOptions::for_env(sawyer::ENV_ID)).unwrap();
    assert_eq!(ds.observations, col.dataset.observations);
    assert_eq!(ds.actions, col.dataset.actions);
    assert_eq!(ds.rewards, col.dataset.rewards);
    assert_eq!(ds.episodes, col.dataset.episodes);
    assert_eq!(ds.infos, col.dataset.infos);
    let ok = verify(&ds).unwrap();
    assert_eq!((ok.episodes, ok.transitions), (6, 120));
    assert!(ok.max_observation_error <= 1e-5);

    // An observation nudged by 1e-3 at episode 3, step 5 (row 65).
    let mut bad = ds.clone();
    bad.observations[65 * 6 + 1] += 1e-3;
    match verify(&bad).unwrap_err() {
        ReplayError::Mismatch { episode, step, row, what, .. } => {
            assert_eq!((episode, step, row, what.as_str()), (3, 5, 65, "observation[1]"))
        }
        e => panic!("{e}"),
    }
    let msg = verify(&bad).unwrap_err().to_string();
    assert!(msg.starts_with("episode 3, step 5, row 65: observation[1]") && msg.contains("tolerance 1e-5"), "{msg}");

    // A changed action shows up in the next observation.
    let mut bad = ds.clone();
    bad.actions[(40 + 7) * 3] = -bad.actions[(40 + 7) * 3] - 0.5;
    let msg = verify(&bad).unwrap_err().to_string();
    assert!(msg.starts_with("episode 2, step 8, row 47: next_observation["), "{msg}");

    // A changed reset start is caught at the reset observation.
    let mut bad = ds.clone();
    let start = bad.infos.get_mut("reset_start").unwrap();
    let delta = if start.data[20 * 3] > 0.0 { -0.02 } else { 0.02 };
    for r in 20..40 {
        start.data[r * 3] += delta;
    }
    let msg = verify(&bad).unwrap_err().to_string();
    assert!(msg.starts_with("episode 1, step 0 (reset), row 20: observation[0]"), "{msg}");

    // A reward flipped.
    let mut bad = ds.clone();
    bad.rewards[99] = 1.0 - bad.rewards[99];
    let msg = verify(&bad).unwrap_err().to_string();
    assert!(msg.starts_with("episode 4, step 20, row 99: reward"), "{msg}");

    // A file without the bookkeeping cannot be replayed, and says why.
    let mut bare = ds.clone();
    bare.infos.remove("episode_seed");
    assert!(verify(&bare).unwrap_err().to_string().contains("no 'infos/episode_seed'"));
}

#[test]
fn observation_noise_is_recorded_and_refused_by_the_replay_check() {
    let mut env = sawyer_env();
    let clean = run(&mut env, Some("play"), Amount::Episodes(2), 9, Some(0.0));
    let noisy = run(&mut env, Some("play"), Amount::Episodes(2), 9, Some(0.01));
    assert!(noisy.dataset.info("obs_noise").unwrap().data.iter().all(|&s| s == 0.01));
    let diff: Vec<f32> =
        noisy.dataset.observations.iter().zip(&clean.dataset.observations).map(|(a, b)| a - b).collect();
    // The reset observations (rows 0 and 20) are the same env observation plus noise; later
    // ones differ more, since the policy acted on the noisy observations.
    let first: Vec<f32> = [&diff[..6], &diff[120..126]].concat();
    let sd = (first.iter().map(|d| (d * d) as f64).sum::<f64>() / 12.0).sqrt();
    assert!(sd > 0.004 && sd < 0.02, "reset observations differ by noise of σ ≈ 0.01: {sd}");
    // Same goals and starts: the noise has its own random stream.
    assert_eq!(noisy.dataset.info("goal"), clean.dataset.info("goal"));
    // The recorded next observation of a step is the observation of the next row.
    let next = noisy.dataset.info("next_observations").unwrap();
    assert_eq!(next.row(0), noisy.dataset.observation(1));
    let msg = verify(&noisy.dataset).unwrap_err().to_string();
    assert!(msg.contains("observation noise (σ = 0.01)") && msg.contains("--no-obs-noise"), "{msg}");
}

/// The shipped env plugins offer their demonstrators through the ABI (1.1); a variant is
/// resolved against the offer, which names the known ones.
#[test]
fn env_plugins_offer_their_demonstrators() {
    let reg = Registry::from_files(&[
        built_plugin("libaugur_env_sawyer.so"),
        built_plugin("libaugur_env_antmaze.so"),
        built_plugin("libaugur_env_kitchen.so"),
    ])
    .unwrap();
    let offer = collect::offer_for(reg.env("sawyer-reach-v0").unwrap());
    assert_eq!(offer.resolve(None).unwrap(), "paper");
    assert_eq!(
        offer.resolve(Some("diverse")).unwrap_err(),
        "unknown variant 'diverse' (known: paper, play, completed)"
    );
    for id in ["antmaze-large-play-v2", "kitchen-mixed-v0", "sawyer-reach-v0"] {
        let f = reg.env(id).unwrap();
        assert!(!collect::uses_generic(f), "{id} offers its own demonstrator");
        assert!(f.demonstrator.as_ref().is_some_and(|d| !d.description.is_empty()));
    }
    assert_eq!(collect::episode_seed(0, 0), collect::episode_seed(0, 0));
    assert!((0..1000).all(|i| collect::episode_seed(42, i) < collect::EPISODE_SEED_LIMIT));
    assert_ne!(collect::episode_seed(0, 1), collect::episode_seed(1, 1));
}
