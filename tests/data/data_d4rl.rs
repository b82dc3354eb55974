//! D4RL layout: the writer's files read back exactly; enum booleans, float64 rewards, float
//! terminals, [N, 1] rewards, nested infos; segmentation on crafted jumps.

use augur::data::d4rl::{self, RewardDtype, WriteOptions};
use augur::data::{DatasetBuilder, LoadOptions, SegmentOptions, load, segment};
use hdf5_pure::{EnumTypeBuilder, FileBuilder, make_i8_type};

fn sample_dataset(n: usize) -> augur::data::Dataset {
    let mut b = DatasetBuilder::new(3, 2);
    for i in 0..n {
        let x = i as f32;
        let obs = [x * 0.25, -x, 1.0 / (x + 1.0)];
        let act = [x.sin(), (x * 0.5).cos()];
        // Rewards that f32 cannot hold exactly, to prove f64 round-trips.
        let reward = 0.1 * i as f64 + 1e-12;
        let goal = [x + 0.5, x - 0.5];
        b.push(&obs, &act, reward, i % 4 == 1, i % 5 == 4, &[("goal", &goal), ("qpos", &obs)]);
    }
    b.finish(&SegmentOptions::default())
}

#[test]
fn d4rl_round_trip_gzip_enum_bools_f64_rewards() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rt.hdf5");
    let ds = sample_dataset(23);
    let opts =
        WriteOptions { gzip: Some(4), chunk_rows: 7, rewards: RewardDtype::F64, bool_terminals: true, timeouts: true };
    d4rl::write(&path, &ds, &opts).unwrap();
    let back = load(&path, &LoadOptions::default()).unwrap();
    assert_eq!(back.observation_dim, 3);
    assert_eq!(back.action_dim, 2);
    assert_eq!(back.observations, ds.observations);
    assert_eq!(back.actions, ds.actions);
    assert_eq!(back.rewards, ds.rewards, "f64 rewards must be exact");
    assert_eq!(back.terminals, ds.terminals);
    assert_eq!(back.timeouts, ds.timeouts);
    assert_eq!(back.infos["goal"], ds.infos["goal"]);
    assert_eq!(back.infos["qpos"].shape, vec![23, 3]);
    assert_eq!(back.episodes, ds.episodes);
    assert_eq!(back.stored_dtypes["rewards"], "f64");
    assert_eq!(back.stored_dtypes["terminals"], "bool");
    assert_eq!(back.stored_dtypes["timeouts"], "bool");
    let keys: Vec<&str> = back.keys.iter().map(|k| k.key.as_str()).collect();
    for k in ["observations", "actions", "rewards", "terminals", "timeouts", "infos/goal", "infos/qpos"] {
        assert!(keys.contains(&k), "{k} in {keys:?}");
    }
    let obs_key = back.keys.iter().find(|k| k.key == "observations").unwrap();
    assert_eq!(obs_key.shape, vec![23, 3]);
    assert_eq!(obs_key.chunks, Some(vec![7, 3]));
}

#[test]
fn d4rl_kitchen_layout_float_terminals_no_timeouts() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("kitchen.hdf5");
    let ds = sample_dataset(10);
    let opts = WriteOptions {
        gzip: None,
        rewards: RewardDtype::F32,
        bool_terminals: false,
        timeouts: false,
        ..WriteOptions::default()
    };
    d4rl::write(&path, &ds, &opts).unwrap();
    let back = load(&path, &LoadOptions::default()).unwrap();
    assert_eq!(back.stored_dtypes["terminals"], "f32");
    assert_eq!(back.stored_dtypes["timeouts"], "absent");
    assert_eq!(back.terminals, ds.terminals);
    assert!(back.timeouts.iter().all(|&t| t == 0));
    let want: Vec<f64> = ds.rewards.iter().map(|&r| r as f32 as f64).collect();
    assert_eq!(back.rewards, want);
    // Terminals at rows 1, 5, 9 split the episodes.
    assert_eq!(back.episodes, vec![0..2, 2..6, 6..10]);
}

#[test]
fn d4rl_reads_hand_made_dtypes() {
    // rewards [N, 1] f64, terminals f64 0/1, timeouts u8, an int8 enum bool in infos.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dtypes.hdf5");
    let mut fb = FileBuilder::new();
    fb.create_dataset("observations").with_f32_data(&[0.0, 1.0, 2.0, 3.0]).with_shape(&[4, 1]);
    fb.create_dataset("actions").with_f64_data(&[0.5, 1.5, 2.5, 3.5]).with_shape(&[4, 1]);
    fb.create_dataset("rewards").with_f64_data(&[0.0, 1.0, 0.25, -2.0]).with_shape(&[4, 1]);
    fb.create_dataset("terminals").with_f64_data(&[0.0, 1.0, 0.0, 0.0]);
    fb.create_dataset("timeouts").with_u8_data(&[0, 0, 0, 3]);
    let mut g = fb.create_group("infos");
    let bool_t = EnumTypeBuilder::with_base(make_i8_type()).value("FALSE", 0).value("TRUE", 1).build().unwrap();
    g.create_dataset("success").with_enum_u8_data(bool_t, &[0, 1, 1, 0]);
    fb.add_group(g.finish());
    fb.write(&path).unwrap();
    let ds = load(&path, &LoadOptions::default()).unwrap();
    assert_eq!(ds.actions, vec![0.5, 1.5, 2.5, 3.5]);
    assert_eq!(ds.rewards, vec![0.0, 1.0, 0.25, -2.0]);
    assert_eq!(ds.terminals, vec![0, 1, 0, 0]);
    assert_eq!(ds.timeouts, vec![0, 0, 0, 1]);
    assert_eq!(ds.infos["success"].data, vec![0.0, 1.0, 1.0, 0.0]);
    assert_eq!(ds.episodes, vec![0..2, 2..4]);
    assert_eq!(ds.stored_dtypes["actions"], "f64");
    assert_eq!(ds.stored_dtypes["timeouts"], "u8");
}

