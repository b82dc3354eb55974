//! `augur collect` and `augur dataset verify` from the command line: a small Sawyer collection
//! that verifies, a tampered file that fails naming its episode and step, the whole D4RL suite
//! at a tiny scale (and its resume), and the errors for unknown env ids, bad flags and
//! unwritable paths.

use crate::support;

use augur::data::d4rl::{WriteOptions, write};
use augur::data::{LoadOptions, load};
use support::*;

/// Runs `augur ARGS` and returns (exit code, stdout, stderr).
fn augur_run(args: &[&str]) -> (i32, String, String) {
    let out = augur().args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), text(&out.stdout), text(&out.stderr))
}

/// Runs `augur ARGS`, which must be refused (exit 2, no panic) with an error naming every one of
/// `why`.
fn assert_refused(args: &[&str], why: &[&str]) {
    let (code, out, err) = augur_run(args);
    assert_eq!(code, 2, "{args:?}: {out}\n{err}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    for w in why {
        assert!(err.contains(w), "{args:?}: expected {w:?} in:\n{err}");
    }
}

#[test]
fn collect_writes_a_file_that_loads_and_verifies_and_a_tampered_copy_fails() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("sawyer.hdf5");
    let (code, out, err) =
        augur_run(&["collect", "sawyer-reach-v0", "--out", s(&file), "--episodes", "6", "--seed", "3", "--verify"]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(
        out.contains(
            "collected 6 episodes, 120 transitions in sawyer-reach-v0 (variant paper, seed 3, observation noise σ 0)"
        ),
        "{out}"
    );
    assert!(out.lines().any(|l| l.trim_start().starts_with("play") && l.contains("5 episodes")), "{out}");
    assert!(out.lines().any(|l| l.trim_start().starts_with("completed") && l.contains("1 episodes")), "{out}");
    assert!(out.contains(&format!("wrote {}", file.display())), "{out}");
    assert!(out.contains("OK ") && out.contains("replayed 6 episodes (120 steps)"), "{out}");
    assert!(err.contains("collect sawyer-reach-v0: [") && err.contains("6/6 episodes"), "progress on stderr: {err}");

    // `dataset info` reads it.
    let (code, out, _) = augur_run(&["dataset", "info", s(&file), "--env", "sawyer-reach-v0"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("episodes      6") && out.contains("min 20  mean 20.0  max 20") && out.contains("dims match"),
        "{out}"
    );

    // Existing files are kept unless --force.
    assert_refused(
        &["collect", "sawyer-reach-v0", "--out", s(&file), "--episodes", "1"],
        &["already exists (pass --force to overwrite it)"],
    );
    let (code, out, err) = augur_run(&[
        "collect",
        "sawyer-reach-v0",
        "--out",
        s(&file),
        "--steps",
        "30",
        "--seed",
        "3",
        "--force",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.is_empty(), "--quiet: {err}");
    assert!(out.contains("collected 2 episodes, 30 transitions"), "{out}");

    // A tampered copy: one observation of episode 1, step 4 (row 24) moved by 1 mm.
    let mut ds = load(&file, &LoadOptions::for_env("sawyer-reach-v0")).unwrap();
    ds.observations[24 * 6 + 2] += 1e-3;
    let bad = dir.path().join("tampered.hdf5");
    write(&bad, &ds, &WriteOptions::default()).unwrap();
    let (code, out, err) = augur_run(&["dataset", "verify", s(&bad), "--env", "sawyer-reach-v0", "--quiet"]);
    assert_eq!(code, 1, "{out}\n{err}");
    assert!(out.starts_with("FAIL ") && out.contains("episode 1, step 4, row 24: observation[2] is"), "{out}");
    // A looser tolerance accepts it.
    let (code, out, _) =
        augur_run(&["dataset", "verify", s(&bad), "--env", "sawyer-reach-v0", "--tolerance", "0.01", "-q"]);
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("replayed 2 episodes (30 steps)"), "{out}");
}

#[test]
fn collect_errors_are_clear() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.hdf5");
    let o = s(&out);
    let missing_dir = dir.path().join("no/such/folder/x.hdf5");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["collect", "cartpole-v1", "--out", o], "no env plugin provides 'cartpole-v1' (known envs: "),
        (
            vec!["collect", "sawyer-reach-v0", "--out", o, "--variant", "diverse"],
            "sawyer-reach-v0: unknown variant 'diverse' (known: paper, play, completed)",
        ),
        (vec!["collect", "sawyer-reach-v0", "--out", o, "--episodes", "0"], "--episodes must be at least 1"),
        (vec!["collect", "sawyer-reach-v0", "--out", o, "--steps", "0"], "--steps must be at least 1"),
        (
            vec!["collect", "sawyer-reach-v0", "--out", o, "--obs-noise=-1"],
            "--obs-noise must be a finite σ ≥ 0, got -1",
        ),
        (vec!["collect", "sawyer-reach-v0", "--out", s(&missing_dir)], "does not exist"),
        (vec!["collect", "sawyer-reach-v0", "--out", s(dir.path())], "it is a directory"),
        (vec!["collect", "sawyer-reach-v0", "--out", o, "--episodes", "2", "--steps", "5"], "cannot be used with"),
        (vec!["collect", "sawyer-reach-v0", "--out", o, "--episodes", "two"], "invalid value 'two'"),
        (vec!["collect", "sawyer-reach-v0"], "give the env to collect in and --out FILE"),
        (vec!["collect", "--out", o], "<ENV>"),
        (vec!["collect", "--suite", "minari", "--out", s(dir.path())], "unknown suite 'minari' (known: d4rl)"),
        (vec!["collect", "--suite", "d4rl", "--scale", "0", "--out", s(dir.path())], "--scale must be a positive"),
        (vec!["collect", "sawyer-reach-v0", "--suite", "d4rl"], "cannot be used with"),
        (vec!["collect", "--join", o], "give --out FILE for the joined collection"),
        (vec!["collect", "--join", o, "--out", o], "is one of the parts"),
        (vec!["collect", "--join", o, "--episodes", "3", "--out", s(&missing_dir)], "cannot be used with"),
        (vec!["dataset", "verify", o], "records no env id (it was not written by `augur collect`): give --env ID"),
        (vec!["dataset", "verify", o, "--env", "sawyer-reach-v0"], "x.hdf5"),
    ];
    for (args, needle) in cases {
        assert_refused(&args, &[needle]);
    }
    assert!(!out.exists(), "no file is left behind by a failed command");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "no temporary files are left behind");
}

