//! The `s3m` command line as a library, so that the cross-crate tests drive the same code.

#[macro_use]
pub mod out;
pub mod args;
pub mod bench;
pub mod eval;
pub mod infer;
pub mod inspect;
pub mod memory;
pub mod onnx;
pub mod parity;
pub mod peak;
pub mod score;
pub mod threads;

/// Error of any `s3m` command: a message that names the file and the problem.
pub type CliError = Box<dyn std::error::Error + Send + Sync>;
