//! `augur collect ENV_ID --out FILE [--episodes N | --steps N] [--seed S] [--variant V]
//! [--obs-noise SIGMA | --no-obs-noise] [--relabel-from FILE] [--force] [--verify] [--quiet]`: runs the env's
//! scripted demonstrator (or the generic fallback), or relabels another collection's file, and writes the D4RL
//! layout; `--first-episode A` collects a part of the seed's collection and `augur collect
//! --join PART... --out FILE` joins the parts; `augur collect --suite d4rl` runs a whole suite
//! (src/cli/suite.rs); and the replay check behind `augur dataset verify`.

use crate::collect::replay::{self, VerifyOptions};
use crate::collect::{self, Amount, CollectOptions, Progress};
use crate::data::{LoadOptions, load};
use crate::plugin_host::{EnvInstance, Registry};
use anyhow::{Result, anyhow, bail};
use clap::Args;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// The hidden flag that makes `collect` print machine-readable progress lines (for the suite).
pub(super) const PROGRESS_FLAG: &str = "--progress-lines";
/// How those lines start: `@progress DONE TOTAL UNIT`.
pub(super) const PROGRESS_PREFIX: &str = "@progress ";

#[derive(Args, Debug)]
pub struct CollectArgs {
    /// The env to collect in (e.g. sawyer-reach-v0).
    #[arg(required_unless_present_any = ["suite", "join"], conflicts_with_all = ["suite", "join"])]
    pub env: Option<String>,
    /// The D4RL `.hdf5` file to write (with --suite: the folder, default the user data folder,
    /// where scripts find datasets by env id).
    #[arg(long, short, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Collect a whole suite instead: `d4rl` = the six AntMaze (1M transitions each), the three
    /// Kitchen (D4RL's sizes) and Sawyer, one child process per dataset.
    #[arg(long, value_name = "NAME", conflicts_with_all = ["episodes", "steps", "variant", "obs_noise", "no_obs_noise", "verify"])]
    pub suite: Option<String>,
    /// With --suite: datasets collected at once (default: the number of cores).
    #[arg(long, value_name = "N", requires = "suite")]
    pub jobs: Option<usize>,
    /// With --suite: multiply every size by this (e.g. 0.01 for a quick look).
    #[arg(long, value_name = "F", default_value_t = 1.0, requires = "suite")]
    pub scale: f64,
    /// Number of episodes (default: the collector's own, e.g. 120 for Sawyer).
    #[arg(long, value_name = "N", conflicts_with = "steps")]
    pub episodes: Option<usize>,
    /// Number of transitions (the last episode is cut to fit).
    #[arg(long, value_name = "N")]
    pub steps: Option<usize>,
    /// Make the dataset by relabelling FILE, a collection of the same demonstrations for another
    /// env id (kitchen-partial-v0 from a kitchen-mixed-v0 file, as D4RL made them), without
    /// simulating; the seed, noise and size are FILE's.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["suite", "episodes", "steps", "obs_noise", "no_obs_noise"])]
    pub relabel_from: Option<PathBuf>,
    /// Collect the seed's collection from episode A on (with --episodes N: episodes A..A+N), a
    /// part to `--join` with the others; for demonstrators whose episodes are independent
    /// (AntMaze).
    #[arg(long, value_name = "A", default_value_t = 0, conflicts_with_all = ["suite", "relabel_from"])]
    pub first_episode: usize,
    /// Join the parts of one collection (files of consecutive `--first-episode` ranges, in
    /// order) into --out, the file one process would have written.
    #[arg(long, value_name = "PART", num_args = 1.., conflicts_with_all = ["suite", "relabel_from", "episodes", "steps", "variant", "obs_noise", "no_obs_noise", "verify"])]
    pub join: Vec<PathBuf>,
    /// Seed of the whole collection (the same seed writes the same file).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Dataset variant (sawyer: paper, play, completed; antmaze: play, diverse; ...).
    #[arg(long)]
    pub variant: Option<String>,
    /// σ of Gaussian noise added to the recorded observations (default: the collector's, 0 for
    /// Sawyer).
    #[arg(long, value_name = "SIGMA", conflicts_with = "no_obs_noise")]
    pub obs_noise: Option<f64>,
    /// No observation noise (needed for `augur dataset verify`).
    #[arg(long)]
    pub no_obs_noise: bool,
    /// Write FILE without gzip: larger, but faster to write and to join (the suite's halves).
    #[arg(long, conflicts_with = "suite")]
    pub no_gzip: bool,
    /// Overwrite FILE if it exists.
    #[arg(long)]
    pub force: bool,
    /// Replay the written file in a fresh env afterwards (`augur dataset verify`).
    #[arg(long)]
    pub verify: bool,
    /// No progress lines on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    /// Progress as `@progress DONE TOTAL UNIT` lines on stderr, once a second (for the suite).
    #[arg(long = "progress-lines", hide = true)]
    pub progress_lines: bool,
}

