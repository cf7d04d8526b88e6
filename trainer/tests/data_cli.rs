//! `s3m-train data` on the real KITTI 2015 frame, and on a folder it cannot read.

mod cli;
use cli::s3m_train;

// The dataset readers' fixtures, shared rather than copied; this test uses two of them.
#[allow(dead_code)]
#[path = "../../tools/data/tests/readers/fixtures.rs"]
mod fixtures;

use fixtures::{rgb, shared_data};

#[test]
fn data_command_summarises_the_kitti2015_frame() {
    let Some(shared) = shared_data("data_command_summarises_the_kitti2015_frame") else {
        return;
    };
    let root = shared.join("kitti2015/training");
    let (ok, out, err) = s3m_train(&[
        "data",
        "--format",
        "kitti2015",
        "--data",
        root.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    // Numbers as in real.rs: 88975 valid pixels of 1242·375 = 465750; 116061 road pixels.
    assert!(
        out.contains("image size  1242x375 in 1 of 1 samples"),
        "{out}"
    );
    assert!(
        out.contains("88975 of 465750 pixels valid (19.10 %)"),
        "{out}"
    );
    let road = out
        .lines()
        .find(|l| l.trim_start().starts_with("0  road"))
        .expect("a road row");
    assert!(road.contains("116061"), "{road}");
    assert!(
        out.lines()
            .any(|l| l.trim_start().starts_with("255  (ignore)") && l.contains(" 723 ")),
        "{out}"
    );
}

#[test]
fn data_command_fails_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().to_str().unwrap();
    let (ok, _, err) = s3m_train(&["data", "--format", "middlebury", "--data", path]);
    assert!(!ok);
    assert!(
        err.contains(&format!("no Middlebury scenes under {path}")),
        "{err}"
    );
    let (ok, _, err) = s3m_train(&["data", "--format", "kitti", "--data", path]);
    assert!(
        !ok && err.contains("unknown dataset format \"kitti\""),
        "{err}"
    );
}

#[test]
fn data_command_reports_every_unreadable_sample_and_fails() {
    let dir = tempfile::tempdir().unwrap();
    for (name, right_width) in [("000000_10", 4), ("000001_10", 5), ("000002_10", 4)] {
        rgb(&dir.path().join(format!("image_2/{name}.png")), 4, 3);
        rgb(
            &dir.path().join(format!("image_3/{name}.png")),
            right_width,
            3,
        );
    }
    let (ok, out, err) = s3m_train(&[
        "data",
        "--format",
        "kitti2012",
        "--data",
        dir.path().to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("no KITTI 2012 pairs"), "{err}");
    let (ok, out2, err2) = s3m_train(&[
        "data",
        "--format",
        "kitti2015",
        "--data",
        dir.path().to_str().unwrap(),
    ]);
    assert!(!ok, "{out2}");
    assert!(
        err2.contains("sample 000001_10: ") && err2.contains("image_3/000001_10.png: size 5x3"),
        "{err2}"
    );
    assert!(
        out2.contains(": 3 samples, 3 read, 1 unreadable\nsamples     2\n"),
        "{out2}"
    );
    assert!(out.is_empty());
}
