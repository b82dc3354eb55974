//! `augur plot RUN_DIR` on synthetic run directories written here: the PNGs, the notes for
//! missing optional parts, and the errors.

use augur::plot::chart::PALETTE;
use augur::plot::maze::{SUCCESS, WALL};
use augur::plot::{PlotOptions, Rgb, Source, plot_run};
use augur::runs::tfevents::EventWriter;
use std::collections::HashSet;
use std::path::Path;
use std::process::Command;

fn augur() -> Command {
    Command::new(env!("CARGO_BIN_EXE_augur"))
}

const UMAZE: [&str; 5] = ["#####", "#R..#", "###.#", "#E..#", "#####"];

fn write_metrics(dir: &Path) {
    let mut csv = String::from("step,wall_time,tag,value\n");
    for s in 1..=60 {
        csv += &format!("{s},{}.5,encoder/loss,{}\n", 1_700_000_000 + s, 2.0 / s as f64);
        csv += &format!("{s},{}.5,policy/action_loss,{}\n", 1_700_000_000 + s, 1.0 / (s as f64).sqrt());
        csv += &format!("{s},{}.5,policy/lr,0.0001\n", 1_700_000_000 + s);
    }
    for (s, v) in [(20, 10.0), (40, 45.0), (60, 80.0)] {
        csv += &format!("{s},1700000100.0,eval/score,{v}\n{s},1700000100.0,eval/score_std,5\n");
    }
    std::fs::write(dir.join("metrics.csv"), csv).unwrap();
}

fn env_spec() -> serde_json::Value {
    serde_json::json!({
        "id": "antmaze-umaze-v2",
        "success": {"kind": "goal_distance", "threshold": 0.5, "score": "success rate x 100"},
        "position_indices": [0, 1],
        "extra": {"maze": UMAZE, "cell_size": 4.0, "reset_cell": [1, 1], "goal_cells": [[3, 1]]}
    })
}

/// Three episodes over the U-maze: two reach the goal at (0, 8), one stays in the first corridor.
fn write_episodes(dir: &Path, with_paths: bool) {
    let good: Vec<[f64; 2]> = (0..=8)
        .map(|k| [k as f64, 0.0])
        .chain((1..=8).map(|k| [8.0, k as f64]))
        .chain((1..=8).map(|k| [8.0 - k as f64, 8.0]))
        .collect();
    let bad: Vec<[f64; 2]> = (0..30).map(|k| [(k % 8) as f64, 0.3]).collect();
    let ep = |i: usize, ok: bool, path: &Vec<[f64; 2]>| {
        let mut e = serde_json::json!({"episode": i, "seed": i, "success": ok, "return": if ok {1.0} else {0.0},
            "length": path.len(), "score": if ok {100.0} else {0.0}, "goal": [0.0, 8.0]});
        if with_paths {
            e["path"] = serde_json::json!(path);
        }
        e
    };
    let eps = serde_json::json!([ep(0, true, &good), ep(1, false, &bad), ep(2, true, &good)]);
    std::fs::create_dir_all(dir.join("eval")).unwrap();
    std::fs::write(dir.join("eval/episodes.json"), serde_json::to_string_pretty(&eps).unwrap()).unwrap();
    std::fs::write(
        dir.join("run.json"),
        serde_json::to_string_pretty(&serde_json::json!({"name": "t", "env_spec": env_spec()})).unwrap(),
    )
    .unwrap();
}

fn decode(path: &Path) -> (u32, u32, HashSet<Rgb>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let colors = buf[..info.buffer_size()].chunks(3).map(|p| Rgb(p[0], p[1], p[2])).collect();
    (info.width, info.height, colors)
}

fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    text
}

#[test]
fn plot_writes_the_three_pngs_of_an_antmaze_run() {
    let run = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    write_metrics(run.path());
    write_episodes(run.path(), true);
    let text = run_ok(augur().arg("plot").arg(run.path()).arg("--out").arg(out.path()));
    for name in ["loss_curves.png", "eval_scores.png", "trajectories.png"] {
        assert!(text.contains(&format!("wrote {}", out.path().join(name).display())), "{name}:\n{text}");
    }
    let (w, h, loss) = decode(&out.path().join("loss_curves.png"));
    assert_eq!((w, h), (800, 500));
    // Two loss tags: the first two palette colours; policy/lr is not a loss.
    assert!(loss.contains(&PALETTE[0]) && loss.contains(&PALETTE[1]) && !loss.contains(&PALETTE[2]));
    let (_, _, evals) = decode(&out.path().join("eval_scores.png"));
    assert!(evals.contains(&PALETTE[0]) && !evals.contains(&PALETTE[1]), "eval/score only, not eval/score_std");
    let (w, h, traj) = decode(&out.path().join("trajectories.png"));
    assert_eq!((w, h), (1400, 660));
    assert!(traj.contains(&WALL) && traj.contains(&Rgb::BLACK));
    assert!(traj.iter().any(|c| c.2 > 150 && c.0 < 120), "blue-ish success paths: {}", traj.contains(&SUCCESS));
    assert!(!text.contains("note:"), "nothing missing:\n{text}");
}

