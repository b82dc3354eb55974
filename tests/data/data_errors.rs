//! Every bad-input case gives an error naming the file and the key; nothing panics.

use augur::data::d4rl::{self, WriteOptions};
use augur::data::minari::{self, EpisodeData};
use augur::data::{DatasetBuilder, LoadOptions, SegmentOptions, load};
use augur_plugin::spec::{BoxSpace, EnvSpec, SuccessMetric};
use hdf5_pure::FileBuilder;
use std::path::Path;

fn err(path: &Path) -> String {
    match load(path, &LoadOptions::default()) {
        Ok(_) => panic!("{} loaded", path.display()),
        Err(e) => e.to_string(),
    }
}

fn base(fb: &mut FileBuilder, n: u64, skip: &str) {
    let obs: Vec<f32> = (0..n * 2).map(|x| x as f32).collect();
    if skip != "observations" {
        fb.create_dataset("observations").with_f32_data(&obs).with_shape(&[n, 2]);
    }
    if skip != "actions" {
        fb.create_dataset("actions").with_f32_data(&vec![0.0; n as usize]).with_shape(&[n, 1]);
    }
    if skip != "rewards" {
        fb.create_dataset("rewards").with_f32_data(&vec![0.0; n as usize]);
    }
    if skip != "terminals" {
        fb.create_dataset("terminals").with_u8_data(&vec![0; n as usize]);
    }
}

fn good_file(path: &Path, n: usize) {
    let mut b = DatasetBuilder::new(29, 8);
    for i in 0..n {
        b.push(&[i as f32; 29], &[0.5; 8], 0.0, false, i % 10 == 9, &[("goal", &[1.0, 2.0])]);
    }
    d4rl::write(path, &b.finish(&SegmentOptions::default()), &WriteOptions::default()).unwrap();
}

#[test]
fn missing_key_names_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    for key in ["observations", "actions", "rewards", "terminals"] {
        let path = dir.path().join(format!("no-{key}.hdf5"));
        let mut fb = FileBuilder::new();
        base(&mut fb, 5, key);
        fb.write(&path).unwrap();
        let m = err(&path);
        assert_eq!(m, format!("{}: key '{key}': missing", path.display()));
    }
}

#[test]
fn mismatched_lengths() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("short-actions.hdf5");
    let mut fb = FileBuilder::new();
    base(&mut fb, 5, "actions");
    fb.create_dataset("actions").with_f32_data(&[0.0; 4]).with_shape(&[4, 1]);
    fb.write(&path).unwrap();
    assert_eq!(err(&path), format!("{}: key 'actions': has 4 rows, but 'observations' has 5", path.display()));

    let path = dir.path().join("long-timeouts.hdf5");
    let mut fb = FileBuilder::new();
    base(&mut fb, 5, "");
    fb.create_dataset("timeouts").with_u8_data(&[0; 6]);
    fb.write(&path).unwrap();
    assert_eq!(err(&path), format!("{}: key 'timeouts': has 6 rows, but 'observations' has 5", path.display()));

    let path = dir.path().join("short-info.hdf5");
    let mut fb = FileBuilder::new();
    base(&mut fb, 5, "");
    let mut g = fb.create_group("infos");
    g.create_dataset("goal").with_f32_data(&[0.0; 8]).with_shape(&[4, 2]);
    fb.add_group(g.finish());
    fb.write(&path).unwrap();
    assert_eq!(err(&path), format!("{}: key 'infos/goal': has 4 rows, but 'observations' has 5", path.display()));
}

#[test]
fn wrong_shapes_and_dtypes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flat-obs.hdf5");
    let mut fb = FileBuilder::new();
    base(&mut fb, 5, "observations");
    fb.create_dataset("observations").with_f32_data(&[0.0; 5]);
    fb.write(&path).unwrap();
    assert_eq!(
        err(&path),
        format!("{}: key 'observations': wrong shape: [5], expected [N, observation_dim]", path.display())
    );

    let path = dir.path().join("string-rewards.hdf5");
    let mut fb = FileBuilder::new();
    base(&mut fb, 2, "rewards");
    fb.create_dataset("rewards").with_ascii_strings(&["a", "b"]).unwrap();
    fb.write(&path).unwrap();
    assert!(
        err(&path).starts_with(&format!("{}: key 'rewards': unsupported dtype: string", path.display())),
        "{}",
        err(&path)
    );
}

#[test]
fn wrong_dims_for_the_chosen_env() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ant.hdf5");
    good_file(&path, 20);
    let ds = load(&path, &LoadOptions::default()).unwrap();
    let spec = |obs: usize, act: usize, goal: usize| EnvSpec {
        id: "antmaze-umaze-v2".into(),
        observation: BoxSpace::unbounded(obs),
        action: BoxSpace::unbounded(act),
        goal: BoxSpace::unbounded(goal),
        max_steps: 700,
        dt: 0.1,
        success: SuccessMetric { kind: "goal_distance".into(), threshold: Some(0.5), score: String::new() },
        position_indices: vec![],
        state: false,
        render_text: false,
        extra: serde_json::Value::Null,
        training_goal: None,
    };
    ds.check_env(&spec(29, 8, 2)).unwrap();
    let p = path.display();
    assert_eq!(
        ds.check_env(&spec(27, 8, 2)).unwrap_err().to_string(),
        format!(
            "{p}: key 'observations': wrong shape: observation dim is 29, but env 'antmaze-umaze-v2' has observation dim 27"
        )
    );
    assert_eq!(
        ds.check_env(&spec(29, 9, 2)).unwrap_err().to_string(),
        format!("{p}: key 'actions': wrong shape: action dim is 8, but env 'antmaze-umaze-v2' has action dim 9")
    );
    assert_eq!(
        ds.check_env(&spec(29, 8, 3)).unwrap_err().to_string(),
        format!("{p}: key 'infos/goal': wrong shape: goal dim is 2, but env 'antmaze-umaze-v2' has goal dim 3")
    );
}

