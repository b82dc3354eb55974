//! Plugin isolation: faults in a plugin process (crash, abort, hang, NaN) become errors that
//! name the plugin, the call and the moment; the host, its scripts and other plugins live on.
//! In-process faults are refused at load (null pointers) or explained as the process dies.

use crate::support;

use augur::plugin_host::{EnvInstance, Isolation, ModelInstance, Registry, load_plugin, load_plugin_as};
use augur_plugin::Tensor;
use serde_json::json;
use std::path::{Path, PathBuf};
use support::*;

/// The fault-injecting C env (tests/fixtures/c/faulty_env.c), built into `dir`.
fn faulty_plugin(dir: &Path) -> PathBuf {
    compile_c_plugin(&[&c_fixture("faulty_env.c")], dir, "libaugur_faulty.so")
}

const STEP_IN_TRY: &str = r#"
let e = env("faulty-v0");
e.reset(1);
for i in 0..5 {
    try {
        e.step([0.1, 0.0]);
        print(`step ${i} ok`);
    } catch (err) {
        print(`caught: ${err}`);
    }
}
print("the script goes on");
"#;

/// Runs `script` with the faulty plugin and `$AUGUR_FAULT = fault`; returns (status, stdout, stderr).
fn run_script(dir: &Path, fault: &str, args: &[&str], script: &str) -> (Option<i32>, String, String) {
    let lib = faulty_plugin(dir);
    let file = dir.join("script.rhai");
    std::fs::write(&file, script).unwrap();
    let out = augur()
        .env("AUGUR_FAULT", fault)
        .arg("--plugin")
        .arg(&lib)
        .args(args)
        .arg("run")
        .arg(&file)
        .arg("--runs-dir")
        .arg(dir.join("runs"))
        .output()
        .unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

#[test]
fn a_segfaulting_step_under_isolation_is_a_caught_error_and_the_script_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = run_script(dir.path(), "segv_step3", &["--isolation", "plugin"], STEP_IN_TRY);
    assert_eq!(code, Some(0), "stdout: {out}\nstderr: {err}");
    assert!(out.contains("step 0 ok") && out.contains("step 1 ok"), "{out}");
    assert!(
        out.contains("caught: faulty-v0.step crashed (SIGSEGV) in libaugur_faulty.so at episode")
            && out.contains("step 3"),
        "{out}"
    );
    // The plugin's last words ride along, and the dead instance stays dead.
    assert!(out.contains("about to dereference a null pointer"), "{out}");
    assert!(out.contains("unusable after an earlier fault"), "{out}");
    assert!(out.contains("the script goes on"), "{out}");
}

#[test]
fn abort_and_hang_are_named_and_a_fresh_instance_gets_a_fresh_process() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = run_script(dir.path(), "abort_step", &[], STEP_IN_TRY);
    // Outside the build folder the default is `plugin` isolation.
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("faulty-v0.step crashed (SIGABRT)"), "{out}");

    let script = r#"
let e = env("faulty-v0");
e.reset(1);
e.step([0.1, 0.0]);
try { e.step([0.1, 0.0]); } catch (err) { print(`caught: ${err}`); }
let again = env("faulty-v0");
again.reset(2);
again.step([0.1, 0.0]);
print("a new instance stepped");
"#;
    let start = std::time::Instant::now();
    let (code, out, err) = run_script(dir.path(), "hang_step", &["--watchdog", "1.5"], script);
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("caught: faulty-v0.step hung (no answer within 2 s"), "{out}");
    assert!(out.contains("the watchdog killed its process"), "{out}");
    // The new instance is served by a new process (its own step counter starts again).
    assert!(out.contains("a new instance stepped"), "{out}");
    assert!(start.elapsed().as_secs() < 30, "the watchdog fired late: {:?}", start.elapsed());
}

#[test]
fn an_in_process_crash_names_the_call_and_exits_with_the_plugin_crash_status() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = run_script(dir.path(), "segv_step3", &["--isolation", "none"], STEP_IN_TRY);
    assert_eq!(code, Some(augur::plugin_host::fatal::PLUGIN_CRASH_EXIT), "{out}\n{err}");
    assert!(
        err.contains("SIGSEGV in env 'faulty-v0'") && err.contains("during step") && err.contains("--isolation plugin"),
        "{err}"
    );
}