#[test]
fn format_svg_writes_the_three_figures_as_svg() {
    let run = tempfile::tempdir().unwrap();
    write_metrics(run.path());
    write_episodes(run.path(), true);
    let text = run_ok(augur().arg("plot").arg(run.path()).args(["--format", "svg"]));
    for name in ["loss_curves.svg", "eval_scores.svg", "trajectories.svg"] {
        let path = run.path().join("plots").join(name);
        assert!(text.contains(&format!("wrote {}", path.display())), "{name}:\n{text}");
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{name}");
        assert!(svg.contains("xmlns=\"http://www.w3.org/2000/svg\""), "{name}");
        assert_eq!(svg.matches("<text").count(), svg.matches("</text>").count(), "{name}: balanced text elements");
    }
    let eval = std::fs::read_to_string(run.path().join("plots/eval_scores.svg")).unwrap();
    assert!(eval.contains("eval/score (± std)") && eval.contains("<polygon"), "the score with its ± std band");
    assert!(!run.path().join("plots/loss_curves.png").exists());
    let bad = augur().arg("plot").arg(run.path()).args(["--format", "pdf"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("possible values: png, svg"));
}

#[test]
fn default_out_dir_and_missing_optional_parts_are_noted() {
    let run = tempfile::tempdir().unwrap();
    write_metrics(run.path());
    let text = run_ok(augur().arg("plot").arg(run.path()));
    assert!(run.path().join("plots/loss_curves.png").is_file() && run.path().join("plots/eval_scores.png").is_file());
    assert!(!run.path().join("plots/trajectories.png").exists());
    assert!(text.contains("note: no eval/episodes.json"), "{text}");

    // Episodes without paths: no trajectories, with a note saying why.
    write_episodes(run.path(), false);
    let r = plot_run(run.path(), &PlotOptions::default()).unwrap();
    assert_eq!(r.written.len(), 2);
    assert!(r.notes.iter().any(|n| n.contains("no per-step \"path\"")), "{:?}", r.notes);

    // The spec nested as run.json's "env": {"spec": ...} is found too; eval/episodes.json in
    // runs::eval's shape (goal and path entries as float arrays, extra fields) plots.
    write_episodes(run.path(), true);
    std::fs::write(
        run.path().join("run.json"),
        serde_json::to_string(
            &serde_json::json!({"kind": "evaluate", "env": {"id": "antmaze-umaze-v2", "spec": env_spec()}}),
        )
        .unwrap(),
    )
    .unwrap();
    let eps = serde_json::json!([{"seed_group": 0, "episode": 0, "seed": 3, "success": false, "return": 0.0, "length": 3,
        "score": 0.0, "final_distance": 7.5, "min_distance": 7.5, "goal": [0.5, 8.25], "path": [[0.0, 0.0, 0.7], [1.0, 0.1, 0.7], [2.0, 0.2, 0.7]]}]);
    std::fs::write(run.path().join("eval/episodes.json"), eps.to_string()).unwrap();
    let r = plot_run(run.path(), &PlotOptions::default()).unwrap();
    assert!(r.written.iter().any(|p| p.ends_with("trajectories.png")), "{r:?}");

    // No maze in the spec (a non-maze env): noted.
    std::fs::write(run.path().join("run.json"), r#"{"env_spec": {"id": "kitchen-mixed-v0", "extra": {}}}"#).unwrap();
    write_episodes(run.path(), true);
    std::fs::write(run.path().join("run.json"), r#"{"env_spec": {"id": "kitchen-mixed-v0", "extra": {}}}"#).unwrap();
    let r = plot_run(run.path(), &PlotOptions::default()).unwrap();
    assert!(r.notes.iter().any(|n| n.contains("extra.maze")), "{:?}", r.notes);
}

#[test]
fn an_events_only_run_plots_from_the_event_files() {
    let run = tempfile::tempdir().unwrap();
    let mut w = EventWriter::create(run.path()).unwrap();
    for s in 1..=20 {
        w.scalar("policy/loss", s, 1.0 / s as f32).unwrap();
    }
    w.scalar("eval/score", 20, 50.0).unwrap();
    w.flush().unwrap();
    let r = plot_run(run.path(), &PlotOptions { log_y: true, ..Default::default() }).unwrap();
    assert!(r.notes.iter().any(|n| n.contains("read the TensorBoard event files")), "{:?}", r.notes);
    let (_, _, loss) = decode(&run.path().join("plots/loss_curves.png"));
    assert!(loss.contains(&PALETTE[0]));
    assert!(run.path().join("plots/eval_scores.png").is_file());
    // --source csv without a CSV is an error naming the file.
    let e = plot_run(run.path(), &PlotOptions { source: Source::Csv, ..Default::default() }).unwrap_err();
    assert!(e.to_string().contains("metrics.csv") && e.to_string().contains("cannot read"), "{e}");
}

#[test]
fn errors_name_the_run_dir_the_file_and_the_line() {
    let out = augur().args(["plot", "/nonexistent/run/dir"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/run/dir") && err.contains("does not exist"), "{err}");

    let run = tempfile::tempdir().unwrap();
    let csv = run.path().join("metrics.csv");
    std::fs::write(
        &csv,
        "step,wall_time,tag,value\n1,0.5,policy/loss,0.9\n\n2,0.6,policy/loss,0.8\nx,0.7,policy/loss,0.7\n",
    )
    .unwrap();
    let out = augur().arg("plot").arg(run.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("{} line 5", csv.display())) && err.contains("step \"x\" is not an integer"),
        "{err}"
    );

    std::fs::write(&csv, "step,wall_time,tag,value\n1,0.5,policy/loss\n").unwrap();
    let e = plot_run(run.path(), &PlotOptions::default()).unwrap_err();
    assert_eq!(e.line, Some(2));
    assert!(e.message.contains("expected 4 fields, found 3"), "{e}");

    std::fs::write(&csv, "step,wall_time,tag,value\n1,0.5,\"a, quoted\"\"tag\"\"\",abc\n").unwrap();
    let e = plot_run(run.path(), &PlotOptions::default()).unwrap_err();
    assert_eq!((e.line, e.message.as_str()), (Some(2), "value \"abc\" is not a number"));

    std::fs::write(&csv, "time,name,val\n").unwrap();
    let e = plot_run(run.path(), &PlotOptions::default()).unwrap_err();
    assert!(e.line == Some(1) && e.message.contains("expected the header"), "{e}");

    std::fs::write(&csv, "step,wall_time,tag,value\n1,0.5,\"a,b\",1.5\n").unwrap();
    std::fs::create_dir_all(run.path().join("eval")).unwrap();
    std::fs::write(run.path().join("eval/episodes.json"), "[{\"episode\": 0,\n \"path\": [[1, 2], [3]]}]").unwrap();
    let e = plot_run(run.path(), &PlotOptions::default()).unwrap_err();
    assert!(e.to_string().contains("episodes.json") && e.message.contains("path[1] is not [x, y]"), "{e}");
    std::fs::write(run.path().join("eval/episodes.json"), "[{\"episode\": 0,\n oops}]").unwrap();
    let e = plot_run(run.path(), &PlotOptions::default()).unwrap_err();
    assert!(e.line == Some(2) && e.message.contains("invalid JSON"), "{e}");

    let empty = tempfile::tempdir().unwrap();
    let e = plot_run(empty.path(), &PlotOptions::default()).unwrap_err();
    assert!(e.message.contains("nothing to plot"), "{e}");
}

/// The host binary links no env crate, so it needs no MuJoCo: a copy of it in a folder with no
/// vendored MuJoCo beside it (its runpath finds nothing) still plots a run and describes a
/// dataset, and the dynamic linker lists no libmujoco for it.
#[test]
fn plot_and_dataset_info_run_where_no_mujoco_is_present() {
    let dir = tempfile::tempdir().unwrap();
    let bin = dir.path().join("a/b/augur");
    std::fs::create_dir_all(bin.parent().unwrap()).unwrap();
    std::fs::copy(env!("CARGO_BIN_EXE_augur"), &bin).unwrap();
    assert!(!dir.path().join("plugins").exists());
    let isolated = |cmd: &mut Command| -> String {
        let home = dir.path().join("home");
        run_ok(
            cmd.env("HOME", &home)
                .env("XDG_CONFIG_HOME", home.join("config"))
                .env("XDG_DATA_HOME", home.join("data"))
                .env_remove("LD_LIBRARY_PATH")
                .env_remove("AUGUR_PLUGIN_PATH"),
        )
    };
    let run = dir.path().join("run");
    std::fs::create_dir_all(&run).unwrap();
    write_metrics(&run);
    let text = isolated(Command::new(&bin).arg("plot").arg(&run).arg("--out").arg(dir.path().join("figs")));
    assert!(text.contains("loss_curves.png"), "{text}");
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/sawyer-reach-v0.hdf5");
    let text = isolated(Command::new(&bin).args(["dataset", "info"]).arg(&data));
    assert!(text.contains("2400") && text.contains("120"), "{text}");
    if let Ok(out) = Command::new("ldd").arg(&bin).output() {
        let libs = String::from_utf8_lossy(&out.stdout);
        assert!(!libs.contains("mujoco"), "the host binary needs libmujoco:\n{libs}");
    }
}