/// Progress on stderr: a redrawn line on a terminal, otherwise a line every few seconds.
pub(super) struct Reporter {
    what: String,
    quiet: bool,
    tty: bool,
    /// `@progress` lines instead of bars.
    machine: bool,
    last: Option<Instant>,
    drew: bool,
}

impl Reporter {
    pub(super) fn new(what: impl Into<String>, quiet: bool) -> Self {
        Self { what: what.into(), quiet, tty: std::io::stderr().is_terminal(), machine: false, last: None, drew: false }
    }

    /// A reporter that prints `@progress DONE TOTAL UNIT` lines once a second.
    fn machine() -> Self {
        Self { machine: true, ..Self::new("", false) }
    }

    #[allow(clippy::too_many_arguments)] // one progress report's fields, all passed per call
    pub(super) fn update(
        &mut self,
        done: usize,
        total: usize,
        unit: &str,
        extra: &str,
        fraction: f64,
        elapsed: Duration,
        eta: Option<Duration>,
    ) {
        if self.quiet {
            return;
        }
        let now = Instant::now();
        let finished = fraction >= 1.0;
        if self.machine {
            if finished || self.last.is_none_or(|t| now - t >= Duration::from_secs(1)) {
                self.last = Some(now);
                eprintln!("{PROGRESS_PREFIX}{done} {total} {unit}");
            }
            return;
        }
        let every = if self.tty { Duration::from_millis(100) } else { Duration::from_secs(5) };
        if !finished && self.last.is_some_and(|t| now - t < every) {
            return;
        }
        if !finished && !self.tty && self.last.is_none() && elapsed < Duration::from_secs(1) {
            // Short jobs print only their final line when not on a terminal.
            self.last = Some(now);
            return;
        }
        self.last = Some(now);
        let eta = eta.filter(|_| !finished).map(|d| format!("  ETA {}", human(d))).unwrap_or_default();
        let width = 24;
        let filled = ((fraction * width as f64).round() as usize).min(width);
        let bar = format!("[{}{}]", "#".repeat(filled), ".".repeat(width - filled));
        let line = format!("{}: {bar} {done}/{total} {unit}{extra}  {}{eta}", self.what, human(elapsed));
        let mut err = std::io::stderr().lock();
        if self.tty {
            let _ = write!(err, "\r\x1b[2K{line}");
            self.drew = true;
            if finished {
                let _ = writeln!(err);
                self.drew = false;
            }
        } else {
            let _ = writeln!(err, "{line}");
        }
        let _ = err.flush();
    }

    pub(super) fn finish(&mut self) {
        if self.drew {
            let _ = writeln!(std::io::stderr());
            self.drew = false;
        }
    }
}

pub(super) fn human(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s < 60.0 {
        format!("{s:.1} s")
    } else if s < 3600.0 {
        format!("{}m{:02}s", (s / 60.0) as u64, (s % 60.0) as u64)
    } else {
        format!("{}h{:02}m", (s / 3600.0) as u64, ((s % 3600.0) / 60.0) as u64)
    }
}

