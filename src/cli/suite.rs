//! `augur collect --suite d4rl [--out DIR] [--jobs N] [--scale F] [--seed S] [--force]`: every
//! dataset of the paper's Table I at D4RL's sizes, plus Sawyer, in one command.
//!
//! Each dataset is one `augur collect ENV_ID` child process (so a crash in one env takes down
//! only its own dataset), `--jobs` at a time (default: the machine's cores), longest first.
//! Children write through a temporary file, so an interrupted suite leaves no half-written
//! file; a dataset whose file already exists is skipped unless `--force`, so re-running resumes.
//! Files are named `ENV_ID.hdf5` and default to the user data folder, where `dataset("ENV_ID")`
//! in scripts and the workbench find them.

use super::collect::{PROGRESS_FLAG, PROGRESS_PREFIX, human};
use anyhow::{Context, Result, bail};
use std::io::{BufRead, BufReader, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// How much one suite dataset holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Size {
    Episodes(usize),
    Steps(usize),
}

/// One dataset of a suite.
#[derive(Clone, Copy, Debug)]
pub struct SuiteDataset {
    pub env_id: &'static str,
    /// What the collection holds; for a relabelled dataset, its source's size.
    pub size: Size,
    /// Made by relabelling this suite dataset's file once it is written (`augur collect ID
    /// --relabel-from FILE`), not by simulating.
    pub relabel_of: Option<&'static str>,
}

const fn collected(env_id: &'static str, size: Size) -> SuiteDataset {
    SuiteDataset { env_id, size, relabel_of: None }
}

/// D4RL's sizes (D4RL, arXiv:2004.07219, Table 5): AntMaze 1M transitions each (1000 episodes ×
/// 1000 steps), Kitchen complete 3,680 and partial/mixed 136,950 transitions; Sawyer the paper's
/// 120 trajectories. Partial is mixed's demonstrations relabelled, as D4RL made it. Ordered
/// longest first (the scheduler starts them in this order).
pub const D4RL_SUITE: &[SuiteDataset] = &[
    collected("antmaze-large-play-v2", Size::Episodes(1000)),
    collected("antmaze-large-diverse-v2", Size::Episodes(1000)),
    collected("antmaze-medium-play-v2", Size::Episodes(1000)),
    collected("antmaze-medium-diverse-v2", Size::Episodes(1000)),
    collected("antmaze-umaze-v2", Size::Episodes(1000)),
    collected("antmaze-umaze-diverse-v2", Size::Episodes(1000)),
    collected("kitchen-mixed-v0", Size::Steps(136_950)),
    SuiteDataset { env_id: "kitchen-partial-v0", size: Size::Steps(136_950), relabel_of: Some("kitchen-mixed-v0") },
    collected("kitchen-complete-v0", Size::Steps(3_680)),
    collected("sawyer-reach-v0", Size::Episodes(120)),
];

/// The suites by name.
pub fn suite(name: &str) -> Result<&'static [SuiteDataset]> {
    match name {
        "d4rl" => Ok(D4RL_SUITE),
        other => bail!("unknown suite '{other}' (known: d4rl)"),
    }
}

/// `size` × `scale`, rounded up, at least 1.
pub fn scaled(size: Size, scale: f64) -> Size {
    let s = |n: usize| ((n as f64 * scale).ceil() as usize).max(1);
    match size {
        Size::Episodes(n) => Size::Episodes(s(n)),
        Size::Steps(n) => Size::Steps(s(n)),
    }
}

pub struct SuiteOptions {
    pub name: String,
    pub out: PathBuf,
    pub jobs: usize,
    pub scale: f64,
    pub seed: u64,
    pub force: bool,
    pub quiet: bool,
}

/// Where one dataset stands.
#[derive(Clone, Debug)]
enum State {
    Waiting,
    Running { started: Instant, done: usize, total: usize, unit: String },
    Done { elapsed: Duration, summary: String },
    Skipped,
    Failed { elapsed: Duration, why: String },
}

struct Job {
    entry: SuiteDataset,
    size: Size,
    path: PathBuf,
    state: State,
    /// The child's stderr lines other than progress (shown when it fails).
    log: Vec<String>,
    child: Option<Child>,
}

/// What a child's reader threads report.
enum Report {
    Progress { job: usize, done: usize, total: usize, unit: String },
    Line { job: usize, line: String },
    Stdout { job: usize, line: String },
}

