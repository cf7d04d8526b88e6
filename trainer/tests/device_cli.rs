//! `--device` on the command line: a backend this build lacks is refused with the feature to
//! build, before any work; `bench` prints one row per device it is given.

mod cli;
use cli::s3m_train;

use s3m_trainer::device::DeviceSpec;

#[test]
fn a_device_not_compiled_in_is_refused_by_its_feature() {
    // A GPU device this build lacks (a default build lacks them all).
    let spec = ["cuda:1", "rocm:1", "tch-cuda:1", "vulkan"]
        .into_iter()
        .find(|s| !s.parse::<DeviceSpec>().unwrap().compiled())
        .expect("a build without every GPU backend");
    let feature = spec.parse::<DeviceSpec>().unwrap().feature().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let (ok, _, err) = s3m_train(&[
        "train",
        "--preset",
        "tiny",
        "--data",
        dir.path().to_str().unwrap(),
        "--format",
        "kitti2015",
        "--out",
        out.to_str().unwrap(),
        "--device",
        spec,
    ]);
    assert!(!ok);
    assert!(
        err.contains(&format!("device `{spec}`")) && err.contains(&format!("--features {feature}")),
        "{err}"
    );
    assert!(!out.exists(), "nothing was written");
    let (ok, _, err) = s3m_train(&["inspect", "--preset", "tiny", "--device", "gpu"]);
    assert!(!ok);
    assert!(err.contains("unknown device `gpu`"), "{err}");
}

#[test]
fn bench_prints_a_row_per_device() {
    let (ok, out, err) = s3m_train(&[
        "bench", "--preset", "tiny", "--crop", "32x64", "--steps", "1", "--device", "flex",
        "--device", "all",
    ]);
    assert!(ok, "{err}");
    let rows: Vec<&str> = out
        .lines()
        .filter(|l| l.trim_start().starts_with("flex "))
        .collect();
    assert_eq!(rows.len(), 1, "flex once, though named twice:\n{out}");
    let row = rows[0];
    assert!(
        row.contains("steps/s")
            && row.contains("backward+clip")
            && row.contains("MiB (process peak RSS)"),
        "{row}"
    );
}