fn file_size(path: &Path) -> String {
    std::fs::metadata(path).map(|m| format!("{} bytes", m.len())).unwrap_or_else(|_| "size unknown".into())
}

pub fn run(explicit: &[PathBuf], args: CollectArgs) -> Result<ExitCode> {
    if let Some(name) = args.suite {
        let out = match args.out {
            Some(d) => d,
            None => crate::core::data_paths::user_data_dir()
                .ok_or_else(|| anyhow!("no user data folder ($HOME unset): give --out DIR"))?,
        };
        let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        let opts = super::suite::SuiteOptions {
            name,
            out,
            jobs,
            scale: args.scale,
            seed: args.seed,
            force: args.force,
            quiet: args.quiet,
        };
        return super::suite::run(explicit, opts);
    }
    if !args.join.is_empty() {
        let Some(out) = args.out else { bail!("give --out FILE for the joined collection") };
        return join_parts(&args.join, &out, args.force, !args.no_gzip);
    }
    let (Some(env_id), Some(out)) = (args.env.clone(), args.out.clone()) else {
        bail!("give the env to collect in and --out FILE (or --suite NAME)");
    };
    let amount = match (args.episodes, args.steps) {
        (Some(0), _) => bail!("--episodes must be at least 1"),
        (_, Some(0)) => bail!("--steps must be at least 1"),
        (Some(n), None) => Amount::Episodes(n),
        (None, Some(n)) => Amount::Steps(n),
        (None, None) => Amount::Default,
        (Some(_), Some(_)) => bail!("give --episodes or --steps, not both"),
    };
    let obs_noise = match (args.obs_noise, args.no_obs_noise) {
        (Some(s), _) if !(s.is_finite() && s >= 0.0) => bail!("--obs-noise must be a finite σ ≥ 0, got {s}"),
        (Some(s), _) => Some(s),
        (None, true) => Some(0.0),
        (None, false) => None,
    };
    collect::check_writable(&out, args.force)?;
    let reg = Registry::discover(explicit)?;
    let factory = reg.env(&env_id)?;
    if collect::uses_generic(factory) && !args.quiet {
        eprintln!("{env_id} offers no demonstrator of its own: using the generic fallback");
    }
    let collect::Setup { mut env, mut demonstrator } = collect::setup(factory, args.variant.as_deref(), args.seed)?;

    let opts = CollectOptions { amount, seed: args.seed, obs_noise, first_episode: args.first_episode };
    let verb = if args.relabel_from.is_some() { "relabel" } else { "collect" };
    let mut rep =
        if args.progress_lines { Reporter::machine() } else { Reporter::new(format!("{verb} {env_id}"), args.quiet) };
    let mut on_progress = |p: &Progress| {
        let (done, total, unit, extra) = match p.planned_transitions {
            Some(n) => (p.transitions, n, "steps", format!(" ({} episodes)", p.episodes)),
            None => (p.episodes, p.planned_episodes, "episodes", format!(" ({} steps)", p.transitions)),
        };
        rep.update(done, total, unit, &extra, p.fraction(), p.elapsed, p.eta());
    };
    let collection = match &args.relabel_from {
        Some(file) => {
            let Some(source) = demonstrator.info().relabel_source.clone() else {
                bail!("{env_id} ({}) is not made by relabelling another collection", demonstrator.info().variant);
            };
            let ds = load(file, &LoadOptions::for_env(&source.env_id))?;
            collect::relabel::relabel(&ds, env.spec(), demonstrator.as_mut(), &mut on_progress)?
        }
        None => collect::collect(&mut env, demonstrator.as_mut(), &opts, &mut on_progress)?,
    };
    rep.finish();
    collect::write_dataset(&out, &collection.dataset, !args.no_gzip)?;

    println!(
        "{} {} episodes, {} transitions in {} (variant {}, seed {}, observation noise σ {}) in {}",
        if args.relabel_from.is_some() { "relabelled" } else { "collected" },
        collection.episodes.len(),
        collection.dataset.len(),
        collection.env_id,
        collection.variant,
        collection.seed,
        collection.obs_noise,
        human(collection.elapsed)
    );
    println!("demonstrator: {}", collection.description);
    for k in collection.by_kind() {
        if k.episodes > 0 {
            println!(
                "  {:<10} {:>6} episodes   success {}/{} ({:.1}%)",
                k.kind,
                k.episodes,
                k.successes,
                k.episodes,
                100.0 * k.success_rate()
            );
        }
    }
    println!("wrote {} ({})", out.display(), file_size(&out));
    if args.verify {
        drop(env);
        return verify_file(explicit, &out, &env_id, replay::DEFAULT_TOLERANCE, args.quiet);
    }
    Ok(ExitCode::SUCCESS)
}

