//! `s3m`: the command line for people working with S3M-Net models and data.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "s3m",
    version,
    about = "S3M-Net: joint stereo matching and semantic segmentation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render synthetic stereo street scenes in the vKITTI2 or KITTI 2015 layout.
    Synth(s3m_tools::synth::SynthArgs),
    /// Score predictions in KITTI's result layout against a ground-truth set.
    Score(s3m_tools::score::ScoreArgs),
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Synth(args) => s3m_tools::synth::run(&args),
        Command::Score(args) => s3m_tools::score::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
