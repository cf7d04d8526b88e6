//! The `s3m` binary never says something wrong with exit status 0 (issue 16): no panic on a
//! closed pipe, no result over its inputs, no metric it did not compute, no half-written file,
//! no value it cannot use.

use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const MODEL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../models/edge-synthetic-int8.safetensors"
);

fn s3m(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_s3m"))
        .args(args)
        .output()
        .expect("s3m runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 2-frame 128x64 KITTI 2015 set under `dir/gt`; returns its `training/` folder.
fn kitti_set(dir: &Path) -> PathBuf {
    let gt = dir.join("gt");
    let out = s3m(&[
        "synth",
        "--out",
        s(&gt),
        "--frames",
        "2",
        "--size",
        "128x64",
        "--seed",
        "3",
    ]);
    assert!(out.status.success(), "synth: {}", stderr(&out));
    gt.join("training")
}

/// [`kitti_set`] and the bundled int8 model's predictions of it in KITTI's result layout:
/// (training folder, results folder).
fn set_and_predictions(dir: &Path) -> (PathBuf, PathBuf) {
    let training = kitti_set(dir);
    let pred = dir.join("pred");
    let r = s3m(&[
        "infer",
        "--model",
        MODEL,
        "--data",
        s(&training),
        "--out",
        s(&pred),
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    (training, pred)
}

/// `s3m infer` of the bundled int8 model on frame 0 of `training` into `out`.
fn infer_pair(training: &Path, out: &Path, extra: &[&str]) -> Output {
    let left = training.join("image_2/000000_10.png");
    let right = training.join("image_3/000000_10.png");
    let mut args = vec![
        "infer",
        "--model",
        MODEL,
        "--left",
        s(&left),
        "--right",
        s(&right),
    ];
    args.extend_from_slice(&["--out", s(out)]);
    args.extend_from_slice(extra);
    s3m(&args)
}

/// A `width`×`height` pair of one colour in `dir`: (left, right).
fn uniform_pair(dir: &Path, width: u32, height: u32) -> (PathBuf, PathBuf) {
    let img = image::RgbImage::from_pixel(width, height, image::Rgb([90, 120, 60]));
    let (left, right) = (dir.join("l.png"), dir.join("r.png"));
    img.save(&left).unwrap();
    img.save(&right).unwrap();
    (left, right)
}

/// Runs `args` with stdout a pipe whose reader is gone before anything is written.
fn with_closed_stdout(args: &[&str]) -> (Output, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_s3m"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("s3m runs");
    drop(child.stdout.take());
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    (child.wait_with_output().unwrap(), err)
}

#[test]
fn a_reader_that_goes_away_is_no_panic_and_the_files_are_still_written() {
    let (out, err) = with_closed_stdout(&["inspect", "--tensors", MODEL]);
    assert!(out.status.success(), "{:?}: {err}", out.status);
    assert!(!err.contains("panicked"), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let training = kitti_set(dir.path());
    let left = training.join("image_2/000000_10.png");
    let right = training.join("image_3/000000_10.png");
    let res = dir.path().join("res");
    let (out, err) = with_closed_stdout(&[
        "infer",
        "--model",
        MODEL,
        "--left",
        s(&left),
        "--right",
        s(&right),
        "--out",
        s(&res),
    ]);
    assert!(out.status.success(), "{:?}: {err}", out.status);
    assert!(!err.contains("panicked"), "{err}");
    assert!(res.join("disparity.png").is_file() && res.join("overlay.png").is_file());
}

#[test]
fn results_are_never_written_over_the_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let training = kitti_set(dir.path());
    let gt = training.join("semantic/000000_10.png");
    let before = fs::read(&gt).unwrap();
    for out in [training.clone(), training.parent().unwrap().to_path_buf()] {
        let r = s3m(&[
            "infer",
            "--model",
            MODEL,
            "--data",
            s(&training),
            "--out",
            s(&out),
        ]);
        assert!(!r.status.success());
        assert!(stderr(&r).contains("overlaps the input"), "{}", stderr(&r));
    }
    assert_eq!(
        fs::read(&gt).unwrap(),
        before,
        "the ground truth is untouched"
    );
}

#[test]
fn metrics_never_computed_are_not_printed_as_zero() {
    let dir = tempfile::tempdir().unwrap();
    let (training, pred) = set_and_predictions(dir.path());
    // No usable ground truth: every disparity 0 (no LiDAR point), every label ignore (255).
    for f in ["000000_10.png", "000001_10.png"] {
        let d = image::ImageBuffer::<image::Luma<u16>, _>::new(128, 64);
        d.save(training.join("disp_occ_0").join(f)).unwrap();
        let l = image::GrayImage::from_pixel(128, 64, image::Luma([255]));
        l.save(training.join("semantic").join(f)).unwrap();
    }
    let r = s3m(&["score", "--pred", s(&pred), "--gt", s(&training), "--json"]);
    assert!(!r.status.success(), "{}", stdout(&r));
    let err = stderr(&r);
    assert!(err.contains("no ground-truth disparity counted"), "{err}");
    assert!(err.contains("no ground-truth labels counted"), "{err}");
    assert!(err.contains("nothing scored"), "{err}");
    assert!(!stdout(&r).contains("\"epe\""), "{}", stdout(&r));

    for bad in ["nan", "-1", "0", "inf"] {
        let r = s3m(&[
            "score",
            "--pred",
            s(&pred),
            "--gt",
            s(&training),
            &format!("--max-disparity={bad}"),
        ]);
        assert!(!r.status.success(), "--max-disparity {bad} taken");
        assert!(stderr(&r).contains("--max-disparity"), "{}", stderr(&r));
    }
}

#[test]
fn a_frame_missing_its_ground_truth_or_with_a_wrong_sized_one_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let (training, pred) = set_and_predictions(dir.path());
    let disp = training.join("disp_occ_0/000001_10.png");

    // A disparity map of another size than the frame: that file is blamed, not the labels.
    image::ImageBuffer::<image::Luma<u16>, _>::new(64, 64)
        .save(&disp)
        .unwrap();
    let r = s3m(&["score", "--pred", s(&pred), "--gt", s(&training)]);
    assert!(!r.status.success());
    let err = stderr(&r);
    assert!(
        err.contains("disp_occ_0/000001_10.png") && err.contains("64x64"),
        "{err}"
    );

    fs::remove_file(&disp).unwrap();
    for r in [
        s3m(&["score", "--pred", s(&pred), "--gt", s(&training)]),
        s3m(&["eval", "--model", MODEL, "--data", s(&training)]),
    ] {
        assert!(!r.status.success(), "{}", stdout(&r));
        let err = stderr(&r);
        assert!(
            err.contains("disp_occ_0/000001_10.png") && err.contains("not found"),
            "{err}"
        );
    }
}

#[test]
fn pictures_replace_whole_files_and_never_write_through_old_ones() {
    let dir = tempfile::tempdir().unwrap();
    let training = kitti_set(dir.path());
    let res = dir.path().join("res");
    fs::create_dir_all(&res).unwrap();
    // An old result that is a hard link to a file of the user's: writing in place would change it.
    let keep = dir.path().join("keep.png");
    fs::write(&keep, b"the user's file").unwrap();
    fs::hard_link(&keep, res.join("disparity.png")).unwrap();
    let r = infer_pair(&training, &res, &[]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert_eq!(fs::read(&keep).unwrap(), b"the user's file");
    assert!(image::open(res.join("disparity.png")).is_ok());
    let hidden: Vec<_> = fs::read_dir(&res)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "temporary files left: {hidden:?}");
}

#[test]
fn an_output_folder_that_cannot_be_used_is_refused_before_the_work() {
    let dir = tempfile::tempdir().unwrap();
    let training = kitti_set(dir.path());
    let file = dir.path().join("a-file");
    fs::write(&file, b"").unwrap();
    let r = infer_pair(&training, &file, &[]);
    assert!(!r.status.success());
    assert!(
        stderr(&r).contains("is a file, not a folder"),
        "{}",
        stderr(&r)
    );
    // Refused before the inference: nothing about stages was printed.
    assert!(!stdout(&r).contains("total"), "{}", stdout(&r));
}

#[test]
fn a_pair_too_large_for_the_memory_is_refused_with_how_much_and_how_to_need_less() {
    let dir = tempfile::tempdir().unwrap();
    let (left, right) = uniform_pair(dir.path(), 4000, 3000);
    let res = dir.path().join("res");
    // 921 MiB of int8 scratch at 4000x3000, under a 600 MiB address-space limit.
    let r = Command::new("bash")
        .arg("-c")
        .arg(r#"ulimit -v 614400 && exec "$0" "$@""#)
        .arg(env!("CARGO_BIN_EXE_s3m"))
        .args([
            "infer",
            "--model",
            MODEL,
            "--left",
            s(&left),
            "--right",
            s(&right),
        ])
        .args(["--out", s(&res)])
        .output()
        .unwrap();
    let err = stderr(&r);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("4000x3000: the scratch needs 965845792 bytes"),
        "{err}"
    );
    assert!(
        err.contains("ulimit -v") && err.contains("at half the width and height"),
        "{err}"
    );
}

#[test]
fn a_pair_smaller_than_the_networks_stride_is_warned_about() {
    let dir = tempfile::tempdir().unwrap();
    let (left, right) = uniform_pair(dir.path(), 1, 1);
    let res = dir.path().join("res");
    let r = s3m(&[
        "infer",
        "--model",
        MODEL,
        "--left",
        s(&left),
        "--right",
        s(&right),
        "--out",
        s(&res),
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(
        stderr(&r).contains("1x1 is smaller than the network's coarsest stride"),
        "{}",
        stderr(&r)
    );
}

#[test]
fn values_the_commands_cannot_use_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let training = kitti_set(dir.path());
    let res = dir.path().join("res");
    for bad in ["0", "-1", "nan", "inf"] {
        let r = infer_pair(&training, &res, &[&format!("--disparity-max={bad}")]);
        assert!(!r.status.success(), "--disparity-max {bad} taken");
        assert!(stderr(&r).contains("--disparity-max"), "{}", stderr(&r));
    }
    let r = s3m(&["bench", "--model", MODEL, "--runs", "0", "--size", "64x32"]);
    assert!(
        !r.status.success() && stderr(&r).contains("--runs"),
        "{}",
        stderr(&r)
    );
    for flag in ["--jobs", "--limit"] {
        let r = s3m(&["eval", "--model", MODEL, "--data", s(&training), flag, "0"]);
        assert!(
            !r.status.success() && stderr(&r).contains(flag),
            "{}",
            stderr(&r)
        );
    }
    // More jobs than frames: as many threads as frames.
    let r = s3m(&[
        "eval",
        "--model",
        MODEL,
        "--data",
        s(&training),
        "--jobs",
        "20000",
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(stdout(&r).contains("2 jobs"), "{}", stdout(&r));
}

#[test]
fn bench_runs_the_bundled_models() {
    let f16 = MODEL.replace("int8", "f16");
    let r = s3m(&[
        "bench", "--model", &f16, "--quant", MODEL, "--size", "64x32", "--runs", "1",
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    let out = stdout(&r);
    assert!(
        out.contains("core f16") && out.contains("core int8"),
        "{out}"
    );
}
