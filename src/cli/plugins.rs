//! `augur plugins` (list) and `augur plugins validate FILE` (conformance table).

use super::table;
use crate::plugin_host::discovery::file_label;
use crate::plugin_host::fatal::PLUGIN_CRASH_EXIT;
use crate::plugin_host::isolation::signal_name;
use crate::plugin_host::validate::{
    Check, FactoryReport, Outcome, RowEvent, validate_env_streaming, validate_model_streaming,
};
use crate::plugin_host::{EnvInstance, PluginLibrary, Registry, load_plugin};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
pub struct PluginsArgs {
    #[command(subcommand)]
    action: Option<PluginsAction>,
    /// Print JSON instead of a table.
    #[arg(long, global = true)]
    json: bool,
}

#[derive(Subcommand, Debug)]
enum PluginsAction {
    /// List every env and model with its id, version, file and spaces (the default).
    List,
    /// Run conformance checks on each factory of FILE and print a pass/fail table.
    Validate {
        file: PathBuf,
        /// Check only this factory id.
        #[arg(long)]
        factory: Option<String>,
        /// Run the checks in this process instead of one child process per factory (a crashing
        /// plugin then takes the validator down with it).
        #[arg(long)]
        in_process: bool,
        /// Seconds a factory's checks may take in its child process.
        #[arg(long, default_value_t = 300)]
        timeout: u64,
        /// Internal: print `@start NAME` and `@row JSON` lines as checks run (the parent of a
        /// check process reads them).
        #[arg(long, hide = true)]
        rows: bool,
    },
}

pub fn run(explicit: &[PathBuf], args: PluginsArgs) -> Result<ExitCode> {
    match args.action.unwrap_or(PluginsAction::List) {
        PluginsAction::List => list(explicit, args.json),
        PluginsAction::Validate { file, factory, in_process, timeout, rows } => {
            let mode = match (rows, in_process) {
                (true, _) => Mode::Rows,
                (false, true) => Mode::InProcess,
                (false, false) => Mode::Children(Duration::from_secs(timeout)),
            };
            validate(&file, factory.as_deref(), mode, args.json)
        }
    }
}

fn spaces_of(f: &crate::plugin_host::EnvFactory) -> (String, serde_json::Value) {
    match EnvInstance::create(f, &json!({})) {
        Ok(env) => {
            let s = env.spec();
            (
                format!("obs {} act {} goal {} max {}", s.observation.dim, s.action.dim, s.goal.dim, s.max_steps),
                json!({"observation_dim": s.observation.dim, "action_dim": s.action.dim, "goal_dim": s.goal.dim, "max_steps": s.max_steps, "dt": s.dt}),
            )
        }
        Err(e) => (format!("(create failed: {})", e.message), json!(null)),
    }
}