#[test]
fn non_finite_env_output_is_blamed_on_the_env_in_both_modes() {
    let dir = tempfile::tempdir().unwrap();
    for mode in ["none", "plugin"] {
        for (fault, what) in [("nan_obs", "observation value [1] = NaN"), ("nan_reward", "reward (NaN)")] {
            let (code, out, err) = run_script(dir.path(), fault, &["--isolation", mode], STEP_IN_TRY);
            assert_eq!(code, Some(0), "{mode} {fault}: {out}\n{err}");
            assert!(out.contains("step 0 ok"), "{out}");
            assert!(out.contains(&format!("faulty-v0.step returned a non-finite {what}")), "{mode} {fault}: {out}");
            assert!(out.contains("the env plugin produced it"), "{out}");
        }
    }
}

#[test]
fn a_null_create_on_the_plugin_path_is_one_warning_and_the_rest_still_list() {
    let dir = tempfile::tempdir().unwrap();
    faulty_plugin(dir.path());
    compile_c_plugin(&[&c_example()], dir.path(), "libaugur_c_pointmass.so");
    for mode in ["none", "plugin"] {
        let out = augur()
            .env("AUGUR_FAULT", "null_create")
            .env("AUGUR_PLUGIN_PATH", dir.path())
            .args(["--isolation", mode, "plugins"])
            .output()
            .unwrap();
        let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        assert!(out.status.success(), "{mode}: {stderr}");
        assert!(stdout.contains("c-pointmass-v0") && stdout.contains("pcdt"), "{mode}: {stdout}");
        let warnings: Vec<&str> = stderr.lines().filter(|l| l.contains("libaugur_faulty.so")).collect();
        assert_eq!(warnings.len(), 1, "{mode}: {stderr}");
        assert!(warnings[0].contains("env factory 'faulty-v0' has a null `create` function pointer"), "{stderr}");
    }
}

#[test]
fn a_null_vtable_entry_is_refused_at_create_with_the_field_named() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = run_script(dir.path(), "null_vtable", &["--isolation", "none"], STEP_IN_TRY);
    // A script error (exit status 1), not a crash.
    assert_eq!(code, Some(1), "{out}\n{err}");
    assert!(err.contains("env vtable has null function pointers: set_state"), "{err}");
}

#[test]
fn isolated_instances_answer_exactly_as_in_process_ones() {
    let dir = tempfile::tempdir().unwrap();
    let lib = compile_c_plugin(&[&c_example()], dir.path(), "libaugur_c_pointmass.so");
    let local = load_plugin(&lib).unwrap();
    for mode in [Isolation::Plugin, Isolation::Instance] {
        let remote = load_plugin_as(&lib, mode).unwrap();
        assert_eq!(remote.envs[0].isolation(), mode);
        let mut a = EnvInstance::create(&local.envs[0], &json!({})).unwrap();
        let mut b = EnvInstance::create(&remote.envs[0], &json!({})).unwrap();
        assert!(b.is_isolated() && !a.is_isolated());
        assert_eq!(a.spec(), b.spec());
        assert_eq!(a.reset(7, &json!({})).unwrap(), b.reset(7, &json!({})).unwrap());
        let saved = b.state().unwrap();
        assert_eq!(a.state().unwrap(), saved);
        for i in 0..30 {
            let act = [(i as f32 * 0.3).sin(), 0.5];
            assert_eq!(a.step(&act).unwrap(), b.step(&act).unwrap(), "{mode}: step {i}");
        }
        assert_eq!(a.goal().unwrap(), b.goal().unwrap());
        b.set_goal(&[0.25, -0.5]).unwrap();
        assert_eq!(b.goal().unwrap(), vec![0.25, -0.5]);
        b.set_state(&saved).unwrap();
        a.set_state(&saved).unwrap();
        assert_eq!(a.render_text(20, 8, &[]).unwrap(), b.render_text(20, 8, &[]).unwrap());
        // Batched stepping goes one by one in the process, with the same result.
        let mut envs = vec![b];
        let mut obs = vec![0.0; 4];
        let mut res = vec![Default::default(); 1];
        EnvInstance::step_batch(&mut envs, &[0.1, 0.1], &mut obs, &mut res).unwrap();
        assert_eq!(obs, a.step(&[0.1, 0.1]).unwrap().observation);
        // The plugin's own errors pass through unchanged.
        let err = envs[0].set_goal(&[f32::NAN, 0.0]).unwrap_err();
        assert!(!err.is_panic(), "{err}");
    }
}

