//! `augur collect --suite d4rl [--out DIR] [--jobs N] [--scale F] [--seed S] [--force]`: every
//! dataset of the paper's Table I at D4RL's sizes, plus Sawyer, in one command.
//!
//! Each dataset is one `augur collect ENV_ID` child process (so a crash in one env takes down
//! only its own dataset), or, for the AntMaze datasets, whose episodes are independent, two
//! processes of half the episodes each (`--first-episode`) and a third that joins the halves
//! (`--join`) into the file one process would write: seven jobs of 7–8 min cannot share two
//! cores evenly, fourteen of ~4 min can. Jobs run `--jobs` at a time (default: the machine's
//! cores), longest first. Children write through a temporary file, so an interrupted suite
//! leaves no half-written file; a dataset (or a half) whose file already exists is skipped
//! unless `--force`, so re-running resumes. The halves are hidden uncompressed files
//! (`.ENV_ID.part1of2.hdf5`) removed once joined.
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
    /// Collected as this many episode ranges in parallel, then joined (needs a size in episodes
    /// and a demonstrator with independent episodes).
    pub parts: usize,
}

const fn collected(env_id: &'static str, size: Size) -> SuiteDataset {
    SuiteDataset { env_id, size, relabel_of: None, parts: 1 }
}

const fn halves(env_id: &'static str, size: Size) -> SuiteDataset {
    SuiteDataset { env_id, size, relabel_of: None, parts: 2 }
}

