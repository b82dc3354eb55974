//! The `augur` command line. Each subcommand lives in its own module; this one only parses.

mod dataset;
mod plugins;
mod table;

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
    /// Inspect offline datasets (`augur dataset info FILE [--env ID] [--json]`).
    Dataset(dataset::DatasetArgs),
}

/// Parses the command line and runs it; errors print as one message, never a panic.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Plugins(args)) => plugins::run(&cli.plugins, args),
        Some(Command::Dataset(args)) => dataset::run(&cli.plugins, args),
        None => {
            use clap::CommandFactory;
            let _ = Cli::command().print_help();
            Ok(ExitCode::SUCCESS)
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("augur: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
