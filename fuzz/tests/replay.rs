//! Replays every file of the committed corpora (`corpus/<target>/`) through its target's
//! body, on stable and without libFuzzer: CI's check that no input the fuzzers kept, crashes
//! and reproducers included, panics today.

use std::fs;
use std::path::Path;

fn replay(target: &str, body: fn(&[u8])) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("corpus")
        .join(target);
    let entries = fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let mut count = 0;
    for entry in entries {
        let path = entry.expect("a corpus entry").path();
        let data = fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        // Printed first, so that a panic's output names the input (the harness shows it).
        println!("{}", path.display());
        body(&data);
        count += 1;
    }
    assert!(count > 0, "{} is empty", dir.display());
}

#[test]
fn weight_file() {
    replay("weight_file", s3m_fuzz::weight_file);
}

#[test]
fn weight_edit() {
    replay("weight_edit", s3m_fuzz::weight_edit);
}

#[test]
fn infer() {
    replay("infer", s3m_fuzz::infer);
}

#[test]
fn frame() {
    replay("frame", s3m_fuzz::frame);
}

#[test]
fn dataset() {
    replay("dataset", s3m_fuzz::dataset);
}
