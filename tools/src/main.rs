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
    Synth(s3m_synth::SynthArgs),
    /// Score predictions in KITTI's result layout against a ground-truth set.
    Score(s3m::score::ScoreArgs),
    /// Run the core over a dataset and score it against its ground truth (the tables of score).
    Eval(s3m::eval::EvalArgs),
    /// Show a weight file: format, checksum, config, classes, tensors, scratch size.
    Inspect(s3m::inspect::InspectArgs),
    /// Run the core on a stereo pair (pictures) or a dataset (KITTI's result layout).
    Infer(s3m::infer::InferArgs),
    /// Time the core's inference (f32, int8) on one or more threads.
    Bench(s3m::bench::BenchArgs),
    /// Float vs int8, per layer (max/mean error, SQNR) and in end metrics over a set.
    Parity(s3m::parity::ParityArgs),
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Synth(args) => s3m_synth::run(&args).map(|done| s3m::outln!("{done}")),
        Command::Score(args) => s3m::score::run(&args),
        Command::Eval(args) => s3m::eval::run(&args),
        Command::Inspect(args) => s3m::inspect::run(&args),
        Command::Infer(args) => s3m::infer::run(&args),
        Command::Bench(args) => s3m::bench::run(&args),
        Command::Parity(args) => s3m::parity::run(&args),
    };
    // Output lost to a write error (not a reader that went away) fails the command too.
    let result = result.and_then(|()| {
        s3m::out::finish().map_err(|e| format!("writing standard output: {e}").into())
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
