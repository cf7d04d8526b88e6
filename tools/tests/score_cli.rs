//! `s3m synth` then `s3m score --json` through the real binary.

use image::{ImageBuffer, Luma};
use std::path::Path;
use std::process::Command;

fn s3m(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_s3m"))
        .args(args)
        .output()
        .expect("run s3m");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

fn json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {stdout}"))
}

fn read16(path: &Path) -> ImageBuffer<Luma<u16>, Vec<u16>> {
    image::open(path).unwrap().into_luma16()
}

fn read8(path: &Path) -> ImageBuffer<Luma<u8>, Vec<u8>> {
    image::open(path).unwrap().into_luma8()
}

/// Predictions derived from the ground truth by known edits give exactly the metrics those
/// edits imply: +2 px everywhere (EPE 2, PEP>1 100 %, PEP>3 0 %), and road relabelled as
/// sidewalk (Acc drops by the road share; road and sidewalk IoU change, others stay 100 %).
#[test]
fn scores_of_edited_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let gt = dir.path().join("gt");
    let (ok, _, err) = s3m(&[
        "synth",
        "--out",
        gt.to_str().unwrap(),
        "--frames",
        "3",
        "--size",
        "320x96",
        "--seed",
        "5",
    ]);
    assert!(ok, "synth failed: {err}");
    let training = gt.join("training");
    let pred = dir.path().join("pred");
    std::fs::create_dir_all(pred.join("disp_0")).unwrap();
    std::fs::create_dir_all(pred.join("semantic")).unwrap();
    let (mut valid, mut road, mut labelled) = (0u64, 0u64, 0u64);
    for i in 0..3 {
        let name = format!("{i:06}_10.png");
        let mut disp = read16(&training.join("disp_occ_0").join(&name));
        for v in disp.pixels_mut() {
            if v[0] > 0 {
                assert!(v[0] < 190 * 256, "test assumes GT below the max disparity");
                valid += 1;
                v[0] += 512;
            }
        }
        disp.save(pred.join("disp_0").join(&name)).unwrap();
        let mut sem = read8(&training.join("semantic").join(&name));
        for v in sem.pixels_mut() {
            labelled += (s3m_core::classes::cityscapes_train_id(v[0]) != 255) as u64;
            if v[0] == 7 {
                road += 1;
                v[0] = 8;
            }
        }
        sem.save(pred.join("semantic").join(&name)).unwrap();
    }
    assert!(road > 0 && valid > 0);
    let (ok, out, err) = s3m(&[
        "score",
        "--pred",
        pred.to_str().unwrap(),
        "--gt",
        training.to_str().unwrap(),
        "--json",
    ]);
    assert!(ok, "score failed: {err}");
    let j = json(&out);
    assert_eq!(j["frames"], 3);
    assert_eq!(j["stereo_pixels"], valid);
    assert!((j["epe"].as_f64().unwrap() - 2.0).abs() < 1e-9);
    assert_eq!(j["pep1"], 100.0);
    assert_eq!(j["pep3"], 0.0);
    assert_eq!(j["d1"], 0.0);
    assert_eq!(j["seg_pixels"], labelled);
    let acc = 100.0 * (labelled - road) as f64 / labelled as f64;
    assert!(
        (j["acc"].as_f64().unwrap() - acc).abs() < 1e-9,
        "{} vs {acc}",
        j["acc"]
    );
    assert_eq!(j["iou"]["road"], 0.0);
    assert_eq!(j["iou"]["building"], 100.0);
    for key in [
        "macc",
        "miou",
        "fwiou",
        "precision",
        "recall",
        "f1",
        "precision_macro",
        "recall_macro",
        "f1_macro",
    ] {
        assert!(j[key].is_number(), "missing {key}");
    }
    // Equal in exact arithmetic; summed in other orders, they may part in the last bit.
    let (recall, acc) = (j["recall"].as_f64().unwrap(), j["acc"].as_f64().unwrap());
    assert!(
        (recall - acc).abs() <= 1e-12 * acc,
        "weighted recall over one matrix equals Acc: {recall} vs {acc}"
    );

    // The same files as tables for people.
    let (ok, out, _) = s3m(&[
        "score",
        "--pred",
        pred.to_str().unwrap(),
        "--gt",
        training.to_str().unwrap(),
    ]);
    assert!(ok);
    assert!(
        out.contains("EPE") && out.contains("mIoU") && out.contains("per-class IoU"),
        "{out}"
    );

    // A frame missing inside a present prediction folder is an error naming the file.
    std::fs::remove_file(pred.join("disp_0/000001_10.png")).unwrap();
    let (ok, _, err) = s3m(&[
        "score",
        "--pred",
        pred.to_str().unwrap(),
        "--gt",
        training.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(err.contains("000001_10.png"), "{err}");
}

#[test]
fn nothing_to_score_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let gt = dir.path().join("gt");
    assert!(
        s3m(&[
            "synth",
            "--out",
            gt.to_str().unwrap(),
            "--frames",
            "1",
            "--size",
            "64x32"
        ])
        .0
    );
    let (ok, _, err) = s3m(&[
        "score",
        "--pred",
        dir.path().to_str().unwrap(),
        "--gt",
        gt.join("training").to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(err.contains("nothing to score"), "{err}");
}

/// vKITTI2 ground truth: predictions are vKITTI2 class ids named by the reader's frame order.
#[test]
fn vkitti2_labels_scored_against_themselves() {
    let dir = tempfile::tempdir().unwrap();
    let gt = dir.path().join("gt");
    let args = [
        "synth",
        "--out",
        gt.to_str().unwrap(),
        "--layout",
        "vkitti2",
        "--frames",
        "2",
        "--size",
        "160x64",
    ];
    assert!(s3m(&args).0);
    let set = s3m_data::open(s3m_data::Format::Vkitti2, &gt).unwrap();
    let pred = dir.path().join("pred/semantic");
    std::fs::create_dir_all(&pred).unwrap();
    for i in 0..set.len() {
        let labels = set.ground_truth(i).unwrap().labels.unwrap();
        let img =
            ImageBuffer::<Luma<u8>, _>::from_raw(labels.width, labels.height, labels.ids).unwrap();
        img.save(pred.join(format!("{i:06}_10.png"))).unwrap();
    }
    let pred_root = dir.path().join("pred");
    let (ok, out, err) = s3m(&[
        "score",
        "--pred",
        pred_root.to_str().unwrap(),
        "--gt",
        gt.to_str().unwrap(),
        "--format",
        "vkitti2",
        "--json",
    ]);
    assert!(ok, "{err}");
    let j = json(&out);
    assert_eq!(j["frames"], 2);
    assert_eq!(j["seg_pixels"], 2 * 160 * 64);
    assert_eq!(j["acc"], 100.0);
    assert_eq!(j["miou"], 100.0);
    assert!(j.get("epe").is_none(), "no disp_0/, no stereo scores");
}

/// `s3m eval --jobs 2` on worker stacks of 256 KiB (std's default is 2 MiB): rayon's fold
/// inlines the per-frame work into each level of its split tree, and when the accumulators
/// held the confusion matrix by value those frames were 229 KiB each, so a run of 40 frames
/// aborted with a stack overflow now and then (a transfer-ablation evaluation did).
#[test]
fn evaluation_runs_on_small_worker_stacks() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    let (ok, _, err) = s3m(&[
        "synth",
        "--out",
        set.to_str().unwrap(),
        "--frames",
        "12",
        "--size",
        "96x64",
        "--seed",
        "9",
    ]);
    assert!(ok, "synth failed: {err}");
    let model =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/edge-synthetic-int8.safetensors");
    let out = Command::new(env!("CARGO_BIN_EXE_s3m"))
        .env("RUST_MIN_STACK", (256 * 1024).to_string())
        .args(["eval", "--model", model.to_str().unwrap(), "--data"])
        .arg(set.join("training"))
        .args(["--jobs", "2"])
        .output()
        .expect("run s3m");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "eval failed: {}{}",
        stdout,
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.starts_with("12 frames"), "{stdout}");
}