#[test]
fn segmentation_on_crafted_jumps() {
    // x moves by 0.1 per step; resets jump by 5 m at rows 4→5 and 8→9; a terminal at row 2
    // (AntMaze: near the goal, not an episode end); a timeout at row 11.
    let n = 14;
    let mut obs = Vec::new();
    let mut x = 0.0f32;
    for i in 0..n {
        if i == 5 || i == 9 {
            x += 5.0;
        } else if i > 0 {
            x += 0.1;
        }
        obs.extend_from_slice(&[x, 0.0, 7.0 * i as f32]); // dim 2 changes wildly but is ignored
    }
    let mut terminals = vec![0u8; n];
    terminals[2] = 1;
    let mut timeouts = vec![0u8; n];
    timeouts[11] = 1;
    let ant = segment::segment(&obs, 3, &terminals, &timeouts, None, &SegmentOptions::antmaze());
    assert_eq!(ant, vec![0..5, 5..9, 9..12, 12..14]);
    let d4rl = segment::segment(&obs, 3, &terminals, &timeouts, None, &SegmentOptions::default());
    assert_eq!(d4rl, vec![0..3, 3..12, 12..14]);
    // Jump over all dims with a threshold: dim 2 jumps by 7 every step → every row its own episode.
    let every = SegmentOptions {
        timeouts: false,
        terminals: false,
        jump: Some(augur::data::JumpRule { threshold: 6.0, dims: vec![] }),
    };
    assert_eq!(segment::segment(&obs, 3, &terminals, &timeouts, None, &every).len(), n);
    // With next_observations: an end where obs[i+1] differs from next_obs[i].
    let mut next = obs[3..].to_vec();
    next.extend_from_slice(&[0.0, 0.0, 0.0]);
    next[6 * 3] += 1.0; // row 6's next differs from row 7
    let rule = SegmentOptions {
        timeouts: false,
        terminals: false,
        jump: Some(augur::data::JumpRule { threshold: 1e-6, dims: vec![] }),
    };
    assert_eq!(segment::segment(&obs, 3, &terminals, &timeouts, Some(&next), &rule), vec![0..7, 7..14]);
    // Presets by env id.
    assert_eq!(SegmentOptions::for_env("antmaze-large-play-v2"), SegmentOptions::antmaze());
    assert_eq!(SegmentOptions::for_env("kitchen-mixed-v0"), SegmentOptions::default());
}

#[test]
fn antmaze_load_options_ignore_terminals() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ant.hdf5");
    let mut b = DatasetBuilder::new(2, 1);
    for i in 0..6 {
        b.push(&[0.01 * i as f32, 0.0], &[0.0], (i == 2) as u8 as f64, i == 2, i == 5, &[]);
    }
    d4rl::write(&path, &b.finish(&SegmentOptions::antmaze()), &WriteOptions::default()).unwrap();
    let ds = load(&path, &LoadOptions::for_env("antmaze-umaze-v2")).unwrap();
    assert_eq!(ds.episodes, vec![0..6]);
    let ds = load(&path, &LoadOptions::default()).unwrap();
    assert_eq!(ds.episodes, vec![0..3, 3..6]);
}

/// Writes the files `tests/data_h5py_crosscheck.py` checks with h5py (into
/// `$AUGUR_H5PY_CROSSCHECK_DIR` when set, else a temp folder) and reads them back here.
#[test]
fn crosscheck_files_read_back() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = std::env::var_os("AUGUR_H5PY_CROSSCHECK_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| tmp.path().to_path_buf());
    std::fs::create_dir_all(&dir).unwrap();
    let ds = sample_dataset(23);
    let d4 = dir.join("d4rl.hdf5");
    d4rl::write(&d4, &ds, &WriteOptions { rewards: RewardDtype::F64, chunk_rows: 7, ..WriteOptions::default() })
        .unwrap();
    let mut eps = Vec::new();
    for e in ds.episodes.iter() {
        let t = e.len();
        let mut obs = ds.observations[e.start * 3..e.end * 3].to_vec();
        obs.extend_from_slice(&[-1.0, -1.0, -1.0]);
        eps.push(augur::data::minari::EpisodeData {
            observations: vec![(String::new(), 3, obs)],
            action_dim: 2,
            actions: ds.actions[e.start * 2..e.end * 2].to_vec(),
            rewards: ds.rewards[e.clone()].to_vec(),
            terminations: ds.terminals[e.clone()].iter().map(|&x| x != 0).collect(),
            truncations: ds.timeouts[e.clone()].iter().map(|&x| x != 0).collect(),
            infos: vec![("goal".into(), 2, {
                let mut g = ds.infos["goal"].data[e.start * 2..e.end * 2].to_vec();
                g.extend_from_slice(&[0.0, 0.0]);
                g
            })],
        });
        assert!(t > 0);
    }
    let mdir = dir.join("minari");
    augur::data::minari::write(&mdir, &eps, &serde_json::json!({"dataset_id": "crosscheck-v0"})).unwrap();
    let a = load(&d4, &LoadOptions::default()).unwrap();
    let b = load(&mdir, &LoadOptions::default()).unwrap();
    assert_eq!(a.observations, b.observations);
    assert_eq!(a.rewards, b.rewards);
    assert_eq!(a.episodes, b.episodes);
    assert_eq!(a.infos["goal"], b.infos["goal"]);
}
