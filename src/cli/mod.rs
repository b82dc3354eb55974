//! The `augur` command line. Each subcommand lives in its own module; this one only parses.

mod collect;
mod dataset;
mod model;
mod plot;
mod plugins;
mod run;
mod suite;
mod table;
mod tui;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(name = "augur", version, about = "A terminal workbench for goal-conditioned offline RL (PCDT and baselines)")]
pub struct Cli {
    /// Load this plugin file too (repeatable); on top of the build folder, $AUGUR_PLUGIN_PATH
    /// and the user plugin folder.
    #[arg(long = "plugin", value_name = "FILE", global = true)]
    pub plugins: Vec<PathBuf>,

    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// List plugins (`augur plugins`) or check one (`augur plugins validate FILE`).
    Plugins(plugins::PluginsArgs),
    /// Inspect offline datasets (`augur dataset info FILE [--env ID] [--json]`) or replay-check a collected one (`augur dataset verify FILE [--env ID]`).
    Dataset(dataset::DatasetArgs),
    /// Record scripted demonstrations in an env, in the D4RL layout
    /// (`augur collect ENV_ID --out FILE [--episodes N | --steps N] [--seed S]`), or a whole
    /// suite (`augur collect --suite d4rl [--out DIR] [--jobs N] [--scale F]`).
    Collect(collect::CollectArgs),
    /// Inspect a model plugin (`augur model info pcdt [--env ID]`): fields, config, parameters.
    Model(model::ModelArgs),
    /// Write PNG plots of a run directory (`augur plot RUN_DIR [--out DIR] [--log-y]`): loss
    /// curves, evaluation scores and, for maze envs, the evaluation trajectories.
    Plot(plot::PlotArgs),
    /// Run a rhai script headless (`augur run SCRIPT.rhai [--runs-dir DIR]`).
    Run(run::RunArgs),
    /// Open the interactive workbench (also what `augur` alone does).
    Tui(tui::TuiArgs),
}

/// Parses the command line and runs it; errors print as one message, never a panic.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Plugins(args)) => plugins::run(&cli.plugins, args),
        Some(Command::Dataset(args)) => dataset::run(&cli.plugins, args),
        Some(Command::Run(args)) => run::run(&cli.plugins, args),
        Some(Command::Collect(args)) => collect::run(&cli.plugins, args),
        Some(Command::Model(args)) => model::run(&cli.plugins, args),
        Some(Command::Plot(args)) => plot::run(args),
        Some(Command::Tui(args)) => tui::run(&cli.plugins, args),
        None => tui::run(&cli.plugins, tui::TuiArgs::default()),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("augur: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
