//! Reading a run directory and writing its plots (see the module docs of [`super`] for the
//! file formats).

use super::chart::{LineChart, PALETTE, Rgb, Series};
use super::maze::{FAILURE, MazeGrid, SUCCESS, Trajectory};
use super::output::{self, Figure, Format};
use crate::runs::tfevents;
use serde_json::Value;
use std::fmt;
use std::path::{Path, PathBuf};

/// A plotting error: the file, the line (for CSV), and what was wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotError {
    pub path: PathBuf,
    pub line: Option<usize>,
    pub message: String,
}

impl PlotError {
    pub fn new(path: &Path, line: Option<usize>, message: impl Into<String>) -> Self {
        Self { path: path.to_path_buf(), line, message: message.into() }
    }
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{} line {l}: {}", self.path.display(), self.message),
            None => write!(f, "{}: {}", self.path.display(), self.message),
        }
    }
}

impl std::error::Error for PlotError {}

/// One logged scalar.
#[derive(Clone, Debug, PartialEq)]
pub struct Scalar {
    pub step: i64,
    pub tag: String,
    pub value: f64,
}

/// Reads a long-format metrics CSV (`step,wall_time,tag,value`; the header names the columns, in
/// any order, `wall_time` optional) with the `csv` crate. Blank lines are skipped; any other
/// malformed line is an error naming the file and the 1-based line number.
pub fn load_metrics_csv(path: &Path) -> Result<Vec<Scalar>, PlotError> {
    let text = std::fs::read_to_string(path).map_err(|e| PlotError::new(path, None, format!("cannot read: {e}")))?;
    let mut rdr = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(text.as_bytes());
    let line_of = |e: &csv::Error| e.position().map(|p| p.line() as usize);
    let header = rdr.headers().map_err(|e| PlotError::new(path, line_of(&e), csv_message(&e)))?.clone();
    if header.is_empty() || header.iter().all(str::is_empty) {
        return Err(PlotError::new(path, None, "empty file (expected the header step,wall_time,tag,value)"));
    }
    let cols: Vec<String> = header.iter().map(str::to_ascii_lowercase).collect();
    let find = |name: &str| cols.iter().position(|c| c == name);
    let header_line = header.position().map(|p| p.line() as usize);
    let (Some(is), Some(it), Some(iv)) = (find("step"), find("tag"), find("value")) else {
        return Err(PlotError::new(
            path,
            header_line,
            format!("expected the header step,wall_time,tag,value, found {:?}", cols.join(",")),
        ));
    };
    let mut out = Vec::new();
    for record in rdr.records() {
        let f = record.map_err(|e| PlotError::new(path, line_of(&e), csv_message(&e)))?;
        let at = f.position().map(|p| p.line() as usize);
        let step_s = &f[is];
        let step = step_s
            .parse::<i64>()
            .ok()
            .or_else(|| step_s.parse::<f64>().ok().filter(|s| s.fract() == 0.0 && s.is_finite()).map(|s| s as i64))
            .ok_or_else(|| PlotError::new(path, at, format!("step {step_s:?} is not an integer")))?;
        let value_s = &f[iv];
        let value = value_s
            .parse::<f64>()
            .map_err(|_| PlotError::new(path, at, format!("value {value_s:?} is not a number")))?;
        let tag = f[it].to_string();
        if tag.is_empty() {
            return Err(PlotError::new(path, at, "empty tag"));
        }
        out.push(Scalar { step, tag, value });
    }
    Ok(out)
}

/// A csv error in words, without the position (the caller names the line).
fn csv_message(e: &csv::Error) -> String {
    match e.kind() {
        csv::ErrorKind::UnequalLengths { expected_len, len, .. } => {
            format!("expected {expected_len} fields, found {len}")
        }
        csv::ErrorKind::Utf8 { .. } => "the line is not valid UTF-8".into(),
        _ => e.to_string(),
    }
}

/// Reads every `events.out.tfevents.*` file in `dir` (in name order).
pub fn load_event_scalars(dir: &Path) -> Result<Vec<Scalar>, PlotError> {
    let files = tfevents::event_files(dir).map_err(|e| PlotError::new(dir, None, format!("cannot list: {e}")))?;
    let mut out = Vec::new();
    for f in files {
        let scalars = tfevents::read_scalars(&f).map_err(|e| PlotError::new(&f, None, e.to_string()))?;
        out.extend(scalars.into_iter().map(|(tag, step, v)| Scalar { step, tag, value: v as f64 }));
    }
    Ok(out)
}