/// D4RL's sizes (D4RL, arXiv:2004.07219, Table 5): AntMaze 1M transitions each (1000 episodes ×
/// 1000 steps), Kitchen complete 3,680 and partial/mixed 136,950 transitions; Sawyer the paper's
/// 120 trajectories. Partial is mixed's demonstrations relabelled, as D4RL made it. Ordered by
/// the longest job first (the scheduler starts them in this order): mixed ~6.7 min, then the
/// AntMaze halves ~4 min each (measured on 2 cores).
pub const D4RL_SUITE: &[SuiteDataset] = &[
    collected("kitchen-mixed-v0", Size::Steps(136_950)),
    halves("antmaze-large-play-v2", Size::Episodes(1000)),
    halves("antmaze-large-diverse-v2", Size::Episodes(1000)),
    halves("antmaze-medium-play-v2", Size::Episodes(1000)),
    halves("antmaze-medium-diverse-v2", Size::Episodes(1000)),
    halves("antmaze-umaze-v2", Size::Episodes(1000)),
    halves("antmaze-umaze-diverse-v2", Size::Episodes(1000)),
    SuiteDataset {
        env_id: "kitchen-partial-v0",
        size: Size::Steps(136_950),
        relabel_of: Some("kitchen-mixed-v0"),
        parts: 1,
    },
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

/// What one job's child process does.
#[derive(Clone, Debug)]
enum Task {
    /// `augur collect ENV_ID` of the job's size.
    Collect,
    /// `augur collect ENV_ID --first-episode A` of the job's size: a part of a dataset.
    Part { first_episode: usize },
    /// `augur collect ENV_ID --relabel-from FILE`.
    Relabel { source: PathBuf },
    /// `augur collect --join PART...`; the parts' files are removed once it succeeds.
    Join { parts: Vec<PathBuf> },
}

struct Job {
    entry: SuiteDataset,
    /// The env id, or "ENV_ID part K/N" for a part.
    label: String,
    task: Task,
    size: Size,
    path: PathBuf,
    /// Jobs that must be done first (the relabel source, the parts to join).
    after: Vec<usize>,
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

/// `n` episodes as `parts` consecutive ranges `(first, count)`, the first ones one longer.
pub fn split_episodes(n: usize, parts: usize) -> Vec<(usize, usize)> {
    let parts = parts.clamp(1, n.max(1));
    let mut first = 0;
    (0..parts)
        .map(|k| {
            let count = n / parts + usize::from(k < n % parts);
            let range = (first, count);
            first += count;
            range
        })
        .collect()
}

/// The jobs for `entries`: one per dataset, or its parts and their join; a dataset whose file
/// exists (without `force`) is one skipped job.
fn plan_jobs(entries: &[SuiteDataset], opts: &SuiteOptions) -> Result<Vec<Job>> {
    let mut jobs: Vec<Job> = Vec::new();
    let job = |entry: SuiteDataset, label: String, task, size, path: PathBuf, after: Vec<usize>| {
        let state = if path.exists() && !opts.force { State::Skipped } else { State::Waiting };
        Job { entry, label, task, size, path, after, state, log: Vec::new(), child: None }
    };
    for &entry in entries {
        let size = scaled(entry.size, opts.scale);
        let path = opts.out.join(format!("{}.hdf5", entry.env_id));
        let label = entry.env_id.to_string();
        if let Some(src) = entry.relabel_of {
            let Some(at) = jobs.iter().rposition(|j| j.entry.env_id == src) else {
                bail!("suite {}: {} relabels {src}, which is not listed before it", opts.name, entry.env_id);
            };
            let source = jobs[at].path.clone();
            jobs.push(job(entry, label, Task::Relabel { source }, size, path, vec![at]));
            continue;
        }
        // A dataset whose file is there is one skipped job, not its parts.
        let redo = opts.force || !path.exists();
        let ranges = match size {
            Size::Episodes(n) if entry.parts > 1 && redo => split_episodes(n, entry.parts),
            _ => vec![(0, 0)],
        };
        if ranges.len() == 1 {
            jobs.push(job(entry, label, Task::Collect, size, path, Vec::new()));
            continue;
        }
        let n = ranges.len();
        let mut parts = Vec::new();
        for (k, &(first_episode, count)) in ranges.iter().enumerate() {
            let part = opts.out.join(format!(".{}.part{}of{n}.hdf5", entry.env_id, k + 1));
            let label = format!("{} part {}/{n}", entry.env_id, k + 1);
            parts.push(part.clone());
            jobs.push(job(entry, label, Task::Part { first_episode }, Size::Episodes(count), part, Vec::new()));
        }
        let after = (jobs.len() - n..jobs.len()).collect();
        jobs.push(job(entry, label, Task::Join { parts }, size, path, after));
    }
    Ok(jobs)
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
    let mut jobs = plan_jobs(entries, &opts)?;
    let skipped = jobs.iter().filter(|j| matches!(j.state, State::Skipped) && !is_part(j)).count();
    println!(
        "suite {}: {} datasets into {} ({} jobs at a time, scale {}, seed {}){}",
        opts.name,
        entries.len(),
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
            if let Some(&f) = jobs[i].after.iter().find(|&&j| matches!(jobs[j].state, State::Failed { .. })) {
                let why = format!("{} failed", jobs[f].label);
                jobs[i].state = State::Failed { elapsed: Duration::ZERO, why };
                continue;
            }
            if !jobs[i].after.iter().all(|&j| matches!(jobs[j].state, State::Done { .. } | State::Skipped)) {
                continue;
            }
            spawn(&exe, explicit, &opts, i, &mut jobs[i], &tx)?;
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
                println!("  ok      {:<36} {} in {}", job.label, summary, human(*elapsed))
            }
            State::Skipped => println!("  skipped {:<36} {} exists", job.label, job.path.display()),
            State::Failed { elapsed, why } => {
                failed += 1;
                println!("  FAILED  {:<36} after {}: {why}", job.label, human(*elapsed));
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

fn is_part(job: &Job) -> bool {
    matches!(job.task, Task::Part { .. })
}

fn spawn(
    exe: &Path,
    explicit: &[PathBuf],
    opts: &SuiteOptions,
    index: usize,
    job: &mut Job,
    tx: &mpsc::Sender<Report>,
) -> Result<()> {
    let mut cmd = Command::new(exe);
    for p in explicit {
        cmd.arg("--plugin").arg(p);
    }
    match &job.task {
        Task::Join { parts } => cmd.args(["collect", "--join"]).args(parts),
        _ => cmd.args(["collect", job.entry.env_id]).args(["--seed", &opts.seed.to_string(), PROGRESS_FLAG]),
    };
    cmd.arg("--out").arg(&job.path).arg("--force");
    match (&job.task, job.size) {
        (Task::Join { .. }, _) => &mut cmd,
        (Task::Relabel { source }, _) => cmd.arg("--relabel-from").arg(source),
        (Task::Collect | Task::Part { .. }, size) => {
            if let Task::Part { first_episode } = job.task {
                // Read back once by the join: gzip would cost both the part and the join.
                cmd.args(["--first-episode", &first_episode.to_string(), "--no-gzip"]);
            }
            match size {
                Size::Episodes(n) => cmd.args(["--episodes", &n.to_string()]),
                Size::Steps(n) => cmd.args(["--steps", &n.to_string()]),
            }
        }
    };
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
    let (total, unit) = match (&job.task, job.size) {
        (Task::Join { parts }, _) => (parts.len(), "parts"),
        (_, Size::Episodes(n)) => (n, "episodes"),
        (_, Size::Steps(n)) => (n, "steps"),
    };
    job.state = State::Running { started: Instant::now(), done: 0, total, unit: unit.into() };
    job.child = Some(child);
    Ok(())
}

/// How a child's summary line starts (`augur collect`, `--relabel-from`, `--join`).
const SUMMARY_PREFIXES: [&str; 3] = ["collected ", "relabelled ", "joined "];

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
        if status.success()
            && let Task::Join { parts } = &job.task
        {
            for part in parts {
                let _ = std::fs::remove_file(part);
            }
        }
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
                        Some(format!("{} {:.0}%", j.label, 100.0 * *done as f64 / (*total).max(1) as f64))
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
    let id = &job.label;
    match &job.state {
        State::Waiting => format!("{id:<36} waiting"),
        State::Skipped => format!("{id:<36} skipped (exists)"),
        State::Done { elapsed, .. } => format!("{id:<36} done in {}", human(*elapsed)),
        State::Failed { why, .. } => format!("{id:<36} FAILED: {why}"),
        State::Running { started, done, total, unit } => {
            let f = (*done as f64 / (*total).max(1) as f64).clamp(0.0, 1.0);
            let width = 24;
            let filled = ((f * width as f64).round() as usize).min(width);
            let el = started.elapsed();
            let eta = if f > 0.0 { format!("  ETA {}", human(el.mul_f64((1.0 - f) / f))) } else { String::new() };
            format!(
                "{id:<36} [{}{}] {done}/{total} {unit}  {}{eta}",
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
    fn episodes_split_into_consecutive_ranges_that_cover_them() {
        assert_eq!(split_episodes(1000, 2), [(0, 500), (500, 500)]);
        assert_eq!(split_episodes(7, 3), [(0, 3), (3, 2), (5, 2)]);
        assert_eq!(split_episodes(1, 2), [(0, 1)], "never an empty part");
    }

    #[test]
    fn a_split_dataset_is_its_parts_then_a_join_and_a_resumed_suite_keeps_the_finished_part() {
        let dir = tempfile::tempdir().unwrap();
        let opts = SuiteOptions {
            name: "test".into(),
            out: dir.path().to_path_buf(),
            jobs: 2,
            scale: 1.0,
            seed: 0,
            force: false,
            quiet: true,
        };
        let entries = [halves("antmaze-umaze-v2", Size::Episodes(5)), collected("sawyer-reach-v0", Size::Episodes(3))];
        std::fs::write(dir.path().join(".antmaze-umaze-v2.part1of2.hdf5"), b"").unwrap();
        let jobs = plan_jobs(&entries, &opts).unwrap();
        let labels: Vec<&str> = jobs.iter().map(|j| j.label.as_str()).collect();
        assert_eq!(
            labels,
            ["antmaze-umaze-v2 part 1/2", "antmaze-umaze-v2 part 2/2", "antmaze-umaze-v2", "sawyer-reach-v0"]
        );
        assert!(matches!(jobs[0].state, State::Skipped), "the part already written is kept");
        assert!(matches!(jobs[1].task, Task::Part { first_episode: 3 }) && jobs[1].size == Size::Episodes(2));
        assert!(
            matches!(&jobs[2].task, Task::Join { parts } if parts == &[jobs[0].path.clone(), jobs[1].path.clone()])
        );
        assert_eq!(jobs[2].after, [0, 1]);
        assert!(jobs[3].after.is_empty() && matches!(jobs[3].task, Task::Collect));
        // Once the dataset's file is there, it is one skipped job, parts and all.
        std::fs::write(dir.path().join("antmaze-umaze-v2.hdf5"), b"").unwrap();
        let jobs = plan_jobs(&entries, &opts).unwrap();
        assert_eq!(jobs.len(), 2);
        assert!(matches!(jobs[0].state, State::Skipped) && matches!(jobs[0].task, Task::Collect));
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
        assert!(antmaze.iter().all(|d| d.size == Size::Episodes(1000) && d.parts == 2));
        // Partial is mixed's demonstrations relabelled, as in D4RL; every source is in the suite.
        let relabelled: Vec<_> = s.iter().filter_map(|d| d.relabel_of.map(|src| (d.env_id, src))).collect();
        assert_eq!(relabelled, [("kitchen-partial-v0", "kitchen-mixed-v0")]);
        assert!(relabelled.iter().all(|(_, src)| s.iter().any(|d| d.env_id == *src && d.relabel_of.is_none())));
        assert!(suite("minari").unwrap_err().to_string().contains("unknown suite 'minari'"));
    }
}
