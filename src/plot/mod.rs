//! Plots of runs, as PNG or SVG: line charts ([`chart`]) and maze figures ([`maze`]) drawn with
//! plotters, written by [`output`], and `augur plot RUN_DIR [--format png|svg]` ([`run`]).
//!
//! # What `augur plot` reads
//!
//! ```text
//! RUN_DIR/
//!   metrics.csv              long format, header first: step,wall_time,tag,value
//!   events.out.tfevents.*    read instead when metrics.csv is missing (or with --source events)
//!   eval/episodes.json       per-episode evaluation results (optional)
//!   run.json                 {"env_spec": {...}, ...}: the env spec (optional; for the maze)
//! ```
//!
//! - **metrics.csv**: the header names the columns (any order; `wall_time` may be absent);
//!   fields may be RFC 4180-quoted (`"a,b"`, `""`). `step` is an integer, `value` a number
//!   (`NaN`/`inf` are accepted and left out of the lines). Tags are `<phase>/<name>` for training
//!   and `eval/<name>` for evaluation. **Loss curves** plot every tag whose last `/` part
//!   contains `loss`; **evaluation scores** plot the `eval/` tags containing `score` (all `eval/`
//!   tags when none does; tags ending in `_std` are left out). Other tags are not plotted.
//! - **eval/episodes.json**: either an array of episodes or an object
//!   `{"env_spec": {...}, "episodes": [...]}`. An episode:
//!
//!   ```json
//!   {"episode": 0, "seed": 0, "step": 20000, "success": true, "return": 1.0, "length": 312,
//!    "score": 100.0, "path": [[0.1, -0.2], [0.15, -0.1]], "goal": [32.4, 24.7]}
//!   ```
//!
//!   Read are `episode` (default: the array index), `step` (the training step of this
//!   evaluation; when several occur, only the last evaluation is drawn), `success` (default
//!   false), `score`, `path` (the agent's world xy at every step, the reset observation first;
//!   `[x, y, z, ...]` entries are accepted and cut to xy) and `goal` (world `[x, y]`). `seed`,
//!   `return`, `length` and anything else are ignored. Without `path`, no trajectories are drawn.
//! - **env spec** (from `episodes.json`'s `env_spec`, else `run.json`'s top-level `env_spec`,
//!   else an `env_spec` or `spec` one level down in run.json, e.g. `"env": {"spec": {...}}`):
//!   the plugin SDK's `EnvSpec` JSON as serde writes it. Used:
//!   `id`, `success.threshold` (drawn as a ring around the goal), `extra.maze` (rows of
//!   `#`/`.`/`R`/`E`/`G`/`g`, row 0 first, as the antmaze plugin writes it) and
//!   `extra.cell_size` (default 4). World frame: cell (i, j) is centred at
//!   `x = s·(j − j_R)`, `y = s·(i − i_R)` (D4RL: `x = 4j − 4`, `y = 4i − 4`).
//!
//! # What it writes (to `RUN_DIR/plots/` or `--out DIR`: `.png`, or `.svg` with `--format svg`)
//!
//! - `loss_curves.png`: one line per loss tag over steps (`--log-y` for a log10 axis).
//! - `eval_scores.png`: score tags over steps (dots at the evaluations), shaded ± std where a
//!   `<tag>_std` tag exists; with no `eval/` tags, the per-episode scores of `episodes.json`.
//! - `trajectories.png` (maze envs with paths): the top-down maze with every episode's path
//!   (blue: success, vermilion: failure), starts and goals, and the distance to the goal over
//!   time (one line per episode and the mean), as the paper's Fig. 6.
//!
//! Missing optional parts are skipped with a note; a missing run directory, an unreadable file,
//! a malformed CSV line (named by line number) or invalid JSON is an error.

pub mod chart;
pub mod maze;
pub mod output;
pub mod run;

pub use chart::{LineChart, Rgb, Series};
pub use maze::{MazeGrid, Trajectory, draw_maze};
pub use output::{Figure, Format};
pub use run::{Episode, PlotError, PlotOptions, PlotReport, Scalar, Source, load_episodes, load_metrics_csv, plot_run};