pub fn run(explicit: &[PathBuf], opts: SuiteOptions) -> Result<ExitCode> {
    let entries = suite(&opts.name)?;
    if !(opts.scale.is_finite() && opts.scale > 0.0) {
        bail!("--scale must be a positive number, got {}", opts.scale);
    }
    if opts.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    std::fs::create_dir_all(&opts.out).with_context(|| format!("creating the suite folder {}", opts.out.display()))?;
    let exe = std::env::current_exe().context("finding the augur binary to run the collections")?;
    let mut jobs: Vec<Job> = entries
        .iter()
        .map(|&entry| {
            let path = opts.out.join(format!("{}.hdf5", entry.env_id));
            let state = if path.exists() && !opts.force { State::Skipped } else { State::Waiting };
            Job { entry, size: scaled(entry.size, opts.scale), path, state, log: Vec::new(), child: None }
        })
        .collect();
    let skipped = jobs.iter().filter(|j| matches!(j.state, State::Skipped)).count();
    println!(
        "suite {}: {} datasets into {} ({} jobs at a time, scale {}, seed {}){}",
        opts.name,
        jobs.len(),
        opts.out.display(),
        opts.jobs,
        opts.scale,
        opts.seed,
        if skipped > 0 { format!("; {skipped} already there, skipped (--force redoes them)") } else { String::new() }
    );

    let start = Instant::now();
    let (tx, rx) = mpsc::channel::<Report>();
    let mut screen = Screen::new(opts.quiet);
    loop {
        // Start waiting jobs while slots are free.
        let running = jobs.iter().filter(|j| matches!(j.state, State::Running { .. })).count();
        let mut free = opts.jobs.saturating_sub(running);
        for i in 0..jobs.len() {
            if free == 0 {
                break;
            }
            if !matches!(jobs[i].state, State::Waiting) {
                continue;
            }
            let source = jobs[i].entry.relabel_of.map(|id| jobs.iter().find(|j| j.entry.env_id == id));
            let source_path = match source {
                None => None,
                Some(Some(src)) => match &src.state {
                    State::Done { .. } | State::Skipped => Some(src.path.clone()),
                    State::Failed { .. } => {
                        let why = format!("its source {} failed", src.entry.env_id);
                        jobs[i].state = State::Failed { elapsed: Duration::ZERO, why };
                        continue;
                    }
                    State::Waiting | State::Running { .. } => continue,
                },
                Some(None) => bail!("suite {}: {} relabels a dataset the suite lacks", opts.name, jobs[i].entry.env_id),
            };
            spawn(&exe, explicit, &opts, i, &mut jobs[i], source_path.as_deref(), &tx)?;
            free -= 1;
        }
        if jobs.iter().all(|j| matches!(j.state, State::Done { .. } | State::Skipped | State::Failed { .. })) {
            break;
        }
        if let Ok(report) = rx.recv_timeout(Duration::from_millis(200)) {
            apply(&mut jobs, report);
            while let Ok(more) = rx.try_recv() {
                apply(&mut jobs, more);
            }
        }
        reap(&mut jobs);
        screen.draw(&jobs, start.elapsed());
    }
    // Output that arrived after the last reap.
    while let Ok(report) = rx.try_recv() {
        apply(&mut jobs, report);
    }
    screen.clear();

    let mut failed = 0;
    for job in &jobs {
        match &job.state {
            State::Done { elapsed, summary } => {
                println!("  ok      {:<28} {} in {}", job.entry.env_id, summary, human(*elapsed))
            }
            State::Skipped => println!("  skipped {:<28} {} exists", job.entry.env_id, job.path.display()),
            State::Failed { elapsed, why } => {
                failed += 1;
                println!("  FAILED  {:<28} after {}: {why}", job.entry.env_id, human(*elapsed));
                for line in job.log.iter().rev().take(5).rev() {
                    println!("          {line}");
                }
            }
            State::Waiting | State::Running { .. } => unreachable!("the loop ends when every job has finished"),
        }
    }
    println!("suite {}: finished in {} ({failed} failed)", opts.name, human(start.elapsed()));
    Ok(if failed == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

fn spawn(
    exe: &Path,
    explicit: &[PathBuf],
    opts: &SuiteOptions,
    index: usize,
    job: &mut Job,
    relabel_from: Option<&Path>,
    tx: &mpsc::Sender<Report>,
) -> Result<()> {
    let mut cmd = Command::new(exe);
    for p in explicit {
        cmd.arg("--plugin").arg(p);
    }
    cmd.args(["collect", job.entry.env_id, "--out"]).arg(&job.path);
    match (relabel_from, job.size) {
        (Some(file), _) => cmd.arg("--relabel-from").arg(file),
        (None, Size::Episodes(n)) => cmd.args(["--episodes", &n.to_string()]),
        (None, Size::Steps(n)) => cmd.args(["--steps", &n.to_string()]),
    };
    cmd.args(["--seed", &opts.seed.to_string(), "--force", PROGRESS_FLAG]);
    cmd.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    let mut child = cmd.spawn().with_context(|| format!("starting {} for {}", exe.display(), job.entry.env_id))?;
    let (out, err) = (child.stdout.take().expect("piped"), child.stderr.take().expect("piped"));
    let t = tx.clone();
    std::thread::spawn(move || {
        for line in BufReader::new(err).lines().map_while(|l| l.ok()) {
            let report = parse_progress(&line)
                .map(|(done, total, unit)| Report::Progress { job: index, done, total, unit })
                .unwrap_or(Report::Line { job: index, line });
            if t.send(report).is_err() {
                break;
            }
        }
    });
    let t = tx.clone();
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(|l| l.ok()) {
            if t.send(Report::Stdout { job: index, line }).is_err() {
                break;
            }
        }
    });
    let total = match job.size {
        Size::Episodes(n) | Size::Steps(n) => n,
    };
    let unit = if matches!(job.size, Size::Episodes(_)) { "episodes" } else { "steps" };
    job.state = State::Running { started: Instant::now(), done: 0, total, unit: unit.into() };
    job.child = Some(child);
    Ok(())
}

