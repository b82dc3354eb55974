//! Minari layout: folders written by the test (Box and Dict observations, enum-bool
//! terminations/truncations, float64 rewards, infos with T+1 rows) read back exactly.

use augur::data::minari::{self, EpisodeData};
use augur::data::{Format, LoadOptions, load};
use serde_json::json;

fn box_episode(t: usize, base: f32) -> EpisodeData {
    let obs: Vec<f32> = (0..=t).flat_map(|i| [base + i as f32, -(base + i as f32)]).collect();
    EpisodeData {
        observations: vec![(String::new(), 2, obs)],
        action_dim: 1,
        actions: (0..t).map(|i| base + 0.5 + i as f32).collect(),
        rewards: (0..t).map(|i| 0.1 * (i as f64 + base as f64)).collect(),
        terminations: (0..t).map(|i| i + 1 == t && base > 50.0).collect(),
        truncations: (0..t).map(|i| i + 1 == t && base <= 50.0).collect(),
        infos: vec![("success".into(), 1, (0..=t).map(|i| (i + 1 == t) as u8 as f32).collect())],
    }
}

#[test]
fn minari_box_observations_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("pointmaze-v0");
    let eps = vec![box_episode(3, 0.0), box_episode(5, 100.0)];
    let meta = json!({"dataset_id": "test/pointmaze-v0", "total_episodes": 2, "total_steps": 8});
    minari::write(&root, &eps, &meta).unwrap();
    for path in [root.clone(), root.join("data/main_data.hdf5")] {
        let ds = load(&path, &LoadOptions::default()).unwrap();
        assert_eq!(ds.format, Format::Minari);
        assert_eq!(ds.metadata["dataset_id"], "test/pointmaze-v0");
        assert_eq!(ds.len(), 8);
        assert_eq!(ds.episodes, vec![0..3, 3..8]);
        assert_eq!((ds.observation_dim, ds.action_dim), (2, 1));
        // The first T of T+1 observations per episode.
        assert_eq!(&ds.observations[..6], &[0.0, -0.0, 1.0, -1.0, 2.0, -2.0]);
        assert_eq!(ds.observation(3), &[100.0, -100.0]);
        assert_eq!(ds.observation(7), &[104.0, -104.0]);
        assert_eq!(ds.actions, vec![0.5, 1.5, 2.5, 100.5, 101.5, 102.5, 103.5, 104.5]);
        let want: Vec<f64> = eps.iter().flat_map(|e| e.rewards.clone()).collect();
        assert_eq!(ds.rewards, want, "float64 rewards exact");
        assert_eq!(ds.terminals, vec![0, 0, 0, 0, 0, 0, 0, 1]);
        assert_eq!(ds.timeouts, vec![0, 0, 1, 0, 0, 0, 0, 0]);
        assert_eq!(ds.infos["success"].data, vec![0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        assert_eq!(ds.stored_dtypes["terminations"], "bool");
        assert_eq!(ds.stored_dtypes["rewards"], "f64");
    }
}

#[test]
fn minari_dict_observations_flatten_like_d4rl_antmaze() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("antmaze");
    let t = 4;
    let mut eps = Vec::new();
    // Written 10 episodes so the numeric order (episode_2 before episode_10) matters.
    for e in 0..11 {
        let obs: Vec<f32> = (0..=t).flat_map(|i| [1000.0 * e as f32 + i as f32; 3]).collect(); // 3-D "observation"
        let ag: Vec<f32> = (0..=t).flat_map(|i| [e as f32, i as f32]).collect();
        let dg: Vec<f32> = (0..=t).flat_map(|_| [9.0, e as f32]).collect();
        eps.push(EpisodeData {
            observations: vec![
                ("observation".into(), 3, obs),
                ("achieved_goal".into(), 2, ag),
                ("desired_goal".into(), 2, dg),
            ],
            action_dim: 2,
            actions: vec![e as f32; t * 2],
            rewards: vec![0.0; t],
            terminations: vec![false; t],
            truncations: (0..t).map(|i| i + 1 == t).collect(),
            infos: vec![],
        });
    }
    minari::write(&root, &eps, &json!({})).unwrap();
    let ds = load(&root, &LoadOptions::default()).unwrap();
    assert_eq!(ds.observation_dim, 5);
    assert_eq!(ds.episodes.len(), 11);
    // achieved_goal ‖ observation, episodes in numeric order.
    assert_eq!(ds.observation(0), &[0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(ds.observation(1), &[0.0, 1.0, 1.0, 1.0, 1.0]);
    let e10 = ds.episodes[10].start;
    assert_eq!(ds.observation(e10 + 2), &[10.0, 2.0, 10002.0, 10002.0, 10002.0]);
    assert_eq!(ds.action(e10), &[10.0, 10.0]);
    assert_eq!(ds.infos["goal"].row(e10), &[9.0, 10.0]);
    assert_eq!(ds.infos["goal"].shape, vec![44, 2]);
}

/// A Minari AntMaze folder as Gymnasium-Robotics records it: D4RL's dims (29 / 8), another frame.
fn gymnasium_robotics_antmaze(dir: &std::path::Path) -> std::path::PathBuf {
    let root = dir.join("umaze-v1");
    let t = 4;
    let ep = EpisodeData {
        observations: vec![(String::new(), 29, vec![0.25; (t + 1) * 29])],
        action_dim: 8,
        actions: vec![0.0; t * 8],
        rewards: vec![0.0; t],
        terminations: vec![false; t],
        truncations: (0..t).map(|i| i + 1 == t).collect(),
        infos: vec![],
    };
    let spec = json!({"id": "AntMaze_UMaze-v4", "entry_point": "gymnasium_robotics.envs.maze.ant_maze_v4:AntMazeEnv"});
    let meta = json!({"dataset_id": "D4RL/antmaze/umaze-v1", "env_spec": spec.to_string(), "total_steps": t});
    minari::write(&root, &[ep], &meta).unwrap();
    root
}

#[test]
fn minari_antmaze_is_refused_for_a_d4rl_antmaze_env_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let root = gymnasium_robotics_antmaze(dir.path());
    let ds = load(&root, &LoadOptions::default()).unwrap();
    let err = ds.check_meaning("antmaze-umaze-v2").unwrap_err().to_string();
    assert!(err.contains("Minari / Gymnasium-Robotics AntMaze data (AntMaze_UMaze-v4)"), "{err}");
    assert!(err.contains("y flipped") && err.contains("150·a"), "{err}");
    // The same data is not refused for an env it does not contradict.
    ds.check_meaning("my-gr-antmaze").unwrap();
    // Through the CLI, where --env pairs them.
    let out = crate::support::augur()
        .args(["dataset", "info"])
        .arg(&root)
        .args(["--env", "antmaze-umaze-v2"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("Gymnasium-Robotics AntMaze data"), "{stderr}");
}

#[test]
fn a_file_recorded_in_another_env_is_refused_for_that_env() {
    let file = crate::support::repo_root().join("datasets/sawyer-reach-v0.hdf5");
    let ds = load(&file, &LoadOptions::default()).unwrap();
    assert_eq!(ds.recorded_env_id(), Some("sawyer-reach-v0"));
    ds.check_meaning("sawyer-reach-v0").unwrap();
    let err = ds.check_meaning("mujoco-pointmass-v0").unwrap_err().to_string();
    assert!(err.contains("recorded in env 'sawyer-reach-v0'") && err.contains("not 'mujoco-pointmass-v0'"), "{err}");
}
