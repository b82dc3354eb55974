//! `augur plugins` (list) and `augur plugins validate FILE` (conformance table).

use super::table;
use crate::plugin_host::discovery::file_label;
use crate::plugin_host::validate::{FactoryReport, Outcome, validate_env, validate_model};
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
    },
}

pub fn run(explicit: &[PathBuf], args: PluginsArgs) -> Result<ExitCode> {
    match args.action.unwrap_or(PluginsAction::List) {
        PluginsAction::List => list(explicit, args.json),
        PluginsAction::Validate { file, factory, in_process, timeout } => {
            validate(&file, factory.as_deref(), in_process, Duration::from_secs(timeout), args.json)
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

fn validate(file: &Path, only: Option<&str>, in_process: bool, timeout: Duration, as_json: bool) -> Result<ExitCode> {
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
    let reports: Vec<FactoryReport> = if in_process {
        ids.iter().map(|(kind, id)| validate_in_process(&plugin, kind, id)).collect()
    } else {
        ids.iter().map(|(kind, id)| validate_in_child(file, kind, id, timeout)).collect::<Result<_>>()?
    };
    let ok = reports.iter().all(FactoryReport::passed);
    if as_json {
        println!("{}", serde_json::to_string_pretty(&reports)?);
    } else {
        print_reports(&plugin, &reports);
    }
    Ok(if ok { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

fn validate_in_process(plugin: &PluginLibrary, kind: &str, id: &str) -> FactoryReport {
    if kind == "env" {
        validate_env(plugin.envs.iter().find(|f| f.id == id).expect("id came from this plugin"))
    } else {
        validate_model(plugin.models.iter().find(|f| f.id == id).expect("id came from this plugin"))
    }
}

/// One child process per factory, so a plugin that crashes or hangs is reported, not fatal.
fn validate_in_child(file: &Path, kind: &str, id: &str, timeout: Duration) -> Result<FactoryReport> {
    let exe = std::env::current_exe().context("cannot find the augur executable to run the checks in")?;
    let mut child = Command::new(exe)
        .args(["plugins", "validate", "--in-process", "--json", "--factory", id])
        .arg(file)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("cannot start the validator child process")?;
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait()? {
            break Some(s);
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let output = child.wait_with_output()?;
    let crashed = |why: String| FactoryReport {
        kind: kind.into(),
        id: id.into(),
        checks: vec![crate::plugin_host::validate::Check {
            name: "checks run to completion".into(),
            outcome: Outcome::Fail(why),
        }],
    };
    let stderr_tail = || {
        let s = String::from_utf8_lossy(&output.stderr);
        let lines: Vec<&str> = s.lines().rev().take(3).collect();
        lines.into_iter().rev().collect::<Vec<_>>().join(" | ")
    };
    let Some(status) = status else {
        return Ok(crashed(format!("timed out after {}s", timeout.as_secs())));
    };
    match serde_json::from_slice::<Vec<FactoryReport>>(&output.stdout) {
        Ok(mut reports) if reports.len() == 1 => Ok(reports.remove(0)),
        _ => {
            use std::os::unix::process::ExitStatusExt;
            let how = match status.signal() {
                Some(sig) => format!("the plugin crashed the process (signal {sig})"),
                None => format!("the check process exited with {status}"),
            };
            Ok(crashed(format!("{how}: {}", stderr_tail())))
        }
    }
}

fn print_reports(plugin: &PluginLibrary, reports: &[FactoryReport]) {
    println!(
        "{}  plugin '{}' {}  ABI {}.{}",
        plugin.path.display(),
        plugin.name,
        plugin.version,
        plugin.abi.0,
        plugin.abi.1
    );
    let (mut pass, mut fail, mut skip) = (0, 0, 0);
    let mut rows = Vec::new();
    for rep in reports {
        for c in &rep.checks {
            let (word, detail) = match &c.outcome {
                Outcome::Pass(d) => {
                    pass += 1;
                    ("PASS", d)
                }
                Outcome::Fail(d) => {
                    fail += 1;
                    ("FAIL", d)
                }
                Outcome::Skip(d) => {
                    skip += 1;
                    ("skip", d)
                }
            };
            rows.push(vec![format!("{} {}", rep.kind, rep.id), word.into(), c.name.clone(), detail.clone()]);
        }
    }
    print!("{}", table::render(&["FACTORY", "RESULT", "CHECK", "DETAIL"], &rows));
    println!("{} factories: {pass} passed, {fail} failed, {skip} skipped", reports.len());
}
