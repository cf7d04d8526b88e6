//! `--threads`: the core's layers split over several workers change nothing in the results
//! (issue 21: bit-identical for any number of workers), for both bundled models.

use std::fs;
use std::path::Path;
use std::process::Command;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// `s3m infer` of the README's pair with `threads`: every file it wrote, by name.
fn infer(model: &str, threads: &str, out: &Path) -> Vec<(String, Vec<u8>)> {
    let pair = root().join("samples/street");
    let r = Command::new(env!("CARGO_BIN_EXE_s3m"))
        .args(["infer", "--model"])
        .arg(root().join("models").join(model))
        .arg("--left")
        .arg(pair.join("left.png"))
        .arg("--right")
        .arg(pair.join("right.png"))
        .arg("--out")
        .arg(out)
        .args(["--threads", threads])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let mut files: Vec<_> = fs::read_dir(out)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().into_string().unwrap(),
                fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

#[test]
fn more_threads_write_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    for model in [
        "edge-synthetic-int8.safetensors",
        "edge-synthetic-f16.safetensors",
    ] {
        let one = infer(model, "1", &dir.path().join(format!("{model}-1")));
        assert!(one.iter().any(|(n, _)| n == "disparity.png"), "{one:?}");
        for threads in ["2", "3"] {
            let many = infer(
                model,
                threads,
                &dir.path().join(format!("{model}-{threads}")),
            );
            assert_eq!(
                one.iter().map(|f| &f.0).collect::<Vec<_>>(),
                many.iter().map(|f| &f.0).collect::<Vec<_>>()
            );
            for ((name, a), (_, b)) in one.iter().zip(&many) {
                assert!(a == b, "{model}: {name} differs with {threads} threads");
            }
        }
    }
}

#[test]
fn a_thread_count_the_core_does_not_take_is_refused_by_name() {
    let r = Command::new(env!("CARGO_BIN_EXE_s3m"))
        .args(["bench", "--model"])
        .arg(root().join("models/edge-synthetic-int8.safetensors"))
        .args(["--threads", "17", "--size", "64x64"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--threads 17: the core splits a layer over 1 to 16"),
        "{err}"
    );
}
