//! `s3m inspect`, `s3m infer` and `s3m eval` through the real binary, on `tiny` models
//! exported by the trainer.

use burn::module::{Module, ModuleMapper, Param};
use burn::tensor::Tensor;
use image::RgbImage;
use s3m_core::Model;
use s3m_core::classes::{CITYSCAPES_TRAIN, Class, IGNORE, VKITTI2, cityscapes_train_id};
use s3m_core::net::Outputs;
use s3m_data as data;
use s3m_synth::synthetic_pair;
use s3m_tests::parity::image;
use s3m_trainer::config::Preset;
use s3m_trainer::export::random_net;
use s3m_trainer::export::{Precision, export, tensor_names};
use s3m_trainer::model::network::S3mNet;
use std::path::{Path, PathBuf};

fn s3m(args: &[&str]) -> (bool, String, String) {
    s3m_tests::run("s3m", "s3m", args)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn tiny(classes: usize, seed: u64) -> S3mNet {
    random_net(Preset::Tiny, classes, seed).unwrap()
}

/// Lowers the flow head's output bias by `by`: every update iteration then moves the x-flow
/// down, i.e. the disparity up by `by`·f, so a random network's disparities come out positive.
struct RaiseDisparity {
    by: f64,
    path: Vec<String>,
}

impl ModuleMapper for RaiseDisparity {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.path.pop();
    }
    fn map_float<const D: usize>(&mut self, p: Param<Tensor<D>>) -> Param<Tensor<D>> {
        match self.path.join(".") == "stereo.update.flow_head.conv2.bias" {
            true => p.map(|b| b.sub_scalar(self.by)),
            false => p,
        }
    }
}

/// Writes `net` at `precision` with `classes` to `dir/name`.
fn write_model(dir: &Path, name: &str, net: &S3mNet, classes: &[Class], p: Precision) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, export(net, classes, p)).unwrap();
    path
}

/// The core's disparity and labels on a pair, run here.
fn core_outputs(file: &[u8], left: &RgbImage, right: &RgbImage) -> (Vec<f32>, Vec<u8>) {
    let mut table = s3m_core::TensorTable::new();
    let model = Model::new(file, &mut table).unwrap();
    let (w, h) = (left.width() as usize, left.height() as usize);
    let mut scratch = vec![0.0; model.scratch_len(h, w).unwrap()];
    let (mut d, mut l) = (vec![0.0; w * h], vec![0u8; w * h]);
    let mut out = Outputs {
        disparity: Some(&mut d),
        labels: Some(&mut l),
        logits: None,
    };
    model
        .infer(&image(left), &image(right), &mut scratch, &mut out, &mut ())
        .unwrap();
    (d, l)
}

