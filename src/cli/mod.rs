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

    /// Where plugin instances run: `none` (in this process), `plugin` (one child process per
    /// plugin file) or `instance` (one per instance). Default: $AUGUR_ISOLATION, else
    /// `isolation` in plugins.toml, else in-process for the shipped plugins and `plugin` for
    /// the rest. A crash or hang in an isolated plugin becomes an error; the workbench lives on.
    #[arg(long, value_name = "MODE", global = true)]
    pub isolation: Option<crate::plugin_host::Isolation>,

    /// Seconds an isolated plugin call may take before its process is killed as hung
    /// (default: $AUGUR_WATCHDOG_S, else `watchdog_s` in plugins.toml, else 120).
    #[arg(long, value_name = "SECONDS", global = true)]
    pub watchdog: Option<f64>,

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
    /// Internal: serve one plugin file to an isolating host (started by augur itself).
    #[command(hide = true)]
    PluginServer {
        /// The Unix socket to listen on.
        #[arg(long)]
        socket: Option<PathBuf>,
        /// Print what the plugin offers as JSON and exit.
        #[arg(long)]
        describe: bool,
        file: PathBuf,
    },
}

/// Parses the command line and runs it; errors print as one message, never a panic.
pub fn main() -> ExitCode {
    crate::priority::keep_candle_pool_serial();
    let cli = Cli::parse();
    // A plugin server dies by its signal, so that the host can name it; everything else explains a crash.
    if !matches!(cli.command, Some(Command::PluginServer { .. })) {
        crate::plugin_host::fatal::install();
    }
    crate::plugin_host::isolation::set_mode(cli.isolation);
    if let Some(w) = cli.watchdog {
        if !(w.is_finite() && w > 0.0) {
            eprintln!("augur: error: --watchdog must be a positive number of seconds, got {w}");
            return ExitCode::from(2);
        }
        crate::plugin_host::isolation::set_watchdog(Some(std::time::Duration::from_secs_f64(w)));
    }
    let result = match cli.command {
        Some(Command::PluginServer { socket, describe, file }) => {
            use crate::plugin_host::isolation::server;
            return match (describe, socket) {
                (true, _) => server::describe(&file),
                (false, Some(socket)) => server::serve(&file, &socket),
                (false, None) => {
                    eprintln!("augur: error: plugin-server needs --socket or --describe");
                    ExitCode::from(2)
                }
            };
        }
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
