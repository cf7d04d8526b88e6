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
    /// Run the core over a dataset and score it against its ground truth (the tables of score).
    Eval(s3m_tools::eval::EvalArgs),
    /// Show a weight file: format, checksum, config, classes, tensors, scratch size.
    Inspect(s3m_tools::inspect::InspectArgs),
    /// Run the core on a stereo pair (pictures) or a dataset (KITTI's result layout).
    Infer(s3m_tools::infer::InferArgs),
    /// Time the core's inference against the trainer's Burn forward on one thread.
    Bench(s3m_tools::bench::BenchArgs),
    /// Float vs int8, per layer (max/mean error, SQNR) and in end metrics over a set.
    Parity(s3m_tools::parity::ParityArgs),
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Synth(args) => s3m_tools::synth::run(&args),
        Command::Score(args) => s3m_tools::score::run(&args),
        Command::Eval(args) => s3m_tools::eval::run(&args),
        Command::Inspect(args) => s3m_tools::inspect::run(&args),
        Command::Infer(args) => s3m_tools::infer::run(&args),
        Command::Bench(args) => s3m_tools::bench::run(&args),
        Command::Parity(args) => s3m_tools::parity::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
