//! `s3m-train`: the training side's command line.

use clap::{Args, Parser, Subcommand};
use s3m_trainer::data::{self, Format, Summary};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "s3m-train",
    version,
    about = "S3M-Net training: datasets, training and export"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Read every sample of a dataset and summarise it (sizes, disparity coverage, labels).
    Data(DataArgs),
}

#[derive(Args)]
struct DataArgs {
    /// Dataset layout: vkitti2, kitti2015, kitti2012, flyingthings3d, middlebury or list.
    #[arg(long)]
    format: Format,
    /// Dataset root (for `list`: the list file).
    #[arg(long)]
    data: PathBuf,
    /// Read only the first N samples.
    #[arg(long)]
    limit: Option<usize>,
}

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Data(args) => run_data(&args),
    }
}

/// Reads the samples, reporting each unreadable one and going on, so that one run lists every
/// broken file of a set; fails if any was unreadable.
fn run_data(args: &DataArgs) -> ExitCode {
    let set = match data::open(args.format, &args.data) {
        Ok(set) => set,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let n = args.limit.map_or(set.len(), |l| l.min(set.len()));
    let mut summary = Summary::new(args.format.classes());
    let mut failed = 0;
    for i in 0..n {
        match set.sample(i) {
            Ok(s) => summary.add(&s),
            Err(e) => {
                eprintln!("error: sample {}: {e}", set.id(i));
                failed += 1;
            }
        }
    }
    let report = format!(
        "{} set {}: {} samples, {n} read, {failed} unreadable\n{summary}",
        args.format,
        args.data.display(),
        set.len()
    );
    // Written by hand: print! panics when stdout is a closed pipe (`| head`).
    if let Err(e) = std::io::stdout().write_all(report.as_bytes())
        && e.kind() != std::io::ErrorKind::BrokenPipe
    {
        eprintln!("error: cannot write the summary: {e}");
        return ExitCode::FAILURE;
    }
    if failed > 0 {
        eprintln!("error: {failed} of {n} samples could not be read");
        return ExitCode::FAILURE;
    }
    ExitCode::SUCCESS
}
