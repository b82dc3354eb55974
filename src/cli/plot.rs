//! `augur plot RUN_DIR [--out DIR] [--log-y] [--source auto|csv|events]`.

use crate::plot::{PlotOptions, Source, plot_run};
use clap::{Args, ValueEnum};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// The run directory (with metrics.csv and/or events.out.tfevents.*, eval/episodes.json, run.json).
    #[arg(value_name = "RUN_DIR")]
    pub run_dir: PathBuf,
    /// Where to write the PNGs (default: RUN_DIR/plots).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Log10 y axis for the loss curves.
    #[arg(long)]
    pub log_y: bool,
    /// Where the scalars come from.
    #[arg(long, value_enum, default_value_t = SourceArg::Auto)]
    pub source: SourceArg,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SourceArg {
    /// metrics.csv if present, else the TensorBoard event files.
    Auto,
    Csv,
    Events,
}

pub fn run(args: PlotArgs) -> anyhow::Result<ExitCode> {
    let source = match args.source {
        SourceArg::Auto => Source::Auto,
        SourceArg::Csv => Source::Csv,
        SourceArg::Events => Source::Events,
    };
    let report = plot_run(&args.run_dir, &PlotOptions { out_dir: args.out, log_y: args.log_y, source })?;
    for note in &report.notes {
        println!("note: {note}");
    }
    for p in &report.written {
        println!("wrote {}", p.display());
    }
    if report.written.is_empty() {
        println!("no plots written");
    }
    Ok(ExitCode::SUCCESS)
}