/// `augur collect --suite d4rl` at scale 0.002: every Table I dataset plus Sawyer, each named by
/// its env id and recording it, in child processes two at a time (each AntMaze dataset as two
/// halves, joined); a second run skips them all.
#[test]
fn the_d4rl_suite_writes_every_dataset_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("suite");
    let args = ["collect", "--suite", "d4rl", "--out", s(&out_dir), "--scale", "0.002", "--jobs", "2"];
    let (code, out, err) = augur_run(&args);
    assert_eq!(code, 0, "{out}\n{err}");
    let ids = [
        "antmaze-large-play-v2",
        "antmaze-large-diverse-v2",
        "antmaze-medium-play-v2",
        "antmaze-medium-diverse-v2",
        "antmaze-umaze-v2",
        "antmaze-umaze-diverse-v2",
        "kitchen-mixed-v0",
        "kitchen-partial-v0",
        "kitchen-complete-v0",
        "sawyer-reach-v0",
    ];
    for id in ids {
        let file = out_dir.join(format!("{id}.hdf5"));
        assert_eq!(augur::data::d4rl::recorded_env_id(&file).as_deref(), Some(id), "{}", file.display());
        assert!(out.lines().any(|l| l.contains("ok ") && l.contains(id)), "{id} in:\n{out}");
        let ds = load(&file, &LoadOptions::for_env(id)).unwrap();
        if id.starts_with("antmaze-") {
            // 0.002 × 1000 episodes: two full 1000-step episodes, one from each half.
            assert_eq!((ds.len(), ds.episodes.len()), (2000, 2));
            assert_eq!(ds.info("episode").unwrap().data[1000], 1.0);
            assert!(out.lines().any(|l| l.contains("ok ") && l.contains(&format!("{id} part 2/2"))), "{out}");
            assert!(
                out.lines().any(|l| l.contains("ok ") && l.contains(id) && l.contains("joined 2 episodes")),
                "{out}"
            );
        }
    }
    assert!(out.contains("suite d4rl: finished in") && out.contains("(0 failed)"), "{out}");
    // Partial is mixed's demonstrations relabelled (as D4RL made them), not a second collection.
    let load_id = |id: &str| load(&out_dir.join(format!("{id}.hdf5")), &LoadOptions::for_env(id)).unwrap();
    let (mixed, partial) = (load_id("kitchen-mixed-v0"), load_id("kitchen-partial-v0"));
    assert_eq!(partial.actions, mixed.actions[..partial.actions.len()]);
    assert_eq!(partial.metadata["collection"]["relabelled_from"]["env_id"], "kitchen-mixed-v0");
    assert!(out.lines().any(|l| l.contains("kitchen-partial-v0") && l.contains("relabelled")), "{out}");
    // No temporary files are left.
    assert_eq!(std::fs::read_dir(&out_dir).unwrap().count(), ids.len());

    let (code, out, err) = augur_run(&args);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("10 already there, skipped"), "{out}");
    assert_eq!(out.lines().filter(|l| l.trim_start().starts_with("skipped")).count(), ids.len(), "{out}");
}

