//! The int8 network: the core's integer path equals the trainer's integer reference on every
//! tap and output, bit for bit (int8.md "Testing parity"), for `tiny` (every task and knob)
//! and `edge`, on textured synthetic pairs, the shared real KITTI frame and adversarial inputs,
//! and for the bundled model (models/) on the README's pair.

use burn::tensor::Device;
use image::RgbImage;
use s3m_core::classes::VKITTI2;
use s3m_tests::int8::{assert_bit_exact, core_run, quantised};
use s3m_tests::parity::stereo_pair;
use s3m_trainer::config::{ModelConfig, Preset, Task};
use s3m_trainer::export::{Precision, export};
use s3m_trainer::model::network::S3mNet;
use s3m_trainer::quant::export::{QuantError, quantise};

fn float_file(cfg: &ModelConfig, seed: u64) -> Vec<u8> {
    let device = Device::flex();
    device.seed(seed);
    let net = S3mNet::new(cfg, &device).expect("valid config");
    export(&net, &VKITTI2, Precision::F32)
}

fn tiny(task: Task) -> ModelConfig {
    let mut cfg = Preset::Tiny.config(VKITTI2.len());
    cfg.task = task;
    cfg
}

/// Two calibration pairs unlike the test pairs (other seeds and shifts).
fn calib(h: u32, w: u32) -> Vec<(RgbImage, RgbImage)> {
    vec![stereo_pair(h, w, 2, 100), stereo_pair(h, w, 5, 101)]
}

#[test]
fn tiny_is_bit_exact_for_every_task_and_odd_sizes() {
    for (i, task) in Task::ALL.into_iter().enumerate() {
        let q = quantised(&float_file(&tiny(task), 60 + i as u64), &calib(64, 96));
        for (h, w) in [(64, 96), (37, 70)] {
            let n = assert_bit_exact(
                &format!("tiny {task} {h}x{w}"),
                &q,
                &stereo_pair(h, w, 3, 7),
            );
            assert!(n > 20, "tiny {task}: only {n} taps");
        }
    }
}

#[test]
fn edge_is_bit_exact() {
    let mut cfg = Preset::Edge.config(VKITTI2.len());
    cfg.task = Task::Joint;
    let q = quantised(&float_file(&cfg, 70), &calib(64, 128));
    assert_bit_exact("edge 64x128", &q, &stereo_pair(64, 128, 4, 8));
}

/// The file the vehicle runs: the committed int8 model on the README's pair (samples/street).
#[test]
fn bundled_model_is_bit_exact_on_the_sample_pair() {
    let root = s3m_tests::repo_root();
    let png = |side: &str| {
        image::open(root.join(format!("samples/street/{side}.png")))
            .unwrap_or_else(|e| panic!("samples/street/{side}.png: {e}"))
            .to_rgb8()
    };
    let file = std::fs::read(root.join("models/edge-synthetic-int8.safetensors")).unwrap();
    let taps = assert_bit_exact("bundled int8", &file, &(png("left"), png("right")));
    assert!(taps > 100, "only {taps} taps compared");
}

#[test]
fn every_open_knob_is_bit_exact_or_refused_by_name() {
    for (what, cfg) in s3m_tests::knob_variants(tiny(Task::Joint)) {
        let float = float_file(&cfg, 80);
        if what == "instance norm" {
            let err = quantise(&float, &Default::default(), &options()).unwrap_err();
            assert!(
                matches!(err, QuantError::Unsupported(_))
                    && err.to_string().contains("instance norm"),
                "{what}: {err}"
            );
            continue;
        }
        let q = quantised(&float, &calib(40, 72));
        assert_bit_exact(what, &q, &stereo_pair(40, 72, 3, 11));
    }
}

fn options() -> s3m_trainer::quant::export::Options {
    s3m_trainer::quant::export::Options {
        ranges: s3m_trainer::quant::calibrate::RangeMethod::MinMax,
        weights: s3m_trainer::quant::export::WeightClip::Max,
        source: "test".into(),
    }
}

/// Black, white, a saturated 0/255 checkerboard per channel, and uniform noise: every
/// accumulator, saturation and table edge the textured pairs may not reach.
#[test]
fn adversarial_inputs_are_bit_exact() {
    let q = quantised(&float_file(&tiny(Task::Joint), 90), &calib(48, 80));
    let (h, w) = (48, 80);
    let flat = |v: u8| RgbImage::from_pixel(w, h, image::Rgb([v, v, v]));
    let checker = RgbImage::from_fn(w, h, |x, y| {
        let on = (x + y) % 2 == 0;
        image::Rgb([if on { 255 } else { 0 }, if on { 0 } else { 255 }, 255])
    });
    let mut state = 12345u64;
    let mut noise = || {
        RgbImage::from_fn(w, h, |_, _| {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
            let b = state.to_le_bytes();
            image::Rgb([b[5], b[6], b[7]])
        })
    };
    let cases = [
        ("black", (flat(0), flat(0))),
        ("white", (flat(255), flat(255))),
        ("checkerboard", (checker.clone(), checker)),
        ("noise", (noise(), noise())),
        ("black vs white", (flat(0), flat(255))),
    ];
    for (what, pair) in cases {
        assert_bit_exact(what, &q, &pair);
    }
}