fn list(explicit: &[PathBuf], as_json: bool) -> Result<ExitCode> {
    let reg = Registry::discover(explicit)?;
    let mut rows = Vec::new();
    let mut items = Vec::new();
    for f in reg.envs() {
        let (spaces, spaces_json) = spaces_of(f);
        items.push(json!({"kind": "env", "id": f.id, "version": f.version, "file": f.path.as_ref(), "spaces": spaces_json, "description": f.description}));
        rows.push(vec!["env".into(), f.id.clone(), f.version.clone(), spaces, file_label(&f.path)]);
    }
    for f in reg.models() {
        items.push(json!({"kind": "model", "id": f.id, "version": f.version, "file": f.path.as_ref(), "description": f.description}));
        rows.push(vec!["model".into(), f.id.clone(), f.version.clone(), f.description.clone(), file_label(&f.path)]);
    }
    let problems: Vec<String> = reg.problems.iter().map(|p| p.to_string()).collect();
    if as_json {
        println!("{}", serde_json::to_string_pretty(&json!({"factories": items, "problems": problems}))?);
    } else {
        if rows.is_empty() {
            println!("no plugins found (searched {})", search_summary());
        } else {
            print!("{}", table::render(&["KIND", "ID", "VERSION", "SPACES / DESCRIPTION", "FILE"], &rows));
        }
        for p in &problems {
            eprintln!("warning: {p}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn search_summary() -> String {
    crate::plugin_host::discovery::search_dirs().iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", ")
}

/// Where the checks run.
#[derive(Clone, Copy)]
enum Mode {
    /// One child process per factory, each with this time limit.
    Children(Duration),
    InProcess,
    /// In-process, printing `@start`/`@row` lines for a parent.
    Rows,
}

fn validate(file: &Path, only: Option<&str>, mode: Mode, as_json: bool) -> Result<ExitCode> {
    let plugin = load_plugin(file)?;
    let mut ids: Vec<(&str, &str)> = plugin
        .envs
        .iter()
        .map(|f| ("env", f.id.as_str()))
        .chain(plugin.models.iter().map(|f| ("model", f.id.as_str())))
        .collect();
    if let Some(only) = only {
        ids.retain(|(_, id)| *id == only);
        if ids.is_empty() {
            bail!("{}: no factory '{only}' in this plugin", file.display());
        }
    }
    let stream = !as_json && !matches!(mode, Mode::Rows);
    if stream {
        print_header(&plugin);
    }
    let mut reports = Vec::new();
    for (kind, id) in ids {
        let factory_label = format!("{kind} {id}");
        // Rows print as they finish; a crash then loses none of them.
        let mut show = |e: RowEvent| match (e, mode) {
            (RowEvent::Start(name), Mode::Rows) => println!("@start {name}"),
            (RowEvent::Done(check), Mode::Rows) => {
                println!("@row {}", serde_json::to_string(check).expect("a check serialises"))
            }
            (RowEvent::Done(check), _) if stream => print_row(&factory_label, check),
            _ => {}
        };
        let report = match mode {
            Mode::Children(timeout) => validate_in_child(file, kind, id, timeout, &mut show)?,
            Mode::InProcess | Mode::Rows => validate_in_process(&plugin, kind, id, &mut show),
        };
        reports.push(report);
    }
    let ok = reports.iter().all(FactoryReport::passed);
    if as_json {
        println!("{}", serde_json::to_string_pretty(&reports)?);
    } else if stream {
        print_totals(&reports);
    }
    Ok(if ok { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

fn validate_in_process(plugin: &PluginLibrary, kind: &str, id: &str, sink: &mut dyn FnMut(RowEvent)) -> FactoryReport {
    if kind == "env" {
        validate_env_streaming(plugin.envs.iter().find(|f| f.id == id).expect("id came from this plugin"), Some(sink))
    } else {
        validate_model_streaming(
            plugin.models.iter().find(|f| f.id == id).expect("id came from this plugin"),
            Some(sink),
        )
    }
}

/// One child process per factory, so a plugin that crashes or hangs is reported, not fatal.
/// The child prints each check as it starts and ends; when it dies, the rows it finished are
/// kept and the check it was in fails, naming the signal and the plugin call.
fn validate_in_child(
    file: &Path,
    kind: &str,
    id: &str,
    timeout: Duration,
    sink: &mut dyn FnMut(RowEvent),
) -> Result<FactoryReport> {
    let exe = std::env::current_exe().context("cannot find the augur executable to run the checks in")?;
    let mut child = Command::new(exe)
        .args(["plugins", "validate", "--rows", "--factory", id])
        .arg(file)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("cannot start the validator child process")?;
    let stdout = child.stdout.take().expect("stdout is piped");
    let mut stderr = child.stderr.take().expect("stderr is piped");
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in std::io::BufRead::lines(std::io::BufReader::new(stdout)).map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let err_reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut stderr, &mut s);
        s
    });
    let mut checks: Vec<Check> = Vec::new();
    let mut running: Option<String> = None;
    let start = Instant::now();
    let mut timed_out = false;
    loop {
        match rx.recv_timeout(Duration::from_millis(20)) {
            Ok(line) => {
                if let Some(name) = line.strip_prefix("@start ") {
                    running = Some(name.to_string());
                    sink(RowEvent::Start(name));
                } else if let Some(row) = line.strip_prefix("@row ")
                    && let Ok(check) = serde_json::from_str::<Check>(row)
                {
                    running = None;
                    sink(RowEvent::Done(&check));
                    checks.push(check);
                }
            }
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                if start.elapsed() > timeout {
                    let _ = child.kill();
                    timed_out = true;
                    break;
                }
            }
        }
    }
    let status = child.wait()?;
    let stderr = err_reader.join().unwrap_or_default();
    let failed_because = if timed_out {
        Some(format!("timed out after {} s", timeout.as_secs()))
    } else {
        use std::os::unix::process::ExitStatusExt;
        // The child's fatal-signal handler names the plugin call that crashed it.
        let fatal = stderr.lines().find(|l| l.starts_with("augur: SIG")).map(|l| l.trim_start_matches("augur: "));
        match (status.signal(), status.code()) {
            (Some(sig), _) => Some(format!("the plugin crashed the process ({})", signal_name(sig))),
            (_, Some(PLUGIN_CRASH_EXIT)) => Some(format!(
                "the plugin crashed the process ({})",
                fatal.map(|l| l.split(':').next().unwrap_or(l)).unwrap_or("fatal signal")
            )),
            (_, Some(0 | 1)) if running.is_none() => None,
            _ => Some(format!("the check process exited with {status}: {}", last_lines(&stderr, 3))),
        }
    };
    if let Some(why) = failed_because {
        let name = running.clone().unwrap_or_else(|| "checks run to completion".into());
        let check = Check { name, outcome: Outcome::Fail(why) };
        sink(RowEvent::Done(&check));
        checks.push(check);
    }
    Ok(FactoryReport { kind: kind.into(), id: id.into(), checks })
}

fn last_lines(s: &str, n: usize) -> String {
    let lines: Vec<&str> = s.lines().rev().take(n).collect();
    lines.into_iter().rev().collect::<Vec<_>>().join(" | ")
}

fn print_header(plugin: &PluginLibrary) {
    println!(
        "{}  plugin '{}' {}  ABI {}.{}",
        plugin.path.display(),
        plugin.name,
        plugin.version,
        plugin.abi.0,
        plugin.abi.1
    );
}

fn print_row(factory: &str, c: &Check) {
    let (word, detail) = match &c.outcome {
        Outcome::Pass(d) => ("PASS", d),
        Outcome::Fail(d) => ("FAIL", d),
        Outcome::Skip(d) => ("skip", d),
    };
    println!("{factory:<28} {word}  {:<44} {detail}", c.name);
    use std::io::Write;
    let _ = std::io::stdout().flush();
}

fn print_totals(reports: &[FactoryReport]) {
    let count = |f: fn(&Outcome) -> bool| reports.iter().flat_map(|r| &r.checks).filter(|c| f(&c.outcome)).count();
    let (pass, fail, skip) = (
        count(|o| matches!(o, Outcome::Pass(_))),
        count(|o| matches!(o, Outcome::Fail(_))),
        count(|o| matches!(o, Outcome::Skip(_))),
    );
    println!("{} factories: {pass} passed, {fail} failed, {skip} skipped", reports.len());
}
