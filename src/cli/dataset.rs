//! `augur dataset info FILE [--env ID] [--json]`: keys, shapes, dtypes, episodes, lengths,
//! returns and success statistics; with `--env`, a dims check against that env's spec.
//! `augur dataset verify FILE [--env ID] [--tolerance T]`: the replay consistency check of a
//! collected file. Files written by `augur collect` record their env id (an HDF5 attribute):
//! both commands then use it when `--env` is not given.

use super::table;
use crate::data::stats::DatasetStats;
use crate::data::{JumpRule, LoadOptions, SegmentOptions, d4rl, load};
use crate::plugin_host::{EnvInstance, Registry};
use anyhow::{Result, anyhow, bail};
use clap::{Args, Subcommand};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct DatasetArgs {
    #[command(subcommand)]
    action: DatasetAction,
}

#[derive(Subcommand, Debug)]
enum DatasetAction {
    /// Describe a D4RL `.hdf5` file or a Minari dataset folder.
    Info {
        file: PathBuf,
        /// Check dims against this env plugin's spec (and use its segmentation preset).
        #[arg(long)]
        env: Option<String>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
        /// Episode ends: also split on `terminals` (default: yes, except for AntMaze envs).
        #[arg(long)]
        split_terminals: Option<bool>,
        /// Also end an episode where the xy position jumps by more than this (metres).
        #[arg(long, value_name = "METRES")]
        jump: Option<f32>,
    },
    /// Replay a collected file's actions from its recorded starts in the env and check the
    /// observations, goals, rewards and episode ends match (files from `augur collect`).
    Verify {
        file: PathBuf,
        /// The env the file was collected in (default: the one the file records).
        #[arg(long)]
        env: Option<String>,
        /// Largest accepted |recorded − replayed| observation value.
        #[arg(long, default_value_t = crate::collect::replay::DEFAULT_TOLERANCE)]
        tolerance: f64,
        /// No progress lines on stderr.
        #[arg(long, short)]
        quiet: bool,
    },
}

pub fn run(explicit: &[PathBuf], args: DatasetArgs) -> Result<ExitCode> {
    match args.action {
        DatasetAction::Info { file, env, json, split_terminals, jump } => {
            info(explicit, &file, env.as_deref(), json, split_terminals, jump)
        }
        DatasetAction::Verify { file, env, tolerance, quiet } => {
            let env = match env.or_else(|| d4rl::recorded_env_id(&file)) {
                Some(id) => id,
                None => {
                    bail!("{} records no env id (it was not written by `augur collect`): give --env ID", file.display())
                }
            };
            super::collect::verify_file(explicit, &file, &env, tolerance, quiet)
        }
    }
}

fn info(
    explicit: &[PathBuf],
    file: &Path,
    env: Option<&str>,
    as_json: bool,
    split_terminals: Option<bool>,
    jump: Option<f32>,
) -> Result<ExitCode> {
    let recorded = d4rl::recorded_env_id(file);
    let mut opts = match env.or(recorded.as_deref()) {
        Some(id) => LoadOptions::for_env(id),
        None => {
            let name = file.to_string_lossy();
            LoadOptions { segment: SegmentOptions::for_env(&name), ..LoadOptions::default() }
        }
    };
    if let Some(t) = split_terminals {
        opts.segment.terminals = t;
    }
    if let Some(j) = jump {
        opts.segment.jump = Some(JumpRule { threshold: j, dims: vec![0, 1] });
    }
    let ds = load(file, &opts)?;
    let env_check = match env {
        None => None,
        Some(id) => {
            let reg = Registry::discover(explicit)?;
            let factory = reg.env(id)?;
            let inst = EnvInstance::create(factory, &json!({})).map_err(|e| anyhow!("{e}"))?;
            ds.check_env(inst.spec())?;
            Some(id.to_string())
        }
    };
    let stats = DatasetStats::compute(&ds);
    if as_json {
        let mut v = serde_json::to_value(&stats)?;
        v["env_check"] = json!(env_check.as_ref().map(|id| format!("dims match env '{id}'")));
        v["recorded_env_id"] = json!(recorded);
        v["segmentation"] = json!({"timeouts": opts.segment.timeouts, "terminals": opts.segment.terminals, "jump": opts.segment.jump.as_ref().map(|j| j.threshold)});
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("{} ({:?})", stats.file, stats.format);
    if let Some(id) = &recorded {
        println!("env           {id} (recorded in the file)");
    }
    let rows: Vec<Vec<String>> = stats
        .keys
        .iter()
        .map(|k| {
            vec![
                k.key.clone(),
                format!("{:?}", k.shape),
                k.dtype.clone(),
                k.chunks.as_ref().map(|c| format!("{c:?}")).unwrap_or_else(|| "-".into()),
            ]
        })
        .collect();
    print!("{}", table::render(&["key", "shape", "dtype", "chunks"], &rows));
    println!(
        "transitions   {}  (observation dim {}, action dim {})",
        stats.transitions, stats.observation_dim, stats.action_dim
    );
    let seg = &opts.segment;
    println!(
        "episodes      {}  (split on: timeouts {}, terminals {}, jump {})",
        stats.episodes,
        seg.timeouts,
        seg.terminals,
        seg.jump.as_ref().map(|j| format!("> {} m", j.threshold)).unwrap_or_else(|| "off".into())
    );
    if let Some(l) = &stats.episode_length {
        println!("length        min {}  mean {:.1}  max {}", l.min, l.mean, l.max);
    }
    if let Some(r) = &stats.episode_return {
        println!("return        min {:.3}  mean {:.3}  max {:.3}", r.min, r.mean, r.max);
    }
    println!("terminals     {}   timeouts {}", stats.terminals, stats.timeouts);
    println!(
        "success       {} of {} episodes ({:.1}%, from {})",
        stats.successful_episodes,
        stats.episodes,
        100.0 * stats.success_rate,
        stats.success_from
    );
    if let Some(id) = env_check {
        println!("env check     dims match env '{id}'");
    }
    Ok(ExitCode::SUCCESS)
}