/// A 96×192 crop of the shared KITTI 2015 frame (the same window of both views).
#[test]
fn the_real_kitti_frame_is_bit_exact() {
    let Some(root) = s3m_tests::shared_data("the_real_kitti_frame_is_bit_exact") else {
        return;
    };
    let dir = root.join("kitti2015/training");
    let read = |sub: &str| {
        let img = image::open(dir.join(sub).join("000000_10.png"))
            .expect("the shared KITTI frame")
            .to_rgb8();
        image::imageops::crop_imm(&img, 500, 200, 192, 96).to_image()
    };
    let pair = (read("image_2"), read("image_3"));
    let q = quantised(
        &float_file(&tiny(Task::Joint), 95),
        std::slice::from_ref(&pair),
    );
    assert_bit_exact("KITTI 000000_10 crop", &q, &pair);
}

/// The int8 file is a quarter of the f32 one, loads in the core, and its scratch is smaller.
#[test]
fn int8_files_are_small_and_need_less_scratch() {
    let cfg = tiny(Task::Joint);
    let float = float_file(&cfg, 96);
    let q = quantised(&float, &calib(40, 72));
    assert!(q.len() * 3 < float.len(), "{} vs {}", q.len(), float.len());
    let (mut ft, mut it) = (s3m_core::TensorTable::new(), s3m_core::TensorTable::new());
    let (f, i) = (
        s3m_core::Model::new(&float, &mut ft).unwrap(),
        s3m_core::Model::new(&q, &mut it).unwrap(),
    );
    let (fs, is) = (
        f.scratch_bytes(384, 1248).unwrap(),
        i.scratch_bytes(384, 1248).unwrap(),
    );
    assert!(is * 2 < fs, "int8 scratch {is} vs f32 {fs}");
    let run = core_run(&q, &stereo_pair(40, 72, 3, 12));
    assert_eq!(run.high_water, run.scratch_bytes);
}

/// `s3m-train golden`'s directory, read back as plain safetensors + PNGs (nothing of the
/// trainer), against the core: every tap and both outputs, bit for bit.
#[test]
fn golden_vectors_from_files_match_the_core() {
    use safetensors::{Dtype, SafeTensors};
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("tiny-int8.safetensors");
    let q = quantised(&float_file(&tiny(Task::Joint), 97), &calib(64, 128));
    std::fs::write(&model, &q).unwrap();
    let out = dir.path().join("golden");
    let written = s3m_trainer::golden::write(&s3m_trainer::golden::GoldenArgs {
        model: model.clone(),
        out: out.clone(),
        left: None,
        right: None,
    })
    .unwrap();
    let read = |n: &str| image::open(out.join(n)).unwrap().to_rgb8();
    let pair = (read("left.png"), read("right.png"));
    let bytes = std::fs::read(out.join("golden.safetensors")).unwrap();
    let golden = SafeTensors::deserialize(&bytes).unwrap();
    let mut taps: Vec<_> = golden
        .tensors()
        .into_iter()
        .filter(|(n, _)| !n.starts_with("output:"))
        .collect();
    taps.sort_by(|a, b| a.0.cmp(&b.0));
    let core = core_run(&q, &pair);
    assert_eq!(taps.len(), written.taps);
    assert_eq!(taps.len(), core.taps.len(), "tap count");
    let ints = |v: &safetensors::tensor::TensorView| -> Vec<i64> {
        let d = v.data();
        match v.dtype() {
            Dtype::I8 => d.iter().map(|&b| i64::from(b as i8)).collect(),
            Dtype::U8 => d.iter().map(|&b| i64::from(b)).collect(),
            Dtype::I16 => d
                .chunks_exact(2)
                .map(|b| i64::from(i16::from_le_bytes([b[0], b[1]])))
                .collect(),
            Dtype::I32 => d
                .chunks_exact(4)
                .map(|b| i64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])))
                .collect(),
            other => panic!("golden dtype {other:?}"),
        }
    };
    for ((name, view), c) in taps.iter().zip(&core.taps) {
        let (index, tap) = name.split_once(':').unwrap();
        assert_eq!(tap, c.name, "golden {index}");
        assert_eq!(view.shape(), &c.shape[..], "golden {name}");
        assert!(ints(view) == c.data, "golden {name}: the core differs");
    }
    let disparity: Vec<i64> = core
        .disparity
        .iter()
        .map(|&v| (f64::from(v) * 65536.0) as i64)
        .collect();
    assert_eq!(ints(&golden.tensor("output:disparity").unwrap()), disparity);
    let labels: Vec<i64> = core.labels.iter().map(|&l| i64::from(l)).collect();
    assert_eq!(ints(&golden.tensor("output:labels").unwrap()), labels);
}