#[test]
fn an_isolated_model_trains_acts_and_round_trips_like_an_in_process_one() {
    // The fixtures library lives in the build folder, so ask for isolation explicitly.
    let file = built_plugin("libfixture_plugins.so");
    let local = load_plugin(&file).unwrap();
    let remote = load_plugin_as(&file, Isolation::Plugin).unwrap();
    let config = json!({"observation_dim": 2, "goal_dim": 1, "action_dim": 1});
    let f = |p: &augur::plugin_host::PluginLibrary| p.models.iter().find(|m| m.id == "fixture-linear").unwrap().clone();
    let mut a = ModelInstance::create(&f(&local), &config).unwrap();
    let mut b = ModelInstance::create(&f(&remote), &config).unwrap();
    assert!(b.is_isolated());
    let batch = vec![
        ("states".to_string(), Tensor::f32(vec![2, 1, 2], vec![0.5, -1.0, 0.25, 2.0])),
        ("goals".to_string(), Tensor::f32(vec![2, 1], vec![1.0, -1.0])),
        ("actions".to_string(), Tensor::f32(vec![2, 1, 1], vec![0.3, -0.7])),
    ];
    for _ in 0..5 {
        assert_eq!(a.train_step("policy", &batch).unwrap(), b.train_step("policy", &batch).unwrap());
    }
    let context = &batch[..2];
    assert_eq!(a.act(context, 2).unwrap(), b.act(context, 2).unwrap());
    assert_eq!(a.predict(context).unwrap(), b.predict(context).unwrap());
    let weights = b.save().unwrap();
    assert_eq!(weights, a.save().unwrap());
    let mut c = ModelInstance::create(&f(&remote), &config).unwrap();
    c.load(&weights).unwrap();
    assert_eq!(c.act(context, 2).unwrap(), a.act(context, 2).unwrap());
}

#[test]
fn a_train_step_without_a_loss_is_an_error_in_both_modes() {
    let file = built_plugin("libfixture_plugins.so");
    for mode in [Isolation::None, Isolation::Plugin] {
        let plugin = load_plugin_as(&file, mode).unwrap();
        let factory = plugin.models.iter().find(|m| m.id == "fixture-linear").unwrap();
        let config = json!({"observation_dim": 2, "goal_dim": 1, "action_dim": 1, "loss_metric": "mse"});
        let mut m = ModelInstance::create(factory, &config).unwrap();
        let batch = vec![
            ("states".to_string(), Tensor::f32(vec![1, 1, 2], vec![0.5, -1.0])),
            ("goals".to_string(), Tensor::f32(vec![1, 1], vec![1.0])),
            ("actions".to_string(), Tensor::f32(vec![1, 1, 1], vec![0.3])),
        ];
        let err = m.train_step("policy", &batch).unwrap_err();
        assert!(err.message.contains("fixture-linear.train_step reported no 'loss' metric"), "{mode}: {err}");
        assert!(err.message.contains("it reported: mse"), "{err}");
    }
}

#[test]
fn registry_defaults_isolate_only_plugins_outside_the_build_folder() {
    let dir = tempfile::tempdir().unwrap();
    let lib = compile_c_plugin(&[&c_example()], dir.path(), "libaugur_c_pointmass.so");
    let reg = Registry::from_files(&[lib, built_plugin("libaugur_env_mujoco_pointmass.so")]).unwrap();
    assert_eq!(reg.env("c-pointmass-v0").unwrap().isolation(), Isolation::Plugin);
    assert_eq!(reg.env("mujoco-pointmass-v0").unwrap().isolation(), Isolation::None);
}