/// One evaluation episode of `eval/episodes.json`.
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    pub index: usize,
    pub step: Option<i64>,
    pub success: bool,
    pub score: Option<f64>,
    pub path: Vec<(f64, f64)>,
    pub goal: Option<(f64, f64)>,
}

fn xy(v: &Value) -> Option<(f64, f64)> {
    let a = v.as_array()?;
    Some((a.first()?.as_f64()?, a.get(1)?.as_f64()?))
}

/// The episodes file: a JSON array of episodes, or an object with an `episodes` array (and
/// optionally an `env_spec`). Returns the episodes and that `env_spec`, if any.
pub fn load_episodes(path: &Path) -> Result<(Vec<Episode>, Option<Value>), PlotError> {
    let text = std::fs::read_to_string(path).map_err(|e| PlotError::new(path, None, format!("cannot read: {e}")))?;
    let v: Value =
        serde_json::from_str(&text).map_err(|e| PlotError::new(path, Some(e.line()), format!("invalid JSON: {e}")))?;
    let (list, spec) = match &v {
        Value::Array(a) => (a.clone(), None),
        Value::Object(o) => match o.get("episodes").and_then(Value::as_array) {
            Some(a) => (a.clone(), o.get("env_spec").cloned()),
            None => {
                return Err(PlotError::new(
                    path,
                    None,
                    "expected an array of episodes or an object with an \"episodes\" array",
                ));
            }
        },
        _ => return Err(PlotError::new(path, None, "expected an array of episodes")),
    };
    let mut eps = Vec::with_capacity(list.len());
    for (k, e) in list.iter().enumerate() {
        let Some(o) = e.as_object() else {
            return Err(PlotError::new(path, None, format!("episode {k} is not a JSON object")));
        };
        let path_pts = match o.get("path") {
            None | Some(Value::Null) => Vec::new(),
            Some(Value::Array(a)) => a
                .iter()
                .enumerate()
                .map(|(t, p)| {
                    xy(p).ok_or_else(|| PlotError::new(path, None, format!("episode {k}: path[{t}] is not [x, y]")))
                })
                .collect::<Result<_, _>>()?,
            Some(_) => {
                return Err(PlotError::new(path, None, format!("episode {k}: \"path\" is not an array of [x, y]")));
            }
        };
        let goal = match o.get("goal") {
            None | Some(Value::Null) => None,
            Some(g) => Some(
                xy(g).ok_or_else(|| PlotError::new(path, None, format!("episode {k}: \"goal\" is not [x, y, ...]")))?,
            ),
        };
        eps.push(Episode {
            index: o.get("episode").and_then(Value::as_u64).map(|i| i as usize).unwrap_or(k),
            step: o.get("step").and_then(Value::as_i64),
            success: o.get("success").and_then(Value::as_bool).unwrap_or(false),
            score: o.get("score").and_then(Value::as_f64),
            path: path_pts,
            goal,
        });
    }
    Ok((eps, spec))
}

/// Finds the env spec in run.json: `env_spec` at the top level, else `env_spec` or `spec` one
/// level down (e.g. `"env": {"id": ..., "spec": {...}}`).
fn find_env_spec(run: &Value) -> Option<Value> {
    if let Some(s) = run.get("env_spec").filter(|s| s.is_object()) {
        return Some(s.clone());
    }
    let nested = |key: &str| run.as_object()?.values().find_map(|v| v.get(key).filter(|s| s.is_object()).cloned());
    nested("env_spec").or_else(|| nested("spec"))
}

/// Which metric source `plot_run` reads.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Source {
    /// metrics.csv if present, else the event files.
    #[default]
    Auto,
    Csv,
    Events,
}

/// Options of [`plot_run`].
#[derive(Clone, Debug, Default)]
pub struct PlotOptions {
    /// Where the PNGs go (default: `RUN_DIR/plots`).
    pub out_dir: Option<PathBuf>,
    /// log10 y axis for the loss curves.
    pub log_y: bool,
    pub source: Source,
    /// PNG (default) or SVG.
    pub format: Format,
}