#[test]
fn infer_on_a_pair_writes_the_pictures_and_the_cores_disparity() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (70u32, 37u32);
    let (left, right) = synthetic_pair(w, h, 3, 0);
    // A random network predicts disparities of either sign; the round trip is only tested
    // with positive ones in the map, so draw until the core gives some. (Burn's seed is
    // global and other tests draw at the same time, so a fixed seed alone is not enough.)
    let (file, (want_d, want_l)) = (0..20)
        .map(|seed| {
            let file = export(&tiny(VKITTI2.len(), 11 + seed), &VKITTI2, Precision::F32);
            let outputs = core_outputs(&file, &left, &right);
            (file, outputs)
        })
        .find(|(_, (d, _))| d.iter().any(|&d| d > 0.0))
        .expect("a network with positive disparities");
    let model = dir.path().join("tiny.safetensors");
    std::fs::write(&model, &file).unwrap();
    let (lp, rp) = (dir.path().join("left.png"), dir.path().join("right.png"));
    left.save(&lp).unwrap();
    right.save(&rp).unwrap();
    let out = dir.path().join("out");
    let (ok, stdout, err) = s3m(&[
        "infer",
        "--model",
        s(&model),
        "--left",
        s(&lp),
        "--right",
        s(&rp),
        "--out",
        s(&out),
    ]);
    assert!(ok, "infer failed: {err}");
    println!(
        "$ s3m infer --model tiny.safetensors --left left.png --right right.png --out out\n{stdout}"
    );
    for stage in [
        "Input",
        "Encoder",
        "Correlation",
        "Update",
        "Upsample",
        "Ffa",
        "Decoder",
        "Output",
        "total",
    ] {
        assert!(stdout.contains(stage), "{stage} missing: {stdout}");
    }
    let scratch = Model::new(&file, &mut s3m_core::TensorTable::new())
        .unwrap()
        .scratch_bytes(h as usize, w as usize)
        .unwrap();
    assert!(
        stdout.contains(&format!("scratch: {scratch} bytes")),
        "{stdout}"
    );

    for name in [
        "disparity.png",
        "disparity_color.png",
        "labels.png",
        "labels_color.png",
        "overlay.png",
    ] {
        let img = image::open(out.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!((img.width(), img.height()), (w, h), "{name}");
    }

    let got = data::read_kitti_disparity(&out.join("disparity.png")).unwrap();
    for (i, &d) in want_d.iter().enumerate() {
        if d > 0.0 {
            assert!(got.valid[i], "pixel {i}: {d} px written as no value");
            assert!(
                (got.values[i] - d).abs() <= 1.0 / 256.0,
                "pixel {i}: {} vs {d}",
                got.values[i]
            );
        } else {
            assert!(!got.valid[i], "pixel {i}: {d} px must be no value");
        }
    }
    let (_, _, labels) = data::read_png_u8_gray(&out.join("labels.png")).unwrap();
    assert_eq!(labels, want_l);
    let color = image::open(out.join("labels_color.png"))
        .unwrap()
        .into_rgb8();
    for (p, &id) in color.pixels().zip(&want_l) {
        assert_eq!(p.0, VKITTI2[id as usize].color);
    }

    // A missing image is an error naming it.
    let (ok, _, err) = s3m(&[
        "infer",
        "--model",
        s(&model),
        "--left",
        s(&lp),
        "--right",
        "/no/such.png",
        "--out",
        s(&out),
    ]);
    assert!(!ok);
    assert!(err.contains("/no/such.png"), "{err}");
}

#[test]
fn inspect_prints_the_tensors_and_the_scratch_and_names_a_corrupt_file() {
    let dir = tempfile::tempdir().unwrap();
    let net = tiny(VKITTI2.len(), 12);
    let model = write_model(
        dir.path(),
        "tiny.safetensors",
        &net,
        &VKITTI2,
        Precision::F16,
    );
    let file = std::fs::read(&model).unwrap();
    let mut table = s3m_core::TensorTable::new();
    let core = Model::new(&file, &mut table).unwrap();
    let (ok, out, err) = s3m(&["inspect", s(&model)]);
    assert!(ok, "{err}");
    println!("$ s3m inspect tiny.safetensors\n{out}");
    let count = tensor_names(&net).len();
    assert!(out.contains(&format!("tensors: {count}, ")), "{out}");
    let scratch = core.scratch_bytes(384, 1248).unwrap();
    assert!(
        out.contains(&format!("scratch at 1248x384: {scratch} bytes")),
        "{out}"
    );
    assert!(out.contains("precision      f16"), "{out}");
    assert!(
        out.contains(&format!("crc32:{:08x} ok", core.file().checksum())),
        "{out}"
    );
    assert!(out.contains("\"preset\": \"tiny\""), "{out}");
    assert!(
        out.contains("Terrain") && out.contains("(210, 0, 200)"),
        "{out}"
    );
    assert!(out.contains("stereo.encoder"), "{out}");

    let (ok, out, _) = s3m(&["inspect", s(&model), "--tensors", "--size", "70x37"]);
    assert!(ok);
    assert!(
        out.contains("stereo.encoder.stem.norm.batch.running_var"),
        "{out}"
    );
    let scratch = core.scratch_bytes(37, 70).unwrap();
    assert!(
        out.contains(&format!("scratch at 70x37: {scratch} bytes")),
        "{out}"
    );

    let truncated = dir.path().join("truncated.safetensors");
    std::fs::write(&truncated, &file[..file.len() / 2]).unwrap();
    let (ok, _, err) = s3m(&["inspect", s(&truncated)]);
    assert!(!ok, "a truncated file must fail");
    assert!(
        err.starts_with(&format!("error: {}: ", truncated.display())),
        "{err}"
    );
    let flipped = dir.path().join("flipped.safetensors");
    let mut bad = file.clone();
    let last = bad.len() - 1;
    bad[last] ^= 4;
    std::fs::write(&flipped, &bad).unwrap();
    let (ok, _, err) = s3m(&["inspect", s(&flipped)]);
    assert!(!ok);
    assert!(
        err.contains("flipped.safetensors") && err.contains("checksum"),
        "{err}"
    );
}