const EVALUATE_IN_TRY: &str = r#"
let e = env("faulty-v0");
let m = model("gcbc", #{hidden: [8]});
try { evaluate(m, e, #{episodes: 1, quiet: true}); } catch (err) { print(`caught: ${err}`); }
"#;

fn only_summary(runs: &Path) -> serde_json::Value {
    let dirs: Vec<_> = std::fs::read_dir(runs).unwrap().flatten().collect();
    assert_eq!(dirs.len(), 1, "one run directory");
    serde_json::from_str(&std::fs::read_to_string(dirs[0].path().join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_run_that_a_fault_ends_is_marked_failed_or_left_running_with_its_pid() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = run_script(dir.path(), "segv_step3", &["--isolation", "plugin"], EVALUATE_IN_TRY);
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("caught: faulty-v0.step crashed (SIGSEGV)"), "{out}");
    let s = only_summary(&dir.path().join("runs"));
    assert_eq!(s["status"], "failed", "{s}");
    assert!(s["error"].as_str().unwrap().contains("faulty-v0.step crashed (SIGSEGV)"), "{s}");

    // In-process the process dies: the summary still says running, with the pid of a process that is gone.
    let dir = tempfile::tempdir().unwrap();
    let (code, _, err) = run_script(dir.path(), "segv_step3", &["--isolation", "none"], EVALUATE_IN_TRY);
    assert_eq!(code, Some(augur::plugin_host::fatal::PLUGIN_CRASH_EXIT), "{err}");
    let s = only_summary(&dir.path().join("runs"));
    assert_eq!(s["status"], "running", "{s}");
    let pid = s["pid"].as_u64().unwrap();
    assert!(!Path::new(&format!("/proc/{pid}")).exists(), "pid {pid} is gone");
}

#[test]
fn the_validator_keeps_passed_rows_and_names_the_check_and_call_a_crash_interrupted() {
    let dir = tempfile::tempdir().unwrap();
    faulty_plugin(dir.path());
    // A bare file name means the file in the current folder.
    let out = augur()
        .current_dir(dir.path())
        .env("AUGUR_FAULT", "segv_step3")
        .args(["plugins", "validate", "libaugur_faulty.so"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.lines().any(|l| l.contains("PASS") && l.contains("reset fills a finite observation")), "{text}");
    // (The fixture's spec keeps the example's id, so that check fails too.)
    assert!(text.lines().any(|l| l.contains("FAIL") && l.contains("spec id is the factory id")), "{text}");
    let crash = text.lines().find(|l| l.contains("FAIL") && l.contains("steps")).unwrap_or_else(|| panic!("{text}"));
    assert!(crash.contains("steps give finite outputs") && crash.contains("SIGSEGV"), "{crash}");
    assert!(crash.contains("during step"), "{crash}");
    // In-process, the rows that finished are printed before the crash ends the process.
    let out = augur()
        .current_dir(dir.path())
        .env("AUGUR_FAULT", "segv_step3")
        .args(["plugins", "validate", "--in-process", "libaugur_faulty.so"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(augur::plugin_host::fatal::PLUGIN_CRASH_EXIT), "{text}");
    assert!(text.lines().any(|l| l.contains("PASS") && l.contains("create + spec")), "{text}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("during step"));
}

#[test]
fn an_isolated_model_that_segfaults_in_train_step_is_an_error_and_a_new_one_trains() {
    let file = built_plugin("libfixture_plugins.so");
    let plugin = load_plugin_as(&file, Isolation::Plugin).unwrap();
    let factory = plugin.models.iter().find(|m| m.id == "fixture-linear").unwrap();
    let config = json!({"observation_dim": 2, "goal_dim": 1, "action_dim": 1, "crash_at_step": 3});
    let mut m = ModelInstance::create(factory, &config).unwrap();
    let batch = vec![
        ("states".to_string(), Tensor::f32(vec![1, 1, 2], vec![0.5, -1.0])),
        ("goals".to_string(), Tensor::f32(vec![1, 1], vec![1.0])),
        ("actions".to_string(), Tensor::f32(vec![1, 1, 1], vec![0.3])),
    ];
    m.train_step("policy", &batch).unwrap();
    m.train_step("policy", &batch).unwrap();
    let err = m.train_step("policy", &batch).unwrap_err();
    assert!(err.is_panic() && m.is_unusable(), "{err}");
    let text = err.to_string();
    assert!(
        text.contains("fixture-linear.train_step crashed (SIGSEGV) in libfixture_plugins.so at train step 3"),
        "{text}"
    );
    assert!(text.contains("crashing at train step 3"), "its last words: {text}");
    // The plugin file's process is restarted for the next instance.
    let mut fresh =
        ModelInstance::create(factory, &json!({"observation_dim": 2, "goal_dim": 1, "action_dim": 1})).unwrap();
    for _ in 0..4 {
        fresh.train_step("policy", &batch).unwrap();
    }
}

#[test]
fn a_plugin_that_calls_exit_is_named_in_both_modes() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = run_script(dir.path(), "exit_step", &["--isolation", "plugin"], STEP_IN_TRY);
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("caught: faulty-v0.step exited with status 3 in libaugur_faulty.so"), "{out}");
    let (code, _, err) = run_script(dir.path(), "exit_step", &["--isolation", "none"], STEP_IN_TRY);
    assert_eq!(code, Some(augur::plugin_host::fatal::PLUGIN_CRASH_EXIT), "{err}");
    assert!(err.contains("the plugin called exit() in env 'faulty-v0'") && err.contains("during step"), "{err}");
}

#[test]
fn an_isolated_plugin_that_prints_to_stdout_never_blocks() {
    // 3000 steps × ~260 bytes is far more than a pipe holds.
    let dir = tempfile::tempdir().unwrap();
    let script = r#"let e = env("faulty-v0"); e.reset(1); for i in 0..3000 { let s = e.step([0.1, 0.0]); if s.terminated || s.truncated { e.reset(i); } } print("stepped");"#;
    let start = std::time::Instant::now();
    let (code, out, err) = run_script(dir.path(), "chatty", &["--isolation", "plugin", "--watchdog", "20"], script);
    assert_eq!(code, Some(0), "{out}\n{}", &err[err.len().saturating_sub(500)..]);
    assert!(out.contains("stepped"), "{out}");
    // What it printed went to stderr, not into the host's stdout.
    assert!(!out.contains("a long line to fill a pipe") && err.contains("a long line to fill a pipe"));
    assert!(start.elapsed().as_secs() < 20);
}

#[test]
fn an_env_that_ignores_the_rollout_goal_is_refused_by_evaluate_and_rollout() {
    let dir = tempfile::tempdir().unwrap();
    let script = r#"
let e = env("faulty-v0");
let m = model("gcbc", #{hidden: [8]});
try { evaluate(m, e, #{episodes: 1, goal: goal_xy(0.5, 0.5), quiet: true}); } catch (err) { print(`evaluate: ${err}`); }
try { rollout(m, e, #{goal: goal_xy(0.5, 0.5)}); } catch (err) { print(`rollout: ${err}`); }
"#;
    let (code, out, err) = run_script(dir.path(), "ignore_goal", &[], script);
    assert_eq!(code, Some(0), "{out}\n{err}");
    for call in ["evaluate", "rollout"] {
        assert!(
            out.lines().any(|l| l.starts_with(call) && l.contains("ignored the reset option goal [0.5, 0.5]")),
            "{call}: {out}"
        );
    }
    // Without the fault the same goal is taken.
    let (code, out, err) = run_script(dir.path(), "", &[], &script.replace("print(`rollout", "print(`rollout-failed"));
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(!out.contains("ignored the reset option goal"), "{out}");
}

#[test]
fn a_plugin_whose_entry_point_crashes_is_named_and_isolated_it_is_one_warning() {
    let dir = tempfile::tempdir().unwrap();
    let lib = faulty_plugin(dir.path());
    let out = augur()
        .env("AUGUR_FAULT", "segv_entry")
        .args(["--isolation", "none", "--plugin"])
        .arg(&lib)
        .arg("plugins")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(augur::plugin_host::fatal::PLUGIN_CRASH_EXIT), "{err}");
    assert!(
        err.contains("SIGSEGV in plugin file") && err.contains("libaugur_faulty.so during augur_plugin_entry"),
        "{err}"
    );
    // On the plugin path (isolated by default) the rest still lists.
    let out =
        augur().env("AUGUR_FAULT", "segv_entry").env("AUGUR_PLUGIN_PATH", dir.path()).arg("plugins").output().unwrap();
    let (stdout, err) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success() && stdout.contains("pcdt"), "{stdout}\n{err}");
    assert!(err.contains("libaugur_faulty.so: loading it crashed its process (SIGSEGV)"), "{err}");
}

/// A demonstrator breaking its contract fails the validator's check, naming what is wrong; one
/// that segfaults under isolation ends `augur collect` with an error naming the demonstrator,
/// the call and the moment, and leaves no file behind.
#[test]
fn faulty_demonstrators_are_caught_by_the_validator_and_contained_by_isolation() {
    let dir = tempfile::tempdir().unwrap();
    let lib = faulty_plugin(dir.path());
    let out = augur().env("AUGUR_FAULT", "demo_undeclared").args(["plugins", "validate"]).arg(&lib).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let row = text.lines().find(|l| l.contains("demonstrator plans")).unwrap_or_else(|| panic!("{text}"));
    assert!(row.contains("FAIL") && row.contains("reset option 'speed' is not declared"), "{row}");

    let file = dir.path().join("d.hdf5");
    let out = augur()
        .env("AUGUR_FAULT", "demo_segv")
        .args(["--isolation", "plugin", "--plugin"])
        .arg(&lib)
        .args(["collect", "faulty-v0", "--episodes", "2", "--out"])
        .arg(&file)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("faulty-v0 demonstrator.act crashed (SIGSEGV) in libaugur_faulty.so at episode 0 step 2"),
        "{err}"
    );
    assert!(err.contains("about to dereference a null pointer"), "its last words: {err}");
    assert!(!file.exists());
}
