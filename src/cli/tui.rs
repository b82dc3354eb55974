//! `augur tui [--theme NAME|FILE] [--keys FILE] [--no-mouse]` (also `augur` alone).

use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug, Default, Clone)]
pub struct TuiArgs {
    /// Colour theme: dark, light, high-contrast, or a .toml file (default: config, else dark).
    #[arg(long, value_name = "NAME|FILE")]
    pub theme: Option<String>,
    /// A keybinding file (`[keys] action = "key"`) overriding the defaults.
    #[arg(long, value_name = "FILE")]
    pub keys: Option<PathBuf>,
    /// Do not capture the mouse.
    #[arg(long)]
    pub no_mouse: bool,
    /// Training steps per phase for jobs started with `t`.
    #[arg(long, value_name = "N")]
    pub train_steps: Option<u64>,
    /// Root folder of run directories (every job, from keys or the REPL, writes one).
    #[arg(long, value_name = "DIR")]
    pub runs_dir: Option<PathBuf>,
    /// Open on a ready default: Sawyer reach with the pretrained PCDT loaded (Space plays it;
    /// without the checkpoint a small PCDT starts training on the shipped dataset at once).
    #[arg(long)]
    pub demo: bool,
}

pub fn run(plugins: &[PathBuf], args: TuiArgs) -> anyhow::Result<ExitCode> {
    let code = crate::tui::run(crate::tui::Options {
        theme: args.theme,
        keys: args.keys,
        no_mouse: args.no_mouse,
        plugins: plugins.to_vec(),
        train_steps: args.train_steps,
        runs_dir: args.runs_dir,
        demo: args.demo,
    })?
    // A signal ended it: exit as the shell expects of a signalled program, 128 + the signal.
    .map_or(ExitCode::SUCCESS, |sig| ExitCode::from((128 + sig).clamp(0, 255) as u8));
    Ok(code)
}