#[test]
fn nan_and_inf_name_the_first_bad_index() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nan.hdf5");
    let mut fb = FileBuilder::new();
    base(&mut fb, 5, "observations");
    let mut obs: Vec<f32> = (0..10).map(|x| x as f32).collect();
    obs[7] = f32::NAN;
    obs[9] = f32::INFINITY;
    fb.create_dataset("observations").with_f32_data(&obs).with_shape(&[5, 2]);
    fb.write(&path).unwrap();
    assert_eq!(
        err(&path),
        format!(
            "{}: key 'observations': non-finite value NaN at element 7 (row 3); first bad index shown",
            path.display()
        )
    );

    let path = dir.path().join("inf.hdf5");
    let mut fb = FileBuilder::new();
    base(&mut fb, 5, "rewards");
    fb.create_dataset("rewards").with_f64_data(&[0.0, 0.0, f64::NEG_INFINITY, 0.0, f64::NAN]);
    fb.write(&path).unwrap();
    assert_eq!(
        err(&path),
        format!("{}: key 'rewards': non-finite value -inf at element 2 (row 2); first bad index shown", path.display())
    );
    // The check can be turned off.
    let ds = load(&path, &LoadOptions { check_finite: false, ..LoadOptions::default() }).unwrap();
    assert!(ds.rewards[4].is_nan());
}

#[test]
fn not_hdf5_missing_and_empty_files() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notes.hdf5");
    std::fs::write(&path, "this is a text file, long enough to have a header\n".repeat(20)).unwrap();
    assert_eq!(
        err(&path),
        format!(
            "{}: not a readable HDF5 file (truncated or corrupt?): no HDF5 signature (this is not an HDF5 file)",
            path.display()
        )
    );
    let path = dir.path().join("empty.hdf5");
    std::fs::write(&path, b"").unwrap();
    assert_eq!(
        err(&path),
        format!(
            "{}: not a readable HDF5 file (truncated or corrupt?): only 0 bytes, no HDF5 signature",
            path.display()
        )
    );
    let path = dir.path().join("absent.hdf5");
    assert!(err(&path).starts_with(&format!("{}: cannot read: ", path.display())));
}

#[test]
fn truncated_files_error_without_panicking() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.hdf5");
    good_file(&full, 3000);
    let bytes = std::fs::read(&full).unwrap();
    let n = bytes.len();
    let mut offsets: Vec<usize> = vec![0, 4, 8, 16, 48, 96, 200, 512, 1024, 2048, 4096];
    offsets.extend((1..40).map(|i| i * n / 40));
    offsets.push(n - 1);
    for off in offsets {
        if off >= n {
            continue;
        }
        let path = dir.path().join(format!("cut-{off}.hdf5"));
        std::fs::write(&path, &bytes[..off]).unwrap();
        let m = err(&path);
        assert!(m.starts_with(&path.display().to_string()), "cut at {off}: {m}");
    }
    // Flipped bytes in the middle: an error or (if only data bytes changed) a load, never a panic.
    for i in 1..30 {
        let mut b = bytes.clone();
        let at = i * n / 30;
        for x in &mut b[at..(at + 16).min(n)] {
            *x ^= 0x5a;
        }
        let path = dir.path().join(format!("flip-{i}.hdf5"));
        std::fs::write(&path, &b).unwrap();
        if let Err(e) = load(&path, &LoadOptions::default()) {
            assert!(e.to_string().starts_with(&path.display().to_string()));
        }
    }
}

#[test]
fn minari_bad_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let ep = |t: usize, obs_rows: usize| EpisodeData {
        observations: vec![(String::new(), 1, vec![0.0; obs_rows])],
        action_dim: 1,
        actions: vec![0.0; t],
        rewards: vec![0.0; t],
        terminations: vec![false; t],
        truncations: vec![false; t],
        infos: vec![],
    };
    let root = dir.path().join("short-obs");
    minari::write(&root, &[ep(3, 4), ep(3, 3)], &serde_json::json!({})).unwrap();
    let h5 = root.join("data/main_data.hdf5");
    assert_eq!(
        err(&root),
        format!(
            "{}: key 'episode_1/observations': has 3 rows, but 'actions (+1 for observations)' has 4",
            h5.display()
        )
    );

    let root = dir.path().join("no-episodes");
    minari::write(&root, &[], &serde_json::json!({})).unwrap();
    assert_eq!(err(&root), format!("{}: key 'episode_0': missing", root.join("data/main_data.hdf5").display()));

    let root = dir.path().join("bad-meta");
    minari::write(&root, &[ep(2, 3)], &serde_json::json!({})).unwrap();
    std::fs::write(root.join("metadata.json"), "{not json").unwrap();
    assert!(err(&root).starts_with(&format!("{}: not a readable", root.join("metadata.json").display())));

    // An episode group without actions.
    let root = dir.path().join("no-actions");
    std::fs::create_dir_all(root.join("data")).unwrap();
    let mut fb = FileBuilder::new();
    let mut g = fb.create_group("episode_0");
    g.create_dataset("observations").with_f32_data(&[0.0, 1.0]).with_shape(&[2, 1]);
    fb.add_group(g.finish());
    fb.write(root.join("data/main_data.hdf5")).unwrap();
    assert_eq!(err(&root), format!("{}: key 'episode_0/actions': missing", root.join("data/main_data.hdf5").display()));
}
