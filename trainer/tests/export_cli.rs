//! `s3m-train export` refuses what it cannot export before any work: a float file the core
//! refuses, an output path that is a folder, a folder that is neither a run nor a checkpoint.

mod cli;

use std::path::Path;
use std::process::Command;

const F16: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../models/edge-synthetic-f16.safetensors"
);

/// Whether `s3m-train ARGS` succeeded, and its standard error.
fn s3m_train(args: &[&str]) -> (bool, String) {
    let (ok, _, err) = cli::s3m_train(args);
    (ok, err)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The bundled f16 model with its stored `classes` value replaced by `to` (padded with
/// spaces to the old length, so the header keeps its size) and resealed.
fn with_classes(to: &str) -> Vec<u8> {
    let mut file = std::fs::read(F16).unwrap();
    let key = br#""classes":""#;
    let start = file.windows(key.len()).position(|w| w == key).unwrap() + key.len();
    let len = file[start..]
        .windows(2)
        .position(|w| w == br#"]""#)
        .unwrap()
        + 1;
    assert!(to.len() <= len);
    let value = format!("{to:<len$}");
    file[start..start + len].copy_from_slice(value.as_bytes());
    s3m_core::file::crc32::seal(&mut file).unwrap();
    file
}

#[test]
fn a_float_file_with_a_broken_class_table_is_refused_before_calibrating() {
    let dir = tempfile::tempdir().unwrap();
    for (case, table) in [
        ("empty", "[]"),
        ("null", "null"),
        ("one name", r#"[\"road\"]"#),
    ] {
        let float = dir.path().join(format!("{case}.safetensors"));
        std::fs::write(&float, with_classes(table)).unwrap();
        let out = dir.path().join("out.safetensors");
        // The calibration set does not exist: the refusal must come first.
        let (ok, err) = s3m_train(&[
            "export",
            "--float",
            s(&float),
            "--precision",
            "int8",
            "--calib",
            "/nonexistent",
            "--out",
            s(&out),
        ]);
        assert!(!ok, "{case}");
        assert!(
            err.contains(&format!("{case}.safetensors")) && err.contains("classes"),
            "{case}: {err}"
        );
        assert!(!out.exists());
    }
}

#[test]
fn outputs_and_checkpoints_that_cannot_be_used_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let (ok, err) = s3m_train(&[
        "export",
        "--float",
        F16,
        "--precision",
        "int8",
        "--calib",
        "/nonexistent",
        "--out",
        s(dir.path()),
    ]);
    assert!(!ok && err.contains("is a folder, not a file name"), "{err}");

    let empty = dir.path().join("emptydir");
    std::fs::create_dir(&empty).unwrap();
    let out = dir.path().join("x.safetensors");
    let (ok, err) = s3m_train(&["export", "--checkpoint", s(&empty), "--out", s(&out)]);
    assert!(!ok, "{err}");
    assert!(
        err.contains("emptydir: neither a training run"),
        "the folder given is named: {err}"
    );
}

#[test]
fn a_reader_that_goes_away_is_no_panic() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_s3m-train"))
        .args(["inspect", "--preset", "tiny"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && !err.contains("panicked"), "{err}");
}