/// How a child's summary line starts (`augur collect`, with or without `--relabel-from`).
const SUMMARY_PREFIXES: [&str; 2] = ["collected ", "relabelled "];

/// `@progress DONE TOTAL UNIT` (what `augur collect --progress-lines` prints on stderr).
fn parse_progress(line: &str) -> Option<(usize, usize, String)> {
    let mut it = line.strip_prefix(PROGRESS_PREFIX)?.split_whitespace();
    Some((it.next()?.parse().ok()?, it.next()?.parse().ok()?, it.next()?.to_string()))
}

fn apply(jobs: &mut [Job], report: Report) {
    match report {
        Report::Progress { job, done: d, total: t, unit: u } => {
            if let State::Running { done, total, unit, .. } = &mut jobs[job].state {
                (*done, *total, *unit) = (d, t, u);
            }
        }
        Report::Line { job, line } => jobs[job].log.push(line),
        Report::Stdout { job, line } => {
            // The child's summary line ("collected N episodes, M transitions ...").
            if SUMMARY_PREFIXES.iter().any(|p| line.starts_with(p)) {
                jobs[job].log.push(line);
            }
        }
    }
}

/// Marks finished children done or failed.
fn reap(jobs: &mut [Job]) {
    for job in jobs.iter_mut() {
        let State::Running { started, .. } = job.state else { continue };
        let Some(child) = job.child.as_mut() else { continue };
        let status = match child.try_wait() {
            Ok(Some(s)) => s,
            Ok(None) => continue,
            Err(e) => {
                job.state = State::Failed { elapsed: started.elapsed(), why: format!("waiting for it: {e}") };
                continue;
            }
        };
        job.child = None;
        let elapsed = started.elapsed();
        job.state = if status.success() {
            let summary = job
                .log
                .iter()
                .find(|l| SUMMARY_PREFIXES.iter().any(|p| l.starts_with(p)))
                .and_then(|l| l.split(" in ").next())
                .unwrap_or("collected")
                .to_string();
            State::Done { elapsed, summary }
        } else {
            let why = job
                .log
                .iter()
                .rev()
                .find(|l| l.starts_with("augur: error:"))
                .cloned()
                .unwrap_or_else(|| format!("the collection exited with {status}"));
            State::Failed { elapsed, why }
        };
    }
}

/// The live view: one redrawn line per dataset on a terminal, a status line every 30 s
/// otherwise.
struct Screen {
    quiet: bool,
    tty: bool,
    lines: usize,
    last: Option<Instant>,
}

impl Screen {
    fn new(quiet: bool) -> Self {
        Self { quiet, tty: std::io::stdout().is_terminal(), lines: 0, last: None }
    }

