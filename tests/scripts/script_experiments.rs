//! The scripts shipped in scripts/: every one compiles in a session (strict variables, the
//! sandbox's settings), and the paper-experiment scripts run end to end on the shipped datasets
//! in their smoke size (the scripts shrink every run to a few steps when `AUGUR_SMOKE` is
//! defined in the session's scope).

use crate::support;

use std::path::PathBuf;

type T = support::script::ScriptSession;

fn session() -> T {
    let plugins = [
        "libaugur_env_antmaze.so",
        "libaugur_env_kitchen.so",
        "libaugur_env_sawyer.so",
        "libaugur_env_mujoco_pointmass.so",
        "libaugur_model_pcdt.so",
        "libaugur_model_baselines.so",
    ];
    support::script::script_session(&plugins, None, Some(support::repo_root().join("datasets")))
}

fn script(name: &str) -> PathBuf {
    support::repo_root().join("scripts").join(name)
}

/// Compiles `src` in the session without running it: a leading `return;` on the first line
/// (so line numbers stay those of the file) ends the script before its first statement.
fn compile_only(t: &mut T, name: &str, src: &str) -> Result<(), augur::scripting::ScriptError> {
    t.s.run_source(name, &format!("return; {src}")).map(|_| ())
}

/// Runs a shipped script in its smoke size; returns what it printed.
fn smoke_run(name: &str) -> (T, String) {
    let mut t = session();
    let _ = t.s.eval_line("const AUGUR_SMOKE = true;").unwrap();
    let _ = t.s.run_file(&script(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    let printed = t.printed();
    (t, printed)
}

fn count(t: &T, kind: &str) -> usize {
    t.s.runs().iter().filter(|r| r.kind == kind).count()
}

/// The rows of the last table whose header starts with `first_col` (cells split on 2+ spaces).
fn table_rows(printed: &str, first_col: &str) -> Vec<Vec<String>> {
    let lines: Vec<&str> = printed.lines().collect();
    let start = lines
        .iter()
        .rposition(|l| l.split_whitespace().next() == Some(first_col))
        .unwrap_or_else(|| panic!("no table with column {first_col}:\n{printed}"));
    lines[start + 2..]
        .iter()
        .take_while(|l| !l.trim().is_empty() && !l.starts_with("paper") && !l.starts_with("The paper"))
        .map(|l| l.split("  ").map(str::trim).filter(|c| !c.is_empty()).map(str::to_string).collect())
        .collect()
}

#[test]
fn every_shipped_script_compiles() {
    let mut names: Vec<String> = std::fs::read_dir(support::repo_root().join("scripts"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".rhai"))
        .collect();
    names.sort();
    for want in [
        "ablation_dropout.rhai",
        "ablation_future_length.rhai",
        "ablation_layers.rhai",
        "masks.rhai",
        "sawyer_quick.rhai",
        "table1.rhai",
        "tutorial.rhai",
    ] {
        assert!(names.iter().any(|n| n == want), "scripts/{want} is missing: {names:?}");
    }
    for name in &names {
        let mut t = session();
        let src = std::fs::read_to_string(script(name)).unwrap();
        compile_only(&mut t, name, &src).unwrap_or_else(|e| panic!("scripts/{name} does not compile:\n{e}"));
        assert!(t.s.runs().is_empty(), "{name}: compiling must not run anything");
        assert!(t.printed().is_empty(), "{name}: compiling must not print:\n{}", t.printed());
    }
    // The check does catch broken scripts, at the file's own line numbers: a syntax error and
    // (strict variables) a misspelt variable.
    let mut t = session();
    let err = compile_only(&mut t, "bad.rhai", "let a = 1;\nlet b = a +;\n").unwrap_err();
    assert_eq!(err.line, Some(2), "{err}");
    let err = compile_only(&mut t, "typo.rhai", "let full = false;\n\nif ful { print(1); }\n").unwrap_err();
    assert_eq!(err.line, Some(3), "{err}");
    assert!(err.message.contains("ful"), "{err}");
    // Without the smoke constant the scripts run at their own (quick or full) size.
    assert!(!t.s.eval_line("is_def_var(\"AUGUR_SMOKE\")").unwrap().as_bool().unwrap());
}

#[test]
fn the_future_length_ablation_runs_end_to_end() {
    let (t, printed) = smoke_run("ablation_future_length.rhai");
    // One PCDT per L (both stages in one train run), each evaluated.
    assert_eq!(count(&t, "train"), 6, "{}", t.s.summary_table());
    assert_eq!(count(&t, "evaluate"), 6, "{}", t.s.summary_table());
    assert!(printed.contains("Future length L: D4RL normalised score"), "{printed}");
    let rows = table_rows(&printed, "L");
    let ls: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(ls, ["0", "10", "30", "50", "100", "150"], "{printed}");
    for r in &rows {
        assert_eq!(r.len(), 2, "one dataset column (antmaze-umaze small): {r:?}");
        assert!(r[1].contains('±'), "{r:?}");
    }
    // Every run wrote its directory with a summary.
    for run in t.s.runs() {
        assert!(run.dir.join("summary.json").is_file(), "{}", run.dir.display());
    }
}

#[test]
fn the_layers_ablation_runs_end_to_end() {
    let (t, printed) = smoke_run("ablation_layers.rhai");
    assert_eq!(count(&t, "train"), 7, "{}", t.s.summary_table());
    assert_eq!(count(&t, "evaluate"), 7, "{}", t.s.summary_table());
    assert!(printed.contains("Policy layers N:"), "{printed}");
    // The paper's Table II is printed for reference in quick mode (the last table).
    assert!(printed.contains("The paper's Table II"), "{printed}");
    let paper = table_rows(&printed, "N");
    assert_eq!(paper.len(), 7, "{printed}");
    assert_eq!(
        paper[3],
        ["4", "74.8±6.2", "72.4±6.5", "70.1±5.1"],
        "N = 4 row (large-play, medium-diverse, kitchen-mixed)"
    );
    // The model really has N layers: the last train run's config.
    let last_train = t.s.runs().iter().rfind(|r| r.kind == "train").unwrap().dir.clone();
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(last_train.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["model"]["config"]["policy_layers"], 7, "{run}");
}

#[test]
fn the_dropout_ablation_runs_end_to_end() {
    let (t, printed) = smoke_run("ablation_dropout.rhai");
    assert_eq!(count(&t, "train"), 6, "{}", t.s.summary_table());
    assert_eq!(count(&t, "evaluate"), 6, "{}", t.s.summary_table());
    assert!(printed.contains("Policy dropout p_drop:"), "{printed}");
    let ours = table_rows(&printed[..printed.find("The paper's Table II").unwrap()], "p_drop");
    let ps: Vec<&str> = ours.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(ps, ["0.00", "0.05", "0.10", "0.15", "0.20", "0.25"], "{printed}");
    let last_train = t.s.runs().iter().rfind(|r| r.kind == "train").unwrap().dir.clone();
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(last_train.join("run.json")).unwrap()).unwrap();
    let p = run["model"]["config"]["policy_dropout"].as_f64().unwrap();
    assert!((p - 0.25).abs() < 1e-6, "{run}");
}

#[test]
fn table1_runs_every_method_on_both_small_datasets() {
    let (t, printed) = smoke_run("table1.rhai");
    // 2 datasets × 6 methods, WT in two train() calls (waypoint, then policy).
    assert_eq!(count(&t, "evaluate"), 12, "{}", t.s.summary_table());
    assert_eq!(count(&t, "train"), 14, "{}", t.s.summary_table());
    assert!(!printed.contains("skipping"), "{printed}");
    let rows = table_rows(&printed, "dataset");
    let names: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(
        names,
        ["antmaze-umaze-v2", "antmaze average", "kitchen-mixed-v0", "kitchen average", "overall average"],
        "{printed}"
    );
    // Ours beside the paper's numbers, one column per method (PCDT, DT_R, DT_G, WT, GCBC, BC).
    assert_eq!(rows[0].len(), 7, "{:?}", rows[0]);
    assert!(rows[0][1].ends_with("(70.8±3.9)") && rows[2][1].ends_with("(75.6±4.7)"), "{printed}");
    assert!(rows[4][4].ends_with("(68.1)"), "WT overall average: {printed}");
}

#[test]
fn sawyer_quick_compares_the_three_methods() {
    let (t, printed) = smoke_run("sawyer_quick.rhai");
    assert_eq!(count(&t, "evaluate"), 4, "{}", t.s.summary_table());
    let rows = table_rows(&printed, "method");
    let names: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(names, ["PCDT", "PCDT (raw states)", "DT_G", "DT_R"], "{printed}");
    assert!(rows.iter().all(|r| r[1].contains('±') && r[2].contains('±')), "{printed}");
}

#[test]
fn collect_writes_a_dataset_that_scripts_can_train_on() {
    let mut t = session();
    let out = t.dir.path().join("sawyer-small.hdf5");
    let src = format!(
        "let ds = collect(\"sawyer-reach-v0\", #{{ episodes: 3, seed: 1, out: \"{}\", quiet: true }});\n[ds.episodes, ds.transitions, ds.env]",
        out.display()
    );
    let v = t.s.eval_line(&src).unwrap().into_array().unwrap();
    assert_eq!(v[0].as_int().unwrap(), 3);
    assert_eq!(v[1].as_int().unwrap(), 60, "3 Sawyer episodes of 20 steps");
    assert_eq!(v[2].clone().into_string().unwrap(), "sawyer-reach-v0");
    // The file is the same as a fresh load of it, and the same seed writes the same bytes.
    assert_eq!(
        t.s.eval_line(&format!("dataset(\"{}\", #{{ env: \"sawyer-reach-v0\" }}).transitions", out.display()))
            .unwrap()
            .as_int()
            .unwrap(),
        60
    );
    let first = std::fs::read(&out).unwrap();
    let err = t
        .s
        .eval_line(&format!("collect(\"sawyer-reach-v0\", #{{ episodes: 3, seed: 1, out: \"{}\" }})", out.display()))
        .unwrap_err();
    assert!(err.message.contains("already exists") && err.message.contains("force: true"), "{err}");
    let _ =
        t.s.eval_line(&format!(
            "collect(\"sawyer-reach-v0\", #{{ episodes: 3, seed: 1, out: \"{}\", force: true, quiet: true }})",
            out.display()
        ))
        .unwrap();
    assert_eq!(std::fs::read(&out).unwrap(), first);
    // Options are typo-checked; episodes and steps exclude each other.
    let err = t.s.eval_line("collect(\"sawyer-reach-v0\", #{ episode: 3, out: \"x.hdf5\" })").unwrap_err();
    assert!(
        err.message.contains("unknown collect option 'episode'") && err.message.contains("did you mean 'episodes'"),
        "{err}"
    );
    let err = t.s.eval_line("collect(\"sawyer-reach-v0\", #{ episodes: 3, steps: 10, out: \"x.hdf5\" })").unwrap_err();
    assert!(err.message.contains("either episodes or steps"), "{err}");
    let err = t.s.eval_line("collect(\"sawyer-reach-v0\", #{ episodes: 3 })").unwrap_err();
    assert!(err.message.contains("needs an output file"), "{err}");
    assert!(t.s.completions("coll").contains(&"collect".to_string()));
}

/// Reads a checkpoint a smoke run saved under runs_dir()/pretrained and checks it is for `env`
/// and records the evaluation of `episodes` episodes it was saved after.
fn saved_pretrained(
    t: &mut T,
    printed: &str,
    file: &str,
    env: &str,
    episodes: usize,
) -> augur::checkpoint::CheckpointHeader {
    let runs = t.s.eval_line("runs_dir()").unwrap().into_string().unwrap();
    let path = std::path::Path::new(&runs).join("pretrained").join(file);
    let (h, _) = augur::checkpoint::read(&path).unwrap_or_else(|e| panic!("{e}\n{printed}"));
    assert_eq!(h.env_id, env);
    let e = h.evaluation.as_ref().unwrap_or_else(|| panic!("{file} records no evaluation"));
    assert_eq!((e.env_id.as_str(), e.episodes, e.training_step), (env, episodes, h.training_step));
    h
}

#[test]
fn pretrain_saves_checkpoints_that_record_their_evaluation() {
    let (mut t, printed) = smoke_run("pretrain.rhai");
    assert_eq!(count(&t, "evaluate"), 2, "{}", t.s.summary_table());
    for (file, env) in
        [("pcdt-sawyer-reach-v0.augur", "sawyer-reach-v0"), ("pcdt-antmaze-umaze-v2.augur", "antmaze-umaze-v2")]
    {
        let h = saved_pretrained(&mut t, &printed, file, env, 2);
        assert!(printed.contains(&format!("{env}: success")), "{printed}");
        // AntMaze goals are full states: the checkpoint carries the data state they are written into.
        assert_eq!(h.goal_template.map(|g| g.len()), if env.starts_with("antmaze") { Some(29) } else { Some(6) });
    }
}

#[test]
fn pretrain_kitchen_saves_the_mixture_recipe_with_its_evaluation() {
    let (mut t, printed) = smoke_run("pretrain_kitchen.rhai");
    // Two phases trained, one evaluation.
    assert_eq!((count(&t, "train"), count(&t, "evaluate")), (2, 1), "{}", t.s.summary_table());
    let h = saved_pretrained(&mut t, &printed, "pcdt-kitchen-mixed-v0.augur", "kitchen-mixed-v0", 1);
    assert_eq!(h.config["action_head"], "mixture", "{}", h.config);
    assert_eq!(h.config["policy_ema"], 0.999, "{}", h.config);
    assert!(h.normalization.is_some(), "a mean/std model saves its statistics");
    assert!(printed.contains("kitchen-mixed-v0: score"), "{printed}");
}
