//! `augur plot RUN_DIR [--out DIR] [--log-y] [--source auto|csv|events] [--format png|svg]`.

use crate::plot::{Format, PlotOptions, Source, plot_run};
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
    /// The figures' file format.
    #[arg(long, value_enum, default_value_t = FormatArg::Png)]
    pub format: FormatArg,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// Raster images (text in DejaVu Sans).
    Png,
    /// Vector images, for papers and browsers.
    Svg,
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
    let format = match args.format {
        FormatArg::Png => Format::Png,
        FormatArg::Svg => Format::Svg,
    };
    let report = plot_run(&args.run_dir, &PlotOptions { out_dir: args.out, log_y: args.log_y, source, format })?;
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