    fn draw(&mut self, jobs: &[Job], elapsed: Duration) {
        if self.quiet {
            return;
        }
        let every = if self.tty { Duration::from_millis(250) } else { Duration::from_secs(30) };
        if self.last.is_some_and(|t| t.elapsed() < every) {
            return;
        }
        self.last = Some(Instant::now());
        let mut out = std::io::stdout().lock();
        if !self.tty {
            let done = jobs.iter().filter(|j| matches!(j.state, State::Done { .. } | State::Skipped)).count();
            let running: Vec<String> = jobs
                .iter()
                .filter_map(|j| match &j.state {
                    State::Running { done, total, .. } => {
                        Some(format!("{} {:.0}%", j.entry.env_id, 100.0 * *done as f64 / (*total).max(1) as f64))
                    }
                    _ => None,
                })
                .collect();
            let _ = writeln!(out, "suite: {done}/{} done after {}; {}", jobs.len(), human(elapsed), running.join(", "));
            return;
        }
        self.erase(&mut out);
        for job in jobs {
            let _ = writeln!(out, "\x1b[2K  {}", line(job));
        }
        let _ = writeln!(out, "\x1b[2K  elapsed {}", human(elapsed));
        self.lines = jobs.len() + 1;
        let _ = out.flush();
    }

    fn erase(&mut self, out: &mut impl Write) {
        if self.lines > 0 {
            let _ = write!(out, "\x1b[{}A", self.lines);
        }
    }

    /// Removes the live view before the summary.
    fn clear(&mut self) {
        if self.tty && self.lines > 0 {
            let mut out = std::io::stdout().lock();
            self.erase(&mut out);
            let _ = write!(out, "\x1b[J");
            let _ = out.flush();
            self.lines = 0;
        }
    }
}

fn line(job: &Job) -> String {
    let id = job.entry.env_id;
    match &job.state {
        State::Waiting => format!("{id:<28} waiting"),
        State::Skipped => format!("{id:<28} skipped (exists)"),
        State::Done { elapsed, .. } => format!("{id:<28} done in {}", human(*elapsed)),
        State::Failed { why, .. } => format!("{id:<28} FAILED: {why}"),
        State::Running { started, done, total, unit } => {
            let f = (*done as f64 / (*total).max(1) as f64).clamp(0.0, 1.0);
            let width = 24;
            let filled = ((f * width as f64).round() as usize).min(width);
            let el = started.elapsed();
            let eta = if f > 0.0 { format!("  ETA {}", human(el.mul_f64((1.0 - f) / f))) } else { String::new() };
            format!(
                "{id:<28} [{}{}] {done}/{total} {unit}  {}{eta}",
                "#".repeat(filled),
                ".".repeat(width - filled),
                human(el)
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaling_rounds_up_and_keeps_one() {
        assert_eq!(scaled(Size::Episodes(1000), 0.001), Size::Episodes(1));
        assert_eq!(scaled(Size::Steps(136_950), 0.01), Size::Steps(1370));
        assert_eq!(scaled(Size::Episodes(120), 1e-9), Size::Episodes(1));
    }

    #[test]
    fn progress_lines_parse_and_other_lines_do_not() {
        assert_eq!(parse_progress("@progress 3 10 episodes"), Some((3, 10, "episodes".into())));
        assert_eq!(parse_progress("augur: error: x"), None);
        assert_eq!(parse_progress("@progress three 10 episodes"), None);
    }

    #[test]
    fn the_d4rl_suite_has_every_table_i_dataset_at_d4rl_size() {
        let s = suite("d4rl").unwrap();
        assert_eq!(s.len(), 10);
        let antmaze: Vec<_> = s.iter().filter(|d| d.env_id.starts_with("antmaze-")).collect();
        assert_eq!(antmaze.len(), 6);
        assert!(antmaze.iter().all(|d| d.size == Size::Episodes(1000)));
        // Partial is mixed's demonstrations relabelled, as in D4RL; every source is in the suite.
        let relabelled: Vec<_> = s.iter().filter_map(|d| d.relabel_of.map(|src| (d.env_id, src))).collect();
        assert_eq!(relabelled, [("kitchen-partial-v0", "kitchen-mixed-v0")]);
        assert!(relabelled.iter().all(|(_, src)| s.iter().any(|d| d.env_id == *src && d.relabel_of.is_none())));
        assert!(suite("minari").unwrap_err().to_string().contains("unknown suite 'minari'"));
    }
}