/// `augur collect --join PART... --out FILE`: one collection's parts into one file.
fn join_parts(parts: &[PathBuf], out: &Path, force: bool, gzip: bool) -> Result<ExitCode> {
    if parts.iter().any(|p| p == out) {
        bail!("--out {} is one of the parts: write the joined file elsewhere", out.display());
    }
    collect::check_writable(out, force)?;
    let start = Instant::now();
    // Segmented as their env's files are (AntMaze's terminals are goal reaches, not ends).
    let options = |p: &Path| {
        crate::data::d4rl::recorded_env_id(p).map_or_else(LoadOptions::default, |id| LoadOptions::for_env(&id))
    };
    let loaded = parts.iter().map(|p| load(p, &options(p))).collect::<Result<Vec<_>, _>>()?;
    let joined = collect::join::join(loaded)?;
    collect::write_dataset(out, &joined, gzip)?;
    let c = &joined.metadata["collection"];
    println!(
        "joined {} episodes, {} transitions in {} (variant {}, seed {}, observation noise σ {}) from {} parts in {}",
        joined.episodes.len(),
        joined.len(),
        joined.metadata["env_id"].as_str().unwrap_or("?"),
        c["variant"].as_str().unwrap_or("?"),
        c["seed"],
        c["obs_noise"].as_f64().unwrap_or(0.0),
        parts.len(),
        human(start.elapsed())
    );
    println!("wrote {} ({})", out.display(), file_size(out));
    Ok(ExitCode::SUCCESS)
}

/// `augur dataset verify FILE --env ID`: replays the file in a fresh env. Exit 0 when it
/// matches, 1 with the first mismatch (naming the episode and step) otherwise.
pub(super) fn verify_file(
    explicit: &[PathBuf],
    file: &Path,
    env_id: &str,
    tolerance: f64,
    quiet: bool,
) -> Result<ExitCode> {
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        bail!("--tolerance must be a finite number ≥ 0, got {tolerance}");
    }
    let ds = load(file, &LoadOptions::for_env(env_id))?;
    let reg = Registry::discover(explicit)?;
    let factory = reg.env(env_id)?;
    let config = collect::offer_for(factory).env_config;
    let mut env = EnvInstance::create(factory, &config).map_err(|e| anyhow!("{e}"))?;
    let mut rep = Reporter::new(format!("verify {}", file.display()), quiet);
    let start = Instant::now();
    let mut on_progress = |done: usize, total: usize| {
        let f = if total == 0 { 1.0 } else { done as f64 / total as f64 };
        let el = start.elapsed();
        rep.update(done, total, "episodes", "", f, el, (f > 0.0).then(|| el.mul_f64((1.0 - f) / f)));
    };
    let result = replay::verify(&ds, &mut env, &VerifyOptions { tolerance }, &mut on_progress);
    rep.finish();
    match result {
        Ok(r) => {
            println!(
                "OK {}: replayed {} episodes ({} steps) in {env_id}; max |observation error| {:.3e} (tolerance {tolerance:e}){}; goals, rewards and episode ends match",
                file.display(),
                r.episodes,
                r.transitions,
                r.max_observation_error,
                if r.checked_next_observations { ", next_observations checked" } else { "" }
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            println!("FAIL {}: {e}", file.display());
            Ok(ExitCode::from(1))
        }
    }
}
