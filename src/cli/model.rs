//! `augur model info ID`: what a model plugin trains on, what it needs to act, its resolved
//! config, its state normalisation and its parameter counts. `augur model checkpoint FILE`: what
//! a checkpoint holds (plugin, config, dims, step, dataset hash, normalisation statistics).

use super::table;
use crate::checkpoint;
use crate::data::normalize::StateNormalization;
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
    /// A checkpoint's header: plugin, config, dims, training step, dataset hash and the state
    /// normalisation statistics (per dimension).
    Checkpoint {
        /// The `.augur` file.
        file: std::path::PathBuf,
        #[arg(long)]
        json: bool,
    },
}

pub fn run(explicit: &[std::path::PathBuf], args: ModelArgs) -> Result<ExitCode> {
    match args.action {
        ModelAction::Info { id, env, config, json } => info(explicit, &id, env.as_deref(), &config, json),
        ModelAction::Checkpoint { file, json } => checkpoint_info(&file, json),
    }
}

fn dims_from_env(reg: &Registry, env_id: &str) -> Result<(usize, usize, usize)> {
    let f = reg.env(env_id)?;
    let env = EnvInstance::create(f, &json!({}))?;
    let s = env.spec();
    // PCDT's goal is a full future state (plugins/models/pcdt/METHOD.md §7), so goal_dim defaults to the state dim.
    Ok((s.observation.dim, s.action.dim, s.observation.dim))
}

fn shape(f: &FieldSpec) -> String {
    let dims: Vec<String> = f
        .shape
        .iter()
        .map(|d| match d {
            Dim::Fixed(n) => n.to_string(),
            Dim::Symbol(s) => s.clone(),
        })
        .collect();
    format!("{} [{}]", f.dtype, dims.join(", "))
}

fn info(explicit: &[std::path::PathBuf], id: &str, env: Option<&str>, extra: &str, as_json: bool) -> Result<ExitCode> {
    let reg = Registry::discover(explicit)?;
    let factory = reg.model(id)?;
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
    println!(
        "dims: observation {obs}, action {act}, goal {goal}{}",
        env.map(|e| format!(" (from {e})")).unwrap_or_default()
    );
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
    let mode = StateNormalization::from_config(id, &d.config).map_err(|e| anyhow!(e))?;
    println!("{}", normalization_line(mode));
    Ok(ExitCode::SUCCESS)
}

fn normalization_line(mode: StateNormalization) -> String {
    match mode {
        StateNormalization::None => "state normalisation: none (the model sees raw states)".into(),
        StateNormalization::MeanStd => {
            "state normalisation: mean_std (the host normalises states and goals by the training data's per-dimension mean/std and stores them in the checkpoint)".into()
        }
    }
}

fn checkpoint_info(file: &std::path::Path, as_json: bool) -> Result<ExitCode> {
    let (h, bytes) = checkpoint::read(file)?;
    if as_json {
        println!("{}", serde_json::to_string_pretty(&h)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("checkpoint {} ({} bytes, {})", file.display(), bytes.len(), h.format);
    println!(
        "model '{}' {}, trained {} steps{}",
        h.plugin_id,
        h.plugin_version,
        h.training_step,
        h.phase.as_deref().map(|p| format!(" (last phase {p})")).unwrap_or_default()
    );
    println!(
        "env {}: observation {}, action {}, goal {}",
        if h.env_id.is_empty() { "?" } else { &h.env_id },
        h.observation_dim,
        h.action_dim,
        h.goal_dim
    );
    println!("dataset hash: {}", h.dataset_hash.as_deref().unwrap_or("-"));
    println!("mask: {}", h.mask.as_deref().unwrap_or("-"));
    println!("config: {}", serde_json::to_string(&h.config)?);
    let mode = StateNormalization::from_config(&h.plugin_id, &h.config).map_err(|e| anyhow!(e))?;
    println!("{}", normalization_line(mode));
    if let Some(n) = &h.normalization {
        let rows: Vec<Vec<String>> =
            (0..n.observation_mean.len())
                .map(|i| {
                    vec![
                        format!("obs[{i}]"),
                        format!("{:.6}", n.observation_mean[i]),
                        format!("{:.6}", n.observation_std[i]),
                    ]
                })
                .chain((0..n.goal_mean.len()).map(|i| {
                    vec![format!("goal[{i}]"), format!("{:.6}", n.goal_mean[i]), format!("{:.6}", n.goal_std[i])]
                }))
                .collect();
        println!();
        print!("{}", table::render(&["DIM", "MEAN", "STD"], &rows));
    }
    Ok(ExitCode::SUCCESS)
}

fn group_digits(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}