/// An AntMaze collection made as two parts (`--first-episode`, one of them `--no-gzip`) and
/// joined (`--join`) is the file one process writes, byte for byte; parts out of order, of another seed, or of a
/// demonstrator whose episodes share one stream are refused by name.
#[test]
fn antmaze_parts_join_into_the_file_one_process_writes() {
    let dir = tempfile::tempdir().unwrap();
    let file = |name: &str| dir.path().join(name);
    let id = "antmaze-medium-play-v2";
    let part = |name: &str, first: &str, episodes: &str, seed: &str, gzip: bool| {
        let out = file(name);
        let args = ["collect", id, "--out", s(&out), "--first-episode", first, "--episodes", episodes];
        let plain: &[&str] = if gzip { &[] } else { &["--no-gzip"] };
        let (code, out, err) = augur_run(&[&args[..], &["--seed", seed, "-q"], plain].concat());
        assert_eq!(code, 0, "{out}\n{err}");
    };
    // One part compressed, one not (as the suite writes them): the join is the same.
    part("whole.hdf5", "0", "3", "4", true);
    part("a.hdf5", "0", "2", "4", true);
    part("b.hdf5", "2", "1", "4", false);
    let (code, out, err) =
        augur_run(&["collect", "--join", s(&file("a.hdf5")), s(&file("b.hdf5")), "--out", s(&file("joined.hdf5"))]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(
        out.starts_with("joined 3 episodes, 3000 transitions in antmaze-medium-play-v2 (variant play, seed 4"),
        "{out}"
    );
    assert!(
        std::fs::read(file("whole.hdf5")).unwrap() == std::fs::read(file("joined.hdf5")).unwrap(),
        "the joined file differs from the whole collection's"
    );
    let b = load(&file("b.hdf5"), &LoadOptions::for_env(id)).unwrap();
    assert_eq!(b.metadata["collection"]["first_episode"], 2);
    assert_eq!(b.info("episode").unwrap().data[0], 2.0);
    let chunked =
        |ds: &augur::data::Dataset| ds.keys.iter().find(|k| k.key == "observations").unwrap().chunks.is_some();
    assert!(!chunked(&b), "--no-gzip writes contiguous arrays");
    assert!(chunked(&load(&file("joined.hdf5"), &LoadOptions::for_env(id)).unwrap()), "the join is compressed");

    let refused_join = |parts: &[&str], why: &str| {
        let files: Vec<String> = parts.iter().map(|p| s(&file(p)).to_string()).collect();
        let out = file("bad.hdf5");
        let mut args = vec!["collect", "--join"];
        args.extend(files.iter().map(String::as_str));
        args.extend(["--out", s(&out), "--force"]);
        assert_refused(&args, &[why]);
    };
    refused_join(&["b.hdf5", "a.hdf5"], "a.hdf5 starts at episode 0, but the part before it ends at episode 2");
    part("other_seed.hdf5", "2", "1", "5", false);
    refused_join(&["a.hdf5", "other_seed.hdf5"], "other_seed.hdf5 is not a part of the first part's collection");
    let kitchen = file("k.hdf5");
    assert_refused(
        &["collect", "kitchen-mixed-v0", "--out", s(&kitchen), "--first-episode", "1", "--episodes", "1"],
        &["cannot start at episode 1", "independent_episodes"],
    );
    assert!(!kitchen.exists() && !file("bad.hdf5").exists());
}

/// `augur collect kitchen-partial-v0 --relabel-from MIXED`, with the plugin in its own process:
/// the file a partial collection with the same seed writes; an env that relabels nothing, or a
/// size given beside the source, is refused.
#[test]
fn collect_relabels_a_mixed_file_as_partial_in_an_isolated_plugin() {
    let dir = tempfile::tempdir().unwrap();
    let file = |name: &str| dir.path().join(name);
    let base = ["--episodes", "2", "--seed", "3", "-q"];
    for (id, name) in [("kitchen-mixed-v0", "mixed.hdf5"), ("kitchen-partial-v0", "partial.hdf5")] {
        let (code, out, err) = augur_run(&[&["collect", id, "--out", s(&file(name))][..], &base].concat());
        assert_eq!(code, 0, "{out}\n{err}");
    }
    let mixed = file("mixed.hdf5");
    let relabel = ["--isolation", "plugin", "collect", "kitchen-partial-v0", "--relabel-from", s(&mixed)];
    let (code, out, err) = augur_run(&[&relabel[..], &["--out", s(&file("relabelled.hdf5"))]].concat());
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.starts_with("relabelled 2 episodes"), "{out}");
    let load_p = |name: &str| load(&file(name), &LoadOptions::for_env("kitchen-partial-v0")).unwrap();
    let (direct, relabelled) = (load_p("partial.hdf5"), load_p("relabelled.hdf5"));
    assert_eq!(relabelled.observations, direct.observations);
    assert_eq!(relabelled.rewards, direct.rewards);
    assert_eq!(relabelled.terminals, direct.terminals);
    assert_eq!(relabelled.infos, direct.infos);

    let (partial, x, y) = (file("partial.hdf5"), file("x.hdf5"), file("y.hdf5"));
    assert_refused(
        &["collect", "kitchen-mixed-v0", "--relabel-from", s(&partial), "--out", s(&x)],
        &["kitchen-mixed-v0 (mixed) is not made by relabelling"],
    );
    assert_refused(&[&relabel[..], &["--out", s(&y), "--steps", "9"]].concat(), &["--steps", "--relabel-from"]);
}