/// What [`plot_run`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlotReport {
    pub written: Vec<PathBuf>,
    /// Why something optional was skipped, in words.
    pub notes: Vec<String>,
}

fn is_loss_tag(tag: &str) -> bool {
    tag.rsplit('/').next().unwrap_or(tag).contains("loss")
}

fn group(scalars: &[Scalar], keep: impl Fn(&str) -> bool) -> Vec<(String, Vec<(f64, f64)>)> {
    let mut groups: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for s in scalars.iter().filter(|s| keep(&s.tag)) {
        match groups.iter_mut().find(|(t, _)| *t == s.tag) {
            Some(g) => g.1.push((s.step as f64, s.value)),
            None => groups.push((s.tag.clone(), vec![(s.step as f64, s.value)])),
        }
    }
    for g in &mut groups {
        g.1.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    groups
}

/// Reads `run_dir` and writes `loss_curves.png`, `eval_scores.png` and (for maze envs with
/// per-step paths) `trajectories.png`. Missing optional inputs are reported in the notes; a
/// missing run directory, or no metrics and no episodes at all, is an error.
pub fn plot_run(run_dir: &Path, opts: &PlotOptions) -> Result<PlotReport, PlotError> {
    if !run_dir.is_dir() {
        let why = if run_dir.exists() { "is not a directory" } else { "does not exist" };
        return Err(PlotError::new(run_dir, None, format!("run directory {why}")));
    }
    std::fs::read_dir(run_dir).map_err(|e| PlotError::new(run_dir, None, format!("cannot read run directory: {e}")))?;
    let mut report = PlotReport::default();
    let out_dir = opts.out_dir.clone().unwrap_or_else(|| run_dir.join("plots"));

    // Metrics.
    let csv = run_dir.join("metrics.csv");
    let has_events = tfevents::event_files(run_dir).map(|f| !f.is_empty()).unwrap_or(false);
    let scalars = match opts.source {
        Source::Csv => Some(load_metrics_csv(&csv)?),
        Source::Events if !has_events => {
            return Err(PlotError::new(run_dir, None, "no events.out.tfevents.* file in the run directory"));
        }
        Source::Events => Some(load_event_scalars(run_dir)?),
        Source::Auto if csv.exists() => Some(load_metrics_csv(&csv)?),
        Source::Auto if has_events => {
            report.notes.push("metrics.csv is missing; read the TensorBoard event files instead".into());
            Some(load_event_scalars(run_dir)?)
        }
        Source::Auto => {
            report.notes.push("no metrics.csv and no event files: loss_curves.png not written".into());
            None
        }
    };

    // Episodes and the env spec.
    let eps_path = run_dir.join("eval").join("episodes.json");
    let (episodes, mut spec) = if eps_path.exists() {
        let (e, s) = load_episodes(&eps_path)?;
        (Some(e), s)
    } else {
        report.notes.push("no eval/episodes.json: trajectories.png not written".into());
        (None, None)
    };
    if scalars.is_none() && episodes.is_none() {
        return Err(PlotError::new(
            run_dir,
            None,
            "nothing to plot: no metrics.csv, no event files and no eval/episodes.json",
        ));
    }
    if spec.is_none() {
        let rj = run_dir.join("run.json");
        if rj.exists() {
            let text =
                std::fs::read_to_string(&rj).map_err(|e| PlotError::new(&rj, None, format!("cannot read: {e}")))?;
            let v: Value = serde_json::from_str(&text)
                .map_err(|e| PlotError::new(&rj, Some(e.line()), format!("invalid JSON: {e}")))?;
            spec = find_env_spec(&v);
        }
    }

    let ensure_out = || -> Result<(), PlotError> {
        std::fs::create_dir_all(&out_dir).map_err(|e| PlotError::new(&out_dir, None, format!("cannot create: {e}")))
    };
    let save = |fig: &Figure, stem: &str, report: &mut PlotReport| -> Result<(), PlotError> {
        let p = out_dir.join(format!("{stem}.{}", opts.format.extension()));
        output::write(&p, fig, opts.format).map_err(|e| PlotError::new(&p, None, e))?;
        report.written.push(p);
        Ok(())
    };

    // loss_curves.png
    if let Some(scalars) = &scalars {
        let losses = group(scalars, is_loss_tag);
        if losses.is_empty() {
            report
                .notes
                .push("no loss tags (a tag whose last part contains \"loss\"): loss_curves.png not written".into());
        } else {
            let mut chart = LineChart::new(
                if opts.log_y { "Training losses (log scale)" } else { "Training losses" },
                "step",
                "loss",
            );
            chart.log_y = opts.log_y;
            for (tag, pts) in losses {
                let w = if pts.len() > 2000 { 1 } else { 2 };
                chart.add(tag, pts).width = w;
            }
            if opts.log_y && chart.series.iter().all(|s| s.points.iter().all(|p| p.1 <= 0.0)) {
                report.notes.push("--log-y: every loss is ≤ 0, plotted on a linear axis".into());
                chart.log_y = false;
            }
            ensure_out()?;
            save(&Figure::Chart(&chart), "loss_curves", &mut report)?;
        }
    }

    // eval_scores.png
    let mut eval_chart: Option<LineChart> = None;
    if let Some(scalars) = &scalars {
        let is_std = |t: &str| t.ends_with("_std") || t.ends_with("/std");
        let mut evals = group(scalars, |t| t.starts_with("eval/") && t.contains("score") && !is_std(t));
        if evals.is_empty() {
            evals = group(scalars, |t| t.starts_with("eval/") && !is_std(t));
        }
        if !evals.is_empty() {
            let mut chart = LineChart::new("Evaluation", "step", "score");
            let stds = group(scalars, is_std);
            for (tag, pts) in evals {
                let std = stds.iter().find(|(t, _)| *t == format!("{tag}_std") || *t == format!("{tag}/std"));
                let band = std
                    .map(|(_, sd)| {
                        pts.iter()
                            .filter_map(|&(x, m)| sd.iter().find(|p| p.0 == x).map(|&(_, s)| (x, m - s, m + s)))
                            .collect()
                    })
                    .unwrap_or_default();
                let name = if std.is_some() { format!("{tag} (± std)") } else { tag };
                let s = chart.add(name, pts);
                s.dots = true;
                s.band = band;
            }
            eval_chart = Some(chart);
        }
    }
    if eval_chart.is_none()
        && let Some(eps) = episodes.as_ref().filter(|e| e.iter().any(|e| e.score.is_some()))
    {
        let pts: Vec<(f64, f64)> = eps.iter().filter_map(|e| e.score.map(|s| (e.index as f64, s))).collect();
        let mean = pts.iter().map(|p| p.1).sum::<f64>() / pts.len() as f64;
        let mut chart =
            LineChart::new(format!("Evaluation: mean score {mean:.1} over {} episodes", pts.len()), "episode", "score");
        let s = chart.add("score per episode (eval/episodes.json)", pts);
        s.dots = true;
        s.width = 1;
        eval_chart = Some(chart);
        report.notes.push(
            "no eval/ tags in the metrics: eval_scores.png shows the per-episode scores of eval/episodes.json".into(),
        );
    }
    match eval_chart {
        Some(chart) => {
            ensure_out()?;
            save(&Figure::Chart(&chart), "eval_scores", &mut report)?;
        }
        None => {
            report.notes.push("no evaluation scores (eval/ tags or episode scores): eval_scores.png not written".into())
        }
    }

    // trajectories.png
    if let Some(mut eps) = episodes {
        let maze = spec.as_ref().and_then(|s| s.get("extra")).and_then(|x| x.get("maze"));
        let with_paths = eps.iter().filter(|e| !e.path.is_empty()).count();
        match maze {
            None => report.notes.push(
                "no env_spec.extra.maze (in eval/episodes.json or run.json): trajectories.png not written".into(),
            ),
            Some(_) if with_paths == 0 => {
                report.notes.push("eval/episodes.json has no per-step \"path\": trajectories.png not written".into())
            }
            Some(maze) => {
                let rows: Vec<String> = maze
                    .as_array()
                    .map(|a| a.iter().filter_map(|r| r.as_str().map(str::to_owned)).collect())
                    .unwrap_or_default();
                let spec = spec.as_ref().unwrap();
                let cell = spec["extra"].get("cell_size").and_then(Value::as_f64).unwrap_or(4.0);
                let grid = MazeGrid::parse(&rows, cell)
                    .map_err(|e| PlotError::new(run_dir, None, format!("env_spec.extra.maze: {e}")))?;
                if let Some(last) = eps.iter().filter_map(|e| e.step).max() {
                    let before = eps.len();
                    eps.retain(|e| e.step.is_none_or(|s| s == last));
                    if eps.len() < before {
                        report.notes.push(format!(
                            "trajectories.png shows the {} episodes of the last evaluation (step {last})",
                            eps.len()
                        ));
                    }
                }
                let threshold = spec.get("success").and_then(|s| s.get("threshold")).and_then(Value::as_f64);
                let env_id = spec.get("id").and_then(Value::as_str).unwrap_or("maze");
                let (trajectories, title, distance) = trajectories_figure(&eps, threshold, env_id);
                let fig = Figure::Trajectories {
                    grid: &grid,
                    trajectories: &trajectories,
                    goal_radius: threshold,
                    title,
                    distance: &distance,
                };
                ensure_out()?;
                save(&fig, "trajectories", &mut report)?;
                if with_paths < eps.len() {
                    report.notes.push(format!(
                        "{} of {} episodes have no path and are not drawn",
                        eps.len() - with_paths,
                        eps.len()
                    ));
                }
            }
        }
    }
    Ok(report)
}

/// Per-timestep distances from the path to the goal.
pub fn distance_curve(e: &Episode) -> Option<Vec<f64>> {
    let (gx, gy) = e.goal?;
    Some(e.path.iter().map(|&(x, y)| ((x - gx).powi(2) + (y - gy).powi(2)).sqrt()).collect())
}

/// The parts of the Fig. 6 figure: every episode's path over the maze (drawn on the left), its
/// title, and the distance to the goal over time (right; one thin line per episode, and their
/// mean, where an episode that ended holds its last distance).
pub fn trajectories_figure(
    eps: &[Episode],
    goal_radius: Option<f64>,
    env_id: &str,
) -> (Vec<Trajectory>, String, LineChart) {
    let (w, h) = (1400u32, 660u32);
    let trajs: Vec<Trajectory> = eps
        .iter()
        .filter(|e| !e.path.is_empty())
        .map(|e| Trajectory { path: e.path.clone(), goal: e.goal, success: e.success })
        .collect();
    let n_ok = trajs.iter().filter(|t| t.success).count();
    let title = format!("{env_id}: {} episodes, {n_ok} reached the goal", trajs.len());
    let curves: Vec<(bool, Vec<f64>)> = eps.iter().filter_map(|e| distance_curve(e).map(|d| (e.success, d))).collect();
    let mut chart = LineChart::new("Distance to goal", "timestep", "distance (m)");
    chart.width = w / 2;
    chart.height = h;
    let many = curves.len() > 20;
    for (k, (ok, d)) in curves.iter().enumerate() {
        let pts = d.iter().enumerate().map(|(t, &v)| (t as f64, v)).collect();
        chart.series.push(
            Series::new(format!("episode {k}"), pts, if *ok { SUCCESS } else { FAILURE })
                .with_width(1)
                .with_alpha(if many { 0.3 } else { 0.6 })
                .without_legend(),
        );
    }
    let longest = curves.iter().map(|(_, d)| d.len()).max().unwrap_or(0);
    if !curves.is_empty() {
        let mean: Vec<(f64, f64)> = (0..longest)
            .map(|t| {
                let s: f64 = curves.iter().map(|(_, d)| d.get(t).or(d.last()).copied().unwrap_or(0.0)).sum();
                (t as f64, s / curves.len() as f64)
            })
            .collect();
        chart.series.push(Series::new("mean over episodes", mean, Rgb::BLACK).with_width(3));
        chart.series.push(Series::new("success", vec![], SUCCESS));
        chart.series.push(Series::new("failure", vec![], FAILURE));
    } else {
        chart.title = "Distance to goal (no goals in eval/episodes.json)".into();
    }
    if let Some(r) = goal_radius.filter(|r| *r > 0.0) {
        chart.series.push(
            Series::new(format!("threshold {r} m"), vec![(0.0, r), ((longest.max(2) - 1) as f64, r)], PALETTE[2])
                .with_width(1),
        );
    }
    let top = curves.iter().flat_map(|(_, d)| d.iter().copied()).filter(|v| v.is_finite()).fold(0.0f64, f64::max);
    if top > 0.0 {
        chart.y_range = Some((0.0, top * 1.05));
    }
    (trajs, title, chart)
}
