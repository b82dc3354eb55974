//! `augur plugins` and `augur plugins validate` on the real plugins.

use crate::support;

use support::*;

fn stdout_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn plugins_lists_the_c_example_and_the_rust_mujoco_env() {
    let dir = tempfile::tempdir().unwrap();
    compile_c_plugin(&[&c_example()], dir.path(), "libaugur_c_pointmass.so");
    let out = augur().env("AUGUR_PLUGIN_PATH", dir.path()).arg("plugins").output().unwrap();
    assert!(out.status.success(), "{out:?}");
    let text = stdout_of(&out);
    for needle in [
        "c-pointmass-v0",
        "mujoco-pointmass-v0",
        "obs 4 act 2 goal 2",
        "libaugur_c_pointmass.so",
        "libaugur_env_mujoco_pointmass.so",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in:\n{text}");
    }
    let json_out = augur().env("AUGUR_PLUGIN_PATH", dir.path()).args(["plugins", "--json"]).output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&json_out.stdout).unwrap();
    assert!(
        v["factories"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f["id"] == "c-pointmass-v0" && f["spaces"]["action_dim"] == 2)
    );
}

#[test]
fn validate_passes_on_the_c_example_and_the_mujoco_env() {
    let dir = tempfile::tempdir().unwrap();
    let c = compile_c_plugin(&[&c_example()], dir.path(), "libaugur_c_pointmass.so");
    for file in [c, built_plugin("libaugur_env_mujoco_pointmass.so")] {
        let out = augur().args(["plugins", "validate"]).arg(&file).output().unwrap();
        let text = stdout_of(&out);
        assert!(out.status.success(), "{}:\n{text}\n{}", file.display(), String::from_utf8_lossy(&out.stderr));
        assert!(text.contains("0 failed") && !text.contains("FAIL"), "{text}");
        for check in [
            "same seed gives the same trajectory",
            "wrong-sized action is rejected",
            "state save/restore replays exactly",
        ] {
            assert!(text.lines().any(|l| l.contains("PASS") && l.contains(check)), "{check}:\n{text}");
        }
    }
}

#[test]
fn validate_reports_a_panicking_env_as_failed_and_still_checks_the_rest() {
    let out = augur().args(["plugins", "validate"]).arg(built_plugin("libfixture_plugins.so")).output().unwrap();
    let text = stdout_of(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(
        text.lines()
            .any(|l| l.contains("fixture-panic-on-step") && l.contains("FAIL") && l.contains("deliberate panic")),
        "{text}"
    );
    // The model in the same file is checked and passes.
    assert!(
        text.lines()
            .any(|l| l.contains("fixture-linear") && l.contains("PASS") && l.contains("save → checkpoint → load")),
        "{text}"
    );
    assert!(!text.lines().any(|l| l.contains("fixture-linear") && l.contains("FAIL")), "{text}");
}

#[test]
fn model_info_prints_pcdt_parameter_counts_at_the_paper_config() {
    let out = augur().args(["model", "info", "pcdt"]).output().unwrap();
    let text = stdout_of(&out);
    assert!(out.status.success(), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    // Paper config (hidden 256, k 10, L 100, 4 policy layers) at AntMaze dims 29/8/29.
    for (component, count) in
        [("encoder", "1,597,952"), ("decoder", "797,981"), ("policy", "3,171,592"), ("total", "5,567,525")]
    {
        assert!(
            text.lines().any(|l| l.starts_with(component) && l.trim_end().ends_with(count)),
            "{component} {count}:\n{text}"
        );
    }
    assert!(text.contains("train 'autoencoder'") && text.contains("future_states"), "{text}");
    let bad = augur().args(["model", "info", "no-such-model"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("known models"));
}

/// The C model example (plugins/examples/c-linear-policy) passes every model check, and the
/// workbench trains it on the shipped Sawyer data, saves a checkpoint, loads it back and
/// evaluates it, like any model.
#[test]
fn the_c_model_example_validates_and_trains_saves_loads_and_evaluates() {
    let dir = tempfile::tempdir().unwrap();
    let lib = compile_c_plugin(&[&c_model_example()], dir.path(), "libaugur_c_linear.so");
    let out = augur().args(["plugins", "validate"]).arg(&lib).output().unwrap();
    let text = stdout_of(&out);
    assert!(out.status.success() && text.contains("9 passed, 0 failed"), "{text}");
    let script = dir.path().join("linear.rhai");
    let ckpt = dir.path().join("linear.augur");
    std::fs::write(
        &script,
        format!(
            r#"
let ds = dataset("sawyer-reach-v0");
let m = model("c-linear-policy", #{{ lr: 0.05 }});
let r = train(m, ds, #{{ steps: 300, batch: 64, seed: 0 }});
print(`final loss ${{r.loss}}`);
save(m, {ckpt:?});
let m2 = load({ckpt:?});
let ev = evaluate(m2, env("sawyer-reach-v0"), #{{ episodes: 10, seeds: 1 }});
print(`success ${{ev.success_rate}}`);
"#
        ),
    )
    .unwrap();
    let out = augur()
        .arg("--plugin")
        .arg(&lib)
        .arg("run")
        .arg(&script)
        .arg("--runs-dir")
        .arg(dir.path().join("runs"))
        .output()
        .unwrap();
    let text = stdout_of(&out);
    assert!(out.status.success(), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    let loss: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("final loss "))
        .unwrap_or_else(|| panic!("{text}"))
        .trim()
        .parse()
        .unwrap();
    assert!(loss.is_finite() && loss < 0.5, "the linear policy fits the scripted reacher's actions: loss {loss}");
    assert!(text.lines().any(|l| l.starts_with("success ")), "{text}");
    assert!(ckpt.is_file());
    eprintln!("{text}");
}

/// A model breaking one of the contracts third-party authors tripped over fails the validator
/// check for it (tests/fixtures/c/faulty_model.c): loading only its own bytes, not the
/// checkpoint's stream; refusing the placeholder dims scripts probe with; asking for a batch
/// field the host does not fill; refusing a full-state goal.
#[test]
fn validate_catches_each_broken_model_contract() {
    let dir = tempfile::tempdir().unwrap();
    let lib = compile_c_plugin(&[&c_fixture("faulty_model.c")], dir.path(), "libaugur_faulty_model.so");
    for (fault, check, why) in [
        ("strict_header", "save → checkpoint → load", "load of the checkpoint's stream"),
        ("no_unit_dims", "creates with placeholder dims 1/1/1", "observation_dim must be at least 2"),
        ("unknown_field", "batch and context fields are ones the host fills", "field 'proprio'"),
        ("env_goal_only", "takes a full-state goal", "goal_dim must be the env's goal"),
    ] {
        let out = augur().env("AUGUR_FAULT", fault).args(["plugins", "validate"]).arg(&lib).output().unwrap();
        let text = stdout_of(&out);
        assert_eq!(out.status.code(), Some(1), "{fault}: {text}");
        let row = text.lines().find(|l| l.contains(check)).unwrap_or_else(|| panic!("{fault}: {text}"));
        assert!(row.contains("FAIL") && row.contains(why), "{fault}: {row}");
        let failed: Vec<&str> = text.lines().filter(|l| l.contains("FAIL")).collect();
        assert_eq!(failed.len(), 1, "{fault}: only its own check fails:\n{text}");
    }
    // Without a fault it passes everything.
    let out = augur().args(["plugins", "validate"]).arg(&lib).output().unwrap();
    assert!(out.status.success(), "{}", stdout_of(&out));
}
