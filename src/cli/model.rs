//! `augur model info ID`: what a model plugin trains on, what it needs to act, its resolved
//! config and its parameter counts.

use super::table;
use crate::plugin_host::{EnvInstance, ModelInstance, Registry};
use anyhow::{Context, Result, anyhow};
use augur_plugin::spec::{Dim, FieldSpec};
use clap::{Args, Subcommand};
use serde_json::{Value, json};
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct ModelArgs {
    #[command(subcommand)]
    action: ModelAction,
}

#[derive(Subcommand, Debug)]
enum ModelAction {
    /// Phases, batch fields, context fields, predictions, config and parameter counts.
    Info {
        /// Model id, e.g. `pcdt`.
        id: String,
        /// Take observation/action/goal dims from this env (default: AntMaze's 29/8/29, the
        /// paper's full-state goal).
        #[arg(long)]
        env: Option<String>,
        /// Extra config as a JSON object, e.g. '{"policy_layers": 3}'.
        #[arg(long, default_value = "{}")]
        config: String,
        #[arg(long)]
        json: bool,
    },
}

pub fn run(explicit: &[std::path::PathBuf], args: ModelArgs) -> Result<ExitCode> {
    match args.action {
        ModelAction::Info { id, env, config, json } => info(explicit, &id, env.as_deref(), &config, json),
    }
}

fn dims_from_env(reg: &Registry, env_id: &str) -> Result<(usize, usize, usize)> {
    let f = reg.env(env_id).map_err(|e| anyhow!(e))?;
    let env = EnvInstance::create(f, &json!({}))?;
    let s = env.spec();
    // PCDT's goal is a full future state (pcdt.md §7), so goal_dim defaults to the state dim.
    Ok((s.observation.dim, s.action.dim, s.observation.dim))
}

fn shape(f: &FieldSpec) -> String {
    let dims: Vec<String> = f.shape.iter().map(|d| match d {
        Dim::Fixed(n) => n.to_string(),
        Dim::Symbol(s) => s.clone(),
    }).collect();
    format!("{} [{}]", f.dtype, dims.join(", "))
}

fn info(explicit: &[std::path::PathBuf], id: &str, env: Option<&str>, extra: &str, as_json: bool) -> Result<ExitCode> {
    let reg = Registry::discover(explicit)?;
    let factory = reg.model(id).map_err(|e| anyhow!(e))?;
    let (obs, act, goal) = match env {
        Some(e) => dims_from_env(&reg, e)?,
        None => (29, 8, 29),
    };
    let mut config = json!({"observation_dim": obs, "action_dim": act, "goal_dim": goal});
    let extra: Value = serde_json::from_str(extra).context("--config is not valid JSON")?;
    let Value::Object(extra) = extra else { return Err(anyhow!("--config must be a JSON object")) };
    config.as_object_mut().expect("object").extend(extra);
    let model = ModelInstance::create(factory, &config)?;
    let d = model.description();
    if as_json {
        println!("{}", serde_json::to_string_pretty(d)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("model '{}' {}  ({})", factory.id, factory.version, factory.path.display());
    println!("dims: observation {obs}, action {act}, goal {goal}{}", env.map(|e| format!(" (from {e})")).unwrap_or_default());
    let mut rows = Vec::new();
    for p in &d.phases {
        for f in &p.fields {
            rows.push(vec![format!("train '{}'", p.name), f.name.clone(), shape(f)]);
        }
    }
    for f in &d.context {
        rows.push(vec!["act/predict".into(), f.name.clone(), shape(f)]);
    }
    for f in &d.predictions {
        rows.push(vec!["predicts".into(), f.name.clone(), shape(f)]);
    }
    println!();
    print!("{}", table::render(&["USE", "FIELD", "SHAPE"], &rows));
    if !d.parameters.is_empty() {
        let total: u64 = d.parameters.values().sum();
        let mut rows: Vec<Vec<String>> = d.parameters.iter().map(|(k, v)| vec![k.clone(), group_digits(*v)]).collect();
        rows.push(vec!["total".into(), group_digits(total)]);
        println!();
        print!("{}", table::render(&["COMPONENT", "PARAMETERS"], &rows));
    }
    println!();
    println!("config: {}", serde_json::to_string(&d.config)?);
    Ok(ExitCode::SUCCESS)
}

fn group_digits(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}
