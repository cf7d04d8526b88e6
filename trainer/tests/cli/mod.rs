//! The `s3m-train` binary as the command-line tests run it.

use std::process::Command;

/// Runs `s3m-train ARGS`: whether it succeeded, its standard output and its standard error.
pub fn s3m_train(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_s3m-train"))
        .args(args)
        .output()
        .unwrap();
    let text = |b: Vec<u8>| String::from_utf8(b).unwrap();
    (out.status.success(), text(out.stdout), text(out.stderr))
}