/// Renders a 2-frame 128x64 KITTI 2015 set under `dir/gt`; returns its `training/` folder.
fn synth_kitti(dir: &Path) -> PathBuf {
    let gt = dir.join("gt");
    let (ok, _, err) = s3m(&[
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
    assert!(ok, "synth failed: {err}");
    gt.join("training")
}

/// `s3m infer --model M --data DIR --out OUT` and `extra`.
fn infer_set(model: &Path, data: &Path, out: &Path, extra: &[&str]) -> (bool, String, String) {
    let mut args = vec![
        "infer",
        "--model",
        s(model),
        "--data",
        s(data),
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    s3m(&args)
}

#[test]
fn infer_on_a_set_writes_what_score_reads() {
    let dir = tempfile::tempdir().unwrap();
    let training = synth_kitti(dir.path());

    // The 19 Cityscapes train classes: semantic/ holds Cityscapes label ids.
    let city = write_model(
        dir.path(),
        "city.safetensors",
        &tiny(CITYSCAPES_TRAIN.len(), 13),
        &CITYSCAPES_TRAIN,
        Precision::F32,
    );
    let pred = dir.path().join("pred");
    let (ok, out, err) = infer_set(
        &city,
        &training,
        &pred,
        &["--format", "kitti2015", "--jobs", "2"],
    );
    assert!(ok, "infer --data failed: {err}");
    assert!(out.contains("2 frames"), "{out}");
    for i in 0..2 {
        let name = format!("{i:06}_10.png");
        let d = data::read_kitti_disparity(&pred.join("disp_0").join(&name)).unwrap();
        assert_eq!((d.width, d.height), (128, 64));
        let (w, h, ids) = data::read_png_u8_gray(&pred.join("semantic").join(&name)).unwrap();
        assert_eq!((w, h), (128, 64));
        assert!(
            ids.iter().all(|&id| cityscapes_train_id(id) != IGNORE),
            "label ids of train classes"
        );
    }
    let (ok, out, err) = s3m(&["score", "--pred", s(&pred), "--gt", s(&training), "--json"]);
    assert!(ok, "score failed: {err}");
    let j: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(j["frames"], 2);
    assert!(j["epe"].is_number() && j["miou"].is_number(), "{j}");
    assert!(j["seg_pixels"].as_u64().unwrap() > 0, "{j}");

    // A vKITTI2 model on KITTI: its ids would mean other classes, so only disp_0/.
    let vk = write_model(
        dir.path(),
        "vk.safetensors",
        &tiny(VKITTI2.len(), 14),
        &VKITTI2,
        Precision::F32,
    );
    let pred2 = dir.path().join("pred2");
    let (ok, _, err) = infer_set(&vk, &training, &pred2, &[]);
    assert!(ok, "{err}");
    assert!(err.contains("semantic/ not written"), "{err}");
    assert!(pred2.join("disp_0/000001_10.png").is_file() && !pred2.join("semantic").exists());
    let (ok, out, err) = s3m(&["score", "--pred", s(&pred2), "--gt", s(&training), "--json"]);
    assert!(ok, "{err}");
    assert!(out.contains("\"epe\"") && !out.contains("miou"), "{out}");

    // A broken frame is an error naming its file.
    std::fs::write(training.join("image_3/000001_10.png"), b"not a png").unwrap();
    let (ok, _, err) = infer_set(&vk, &training, &pred2, &[]);
    assert!(!ok);
    assert!(err.contains("image_3/000001_10.png"), "{err}");
}

/// `s3m eval` scores the core's outputs as `s3m infer --data` then `s3m score` do, but for the
/// 1/256 px of KITTI's PNG16 disparity.
#[test]
fn eval_gives_the_numbers_of_infer_then_score() {
    let dir = tempfile::tempdir().unwrap();
    let training = synth_kitti(dir.path());
    // PNG16 holds only disparities in (0, 256) px (others are clamped); eval scores the core's
    // values as they are, so draw a network whose disparities are all inside.
    let set = data::open(data::Format::Kitti2015, &training).unwrap();
    let samples: Vec<_> = (0..set.len()).map(|i| set.sample(i).unwrap()).collect();
    let file = (0..20)
        .map(|seed| {
            let net = tiny(CITYSCAPES_TRAIN.len(), 40 + seed);
            let net = net.map(&mut RaiseDisparity {
                by: 2.0,
                path: vec![],
            });
            export(&net, &CITYSCAPES_TRAIN, Precision::F32)
        })
        .find(|file| {
            samples.iter().all(|smp| {
                let (d, _) = core_outputs(file, &smp.left, &smp.right);
                d.iter().all(|&d| d > 0.0 && d < 255.0)
            })
        })
        .expect("a network with disparities in (0, 255) px");
    let model = dir.path().join("city.safetensors");
    std::fs::write(&model, &file).unwrap();

    let eval = |extra: &[&str]| {
        let mut args = vec!["eval", "--model", s(&model), "--data", s(&training)];
        args.extend_from_slice(extra);
        let (ok, out, err) = s3m(&args);
        assert!(ok, "eval failed: {err}");
        (out, err)
    };
    let (out, err) = eval(&["--format", "kitti2015", "--json", "--jobs", "2"]);
    assert!(
        err.contains("2 frames in") && err.contains("frames/s"),
        "{err}"
    );
    let got: serde_json::Value = serde_json::from_str(out.trim()).unwrap();

    let pred = dir.path().join("pred");
    let (ok, _, err) = infer_set(&model, &training, &pred, &[]);
    assert!(ok, "infer failed: {err}");
    let score = |extra: &[&str]| {
        let mut args = vec!["score", "--pred", s(&pred), "--gt", s(&training)];
        args.extend_from_slice(extra);
        let (ok, out, err) = s3m(&args);
        assert!(ok, "score failed: {err}");
        out
    };
    let want: serde_json::Value = serde_json::from_str(score(&["--json"]).trim()).unwrap();

    let keys = |j: &serde_json::Value| j.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    assert_eq!(keys(&got), keys(&want));
    assert_eq!(got["frames"], 2);
    assert_eq!(got["stereo_pixels"], want["stereo_pixels"]);
    let num = |j: &serde_json::Value, k: &str| j[k].as_f64().unwrap_or_else(|| panic!("{k}: {j}"));
    let epe = (num(&got, "epe"), num(&want, "epe"));
    assert!((epe.0 - epe.1).abs() <= 0.01, "EPE {} vs {}", epe.0, epe.1);
    // A pixel whose error is within 1/512 px of a threshold may fall on the other side.
    for k in ["pep1", "pep3", "d1"] {
        assert!(
            (num(&got, k) - num(&want, k)).abs() <= 0.1,
            "{k}: {got} vs {want}"
        );
    }
    assert!(num(&got, "seg_pixels") > 0.0);
    for (k, v) in got.as_object().unwrap() {
        if !["epe", "pep1", "pep3", "d1"].contains(&k.as_str()) {
            assert_eq!(v, &want[k], "{k}");
        }
    }

    // The tables are score's (the segmentation ones to the letter), then the speed.
    let (tables, _) = eval(&["--limit", "1"]);
    println!("$ s3m eval --model city.safetensors --data training --limit 1\n{tables}");
    assert!(tables.starts_with("1 frames\nstereo ("), "{tables}");
    let (tables, _) = eval(&[]);
    let (tables, speed) = tables.trim_end().rsplit_once('\n').unwrap();
    assert!(
        speed.starts_with("2 frames in ") && speed.contains("frames/s"),
        "{speed}"
    );
    let seg = |t: &str| t[t.find("segmentation (").expect("a segmentation table")..].to_string();
    let scored = score(&[]);
    assert_eq!(seg(tables), seg(scored.trim_end()));
    assert!(
        tables.contains("per-class IoU") && tables.contains("D1-all"),
        "{tables}"
    );

    // A model of another label space is an error naming it.
    let net = tiny(VKITTI2.len(), 16);
    let vk = write_model(dir.path(), "vk.safetensors", &net, &VKITTI2, Precision::F32);
    let (ok, _, err) = s3m(&["eval", "--model", s(&vk), "--data", s(&training)]);
    assert!(!ok);
    assert!(
        err.contains("vk.safetensors") && err.contains("15 classes") && err.contains("19 classes"),
        "{err}"
    );
    // A broken frame is an error naming its file.
    std::fs::write(training.join("image_2/000001_10.png"), b"not a png").unwrap();
    let (ok, _, err) = s3m(&["eval", "--model", s(&model), "--data", s(&training)]);
    assert!(!ok);
    assert!(err.contains("image_2/000001_10.png"), "{err}");
}
