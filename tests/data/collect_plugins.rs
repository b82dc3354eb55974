//! Demonstrators through the plugin contract (ABI 1.1): a C env that offers its own (the
//! c-pointmass example), in-process and isolated alike, and a third-party ABI 1.0 env without
//! one, which the host's generic fallback serves, from `augur collect` and from rhai `collect()`.

use crate::support;

use augur::data::{LoadOptions, load};
use std::path::Path;
use support::*;

fn augur_with(plugin: &Path, args: &[&str]) -> (i32, String, String) {
    let out = augur().arg("--plugin").arg(plugin).args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), text(&out.stdout), text(&out.stderr))
}

#[test]
fn a_third_party_env_without_a_demonstrator_collects_with_the_generic_fallback() {
    let dir = tempfile::tempdir().unwrap();
    let lib = compile_c_plugin(&[&c_fixture("gridreach_env.c")], dir.path(), "libaugur_gridreach.so");
    let file = dir.path().join("grid.hdf5");
    // The second entry of its ABI 1.0 table: the host reads the table with the plugin's stride.
    let (code, out, err) = augur_with(
        &lib,
        &["collect", "gridreach-far-v0", "--out", s(&file), "--episodes", "6", "--seed", "2", "--verify"],
    );
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(err.contains("gridreach-far-v0 offers no demonstrator of its own: using the generic fallback"), "{err}");
    assert!(out.contains("demonstrator: generic fallback, goal-directed"), "{out}");
    assert!(out.contains("(variant auto, seed 2"), "{out}");
    assert!(out.contains("OK ") && out.contains("replayed 6 episodes"), "{out}");
    let ds = load(&file, &LoadOptions::default()).unwrap();
    assert_eq!(ds.episodes.len(), 6);
    assert_eq!(ds.metadata["env_id"], "gridreach-far-v0");
    assert_collected_keys(&ds, &["infos/episode_kind"]);
    // The goal-directed controller reaches: some episodes end on the goal (terminal) before the
    // env's 100-step limit.
    let reached = ds.episodes.iter().filter(|e| ds.terminals[e.end - 1] != 0).count();
    assert!(reached >= 3, "{reached} of 6 episodes reached their goal:\n{out}");

    // random is a variant too; an unknown one names the known ones.
    let (code, out, err) = augur_with(
        &lib,
        &["collect", "gridreach-v0", "--out", s(&file), "--force", "--episodes", "2", "--variant", "random"],
    );
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("demonstrator: generic fallback, random"), "{out}");
    let (code, _, err) =
        augur_with(&lib, &["collect", "gridreach-v0", "--out", s(&file), "--force", "--variant", "fast"]);
    assert_eq!(code, 2);
    assert!(err.contains("gridreach-v0: unknown variant 'fast' (known: auto, goal-directed, random)"), "{err}");

    // rhai collect() finds the same fallback.
    let script = dir.path().join("collect.rhai");
    let out2 = dir.path().join("grid2.hdf5");
    std::fs::write(
        &script,
        format!("let ds = collect(\"gridreach-v0\", #{{ out: {:?}, episodes: 3, seed: 4 }});\nprint(`episodes ${{ds.episodes}}`);", s(&out2)),
    )
    .unwrap();
    let (code, out, err) = augur_with(&lib, &["run", s(&script), "--runs-dir", s(&dir.path().join("runs"))]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("episodes 3"), "{out}\n{err}");
    assert!(format!("{out}{err}").contains("generic fallback"), "{out}\n{err}");
}

#[test]
fn a_c_env_with_its_own_demonstrator_collects_through_it_in_process_and_isolated_alike() {
    let dir = tempfile::tempdir().unwrap();
    let lib = compile_c_plugin(&[&c_example()], dir.path(), "libaugur_c_pointmass_copy.so");
    let mut files = Vec::new();
    for mode in ["none", "plugin"] {
        let file = dir.path().join(format!("pm-{mode}.hdf5"));
        let (code, out, err) = augur_with(
            &lib,
            &[
                "--isolation",
                mode,
                "collect",
                "c-pointmass-v0",
                "--out",
                s(&file),
                "--variant",
                "noisy",
                "--episodes",
                "5",
                "--seed",
                "9",
                "--verify",
            ],
        );
        assert_eq!(code, 0, "{mode}: {out}\n{err}");
        assert!(!err.contains("generic fallback"), "{err}");
        assert!(
            out.contains("demonstrator: PD controller toward the goal (kp 4, kd 1), action noise N(0, 0.5^2)"),
            "{out}"
        );
        assert!(out.contains("replayed 5 episodes"), "{out}");
        files.push(std::fs::read(&file).unwrap());
    }
    assert_eq!(files[0], files[1], "the same collection in-process and in the plugin's process");
    let ds = load(&dir.path().join("pm-none.hdf5"), &LoadOptions::default()).unwrap();
    assert_eq!(ds.metadata["collection"]["variant"], "noisy");
    // Its default size (200 episodes) comes from the demonstrator's info.
    let (code, out, err) = augur_with(&lib, &["collect", "c-pointmass-v0", "--out", s(&dir.path().join("d.hdf5"))]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("collected 200 episodes") && out.contains("variant expert"), "{out}");
}

/// A demonstrator built against the ABI 1.1 header (its vtable ends before 1.2's `relabel`)
/// still loads and collects, in-process and isolated, and is refused as a relabel source by name.
#[test]
fn an_abi_1_1_demonstrator_vtable_still_collects() {
    let dir = tempfile::tempdir().unwrap();
    let lib = compile_c_plugin(&[&c_fixture("pointmass_abi_1_1.c")], dir.path(), "libaugur_pm_abi_1_1.so");
    let file = dir.path().join("pm.hdf5");
    for mode in ["none", "plugin"] {
        let (code, out, err) = augur_with(
            &lib,
            &["--isolation", mode, "collect", "c-pointmass-v0", "--out", s(&file), "--episodes", "3", "--force"],
        );
        assert_eq!(code, 0, "{mode}: {out}\n{err}");
        assert!(out.contains("collected 3 episodes"), "{mode}: {out}");
    }
    let (code, _, err) = augur_with(
        &lib,
        &["collect", "c-pointmass-v0", "--relabel-from", s(&file), "--out", s(&dir.path().join("r.hdf5"))],
    );
    assert_eq!(code, 2);
    assert!(err.contains("c-pointmass-v0 (expert) is not made by relabelling another collection"), "{err}");
}
