//! Whole-model tests of the int8 path on hand-built int8 files: the tensors a config needs are
//! found by asking the loader (each `TensorMissing` / `TensorShape` names one), filled with
//! seeded values of plausible scales, and written as a safetensors file with its checksum.

extern crate std;

use super::*;
use crate::exec::tests::Threads;
use crate::exec::{Executor, Serial};
use crate::file::{INTEGER_SCHEME, crc32};
use crate::int8::ops::testing::Rng;
use crate::name::Name;
use crate::net::input::Image;
use crate::net::{Observer, Outputs, Stage, Stats, TapData};
use std::collections::BTreeMap;
use std::format;
use std::string::{String, ToString};
use std::vec::Vec;

/// Stereo-only, two GRU levels, two correlation levels.
const STEREO: &str = r#"{"preset":"micro","task":"stereoonly","encoder":{"widths":[8,8,12,12],"n_downsample":2,"norm":"batch","matching_norm":"batch","matching_channels":8},"corr":{"levels":2,"radius":1,"implementation":"reg"},"update":{"gru_levels":2,"hidden":8,"motion":[4,4,4,4],"head_hidden":8,"slow_fast":false,"train_iters":2,"test_iters":2},"ffa":{"disparity_encoder":{"block":"basic","blocks":[1,1,1,1],"stem":4,"widths":[4,4,4,4]},"taps":[1,3,4],"fusion":"add","detach_disparity":false},"classes":3,"max_disparity":192.0}"#;

/// `STEREO` with `from` replaced by `to`.
fn variant(from: &str, to: &str) -> String {
    assert!(STEREO.contains(from), "{from}");
    STEREO.replacen(from, to, 1)
}

/// A tensor of the file being built.
#[derive(Clone)]
struct Spec {
    dtype: &'static str,
    shape: Vec<usize>,
    data: Vec<u8>,
}

/// The dtype a tensor name has in the scheme's table.
fn dtype_of(name: &str) -> &'static str {
    if name.ends_with(".weight") {
        "I8"
    } else if name.starts_with("tables.") {
        "I16"
    } else {
        "I32"
    }
}

fn le(v: &[i32]) -> Vec<u8> {
    v.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Plausible values (outputs spread over the int8 range rather than saturated) for `name`.
fn values(name: &str, shape: &[usize], rng: &mut Rng) -> Vec<u8> {
    let n: usize = shape.iter().product();
    let q = |t: i64, rng: &mut Rng| [rng.range(1 << 30, (1 << 31) - 1) as i32, t as i32];
    if name.ends_with(".weight") {
        return (0..n).map(|_| rng.range(-127, 127) as i8 as u8).collect();
    }
    if let Some(g) = name.strip_prefix("tables.") {
        let f = |x: f64| match g {
            "sigmoid" => 1.0 / (1.0 + (-x).exp()),
            _ => x.tanh(),
        };
        return (0..n)
            .flat_map(|j| {
                let x = (128.0 * j as f64 - 32768.0) / 4096.0;
                let v = (32768.0 * f(x)).round_ties_even().clamp(-32768.0, 32767.0) as i16;
                v.to_le_bytes()
            })
            .collect();
    }
    if name == "stereo.upsample.exp" {
        let e: Vec<i32> = (0..n)
            .map(|i| (65536.0 * (-(i as f64) * 0.05).exp()).round() as i32)
            .collect();
        return le(&e);
    }
    if name.ends_with(".bias") {
        let b: Vec<i32> = (0..n).map(|_| rng.range(-3000, 3000) as i32).collect();
        return le(&b);
    }
    if name.ends_with(".zero") {
        return le(&std::vec![0; n]);
    }
    if name.ends_with(".add") {
        let (x, y, o) = (q(32, rng), q(32, rng), q(50, rng));
        return le(&[0, x[0], x[1], 0, y[0], y[1], o[0], o[1], 0]);
    }
    // `.requant`: a conv's by its output kind and fan-in, a point's by what it reads.
    let conv = name.trim_end_matches(".requant");
    let q12 = ["convz", "convr", "convq", "zqr", "hidden.conv"];
    let t = if q12.iter().any(|s| conv.ends_with(s)) {
        32
    } else if conv.ends_with("flow_head.conv2") {
        29
    } else if conv == "stereo.corr" {
        48
    } else if conv == "stereo.flow" || conv == "ffa.disparity" {
        45
    } else if conv.ends_with(".hidden") {
        40
    } else if conv.ends_with(".pool") {
        43
    } else {
        39
    };
    let rows = shape.first().copied().unwrap_or(0);
    // The lookup's level k sums 2^k columns: 2^−k more in its multiplier.
    let level = |k: usize| if conv == "stereo.corr" { k as i64 } else { 0 };
    let v: Vec<i32> = (0..rows).flat_map(|k| q(t + level(k), rng)).collect();
    le(&v)
}

/// A whole file: header with the int8 metadata, data, checksum.
fn build(config: &str, tensors: &BTreeMap<String, Spec>, scheme: &str) -> Vec<u8> {
    build_as(config, tensors, "int8", scheme)
}

fn build_as(
    config: &str,
    tensors: &BTreeMap<String, Spec>,
    precision: &str,
    scheme: &str,
) -> Vec<u8> {
    let config = config.replace('"', r#"\""#);
    let mut header = format!(
        concat!(
            r#"{{"__metadata__":{{"format":"s3m","format_version":"1","config":"{}","#,
            r#""classes":"[\"a\",\"b\",\"c\"]","class_colors":"[[1,2,3],[4,5,6],[7,8,9]]","#,
            r#""input_normalisation":"{{\"layout\":\"rgb8\",\"scale\":0.007843138,\"offset\":-1.0}}","#,
            r#""norm_epsilon":"1e-5","precision":"{}","integer_scheme":"{}","#,
            r#""checksum":"crc32:00000000"}}"#
        ),
        config, precision, scheme
    );
    let mut data = Vec::new();
    for (name, t) in tensors {
        let shape: Vec<String> = t.shape.iter().map(|d| d.to_string()).collect();
        let begin = data.len();
        data.extend_from_slice(&t.data);
        header.push_str(&format!(
            r#","{name}":{{"dtype":"{}","shape":[{}],"data_offsets":[{begin},{}]}}"#,
            t.dtype,
            shape.join(","),
            data.len()
        ));
    }
    header.push('}');
    while (8 + header.len()) % 8 != 0 {
        header.push(' ');
    }
    let mut file = Vec::new();
    file.extend_from_slice(&(header.len() as u64).to_le_bytes());
    file.extend_from_slice(header.as_bytes());
    file.extend_from_slice(&data);
    crc32::seal(&mut file).expect("the header holds the checksum entry");
    file
}

/// Every tensor `config` needs, found by asking the loader.
fn tensors_for(config: &str, seed: u64) -> BTreeMap<String, Spec> {
    let mut rng = Rng::new(seed);
    let mut t: BTreeMap<String, Spec> = BTreeMap::new();
    for _ in 0..10_000 {
        let file = build(config, &t, INTEGER_SCHEME);
        match Int8Model::new(&file, &mut TensorTable::new()) {
            Ok(_) => return t,
            Err(Error::TensorMissing { name }) => {
                let name = name.as_str().to_string();
                let spec = Spec {
                    dtype: dtype_of(&name),
                    shape: std::vec![0],
                    data: Vec::new(),
                };
                t.insert(name, spec);
            }
            Err(Error::TensorShape { name, expected, .. }) => {
                let name = name.as_str().to_string();
                let shape = expected.as_slice().to_vec();
                let data = values(&name, &shape, &mut rng);
                t.insert(
                    name.clone(),
                    Spec {
                        dtype: dtype_of(&name),
                        shape,
                        data,
                    },
                );
            }
            Err(e) => panic!("{e}"),
        }
    }
    panic!("no fixed point");
}

/// Records stages and taps (name, shape, type, a hash of the data).
#[derive(Default)]
struct Recorder {
    stages: Vec<Stage>,
    taps: Vec<(String, [usize; 3], char, u64)>,
}

impl Observer for Recorder {
    fn stage(&mut self, stage: Stage) {
        self.stages.push(stage);
    }
    fn wants_taps(&self) -> bool {
        true
    }
    fn tap(&mut self, name: &str, shape: [usize; 3], data: TapData<'_>) {
        let (kind, len, hash) = match data {
            TapData::F32(d) => (
                'f',
                d.len(),
                d.iter()
                    .fold(0u64, |h, v| h.wrapping_mul(31) ^ v.to_bits() as u64),
            ),
            TapData::I8(d) => (
                'b',
                d.len(),
                d.iter()
                    .fold(0u64, |h, &v| h.wrapping_mul(31) ^ v as u8 as u64),
            ),
            TapData::I16(d) => (
                'h',
                d.len(),
                d.iter()
                    .fold(0u64, |h, &v| h.wrapping_mul(31) ^ v as u16 as u64),
            ),
            TapData::I32(d) => (
                'i',
                d.len(),
                d.iter()
                    .fold(0u64, |h, &v| h.wrapping_mul(31) ^ v as u32 as u64),
            ),
        };
        assert_eq!(len, shape.iter().product::<usize>(), "{name}");
        self.taps.push((name.to_string(), shape, kind, hash));
    }
}

/// A textured pair: the right image is the left shifted by a few pixels.
fn pair(h: usize, w: usize) -> (Vec<u8>, Vec<u8>) {
    let px =
        |x: usize, y: usize, c: usize| (((x * 37 + y * 91 + c * 53) % 251) ^ ((x * y) % 7)) as u8;
    let left: Vec<u8> = (0..h * w * 3)
        .map(|i| px(i / 3 % w, i / 3 / w, i % 3))
        .collect();
    let right: Vec<u8> = (0..h * w * 3)
        .map(|i| px(i / 3 % w + 3, i / 3 / w, i % 3))
        .collect();
    (left, right)
}

struct Run {
    disparity: Vec<f32>,
    labels: Vec<u8>,
    logits: Vec<f32>,
    stats: Stats,
    rec: Recorder,
}

fn run(model: &Int8Model, h: usize, w: usize) -> Run {
    run_on(model, h, w, &Serial)
}

/// `model` on the test pair, its convs split over `exec`'s workers.
fn run_on(model: &Int8Model, h: usize, w: usize, exec: &dyn Executor) -> Run {
    let (l, r) = pair(h, w);
    let (left, right) = (
        Image {
            width: w,
            height: h,
            rgb: &l,
        },
        Image {
            width: w,
            height: h,
            rgb: &r,
        },
    );
    let classes = model.config().classes;
    let (mut disparity, mut labels, mut logits) = (
        std::vec![f32::NAN; h * w],
        std::vec![255u8; h * w],
        std::vec![f32::NAN; classes * h * w],
    );
    let bytes = model.scratch_bytes_on(h, w, exec).unwrap();
    let mut scratch = std::vec![0.0f32; bytes.div_ceil(4)];
    let mut rec = Recorder::default();
    let mut out = Outputs {
        disparity: Some(&mut disparity),
        labels: Some(&mut labels),
        logits: Some(&mut logits),
    };
    let stats = model
        .infer_on(&left, &right, &mut scratch, &mut out, &mut rec, exec)
        .unwrap();
    // Too small by one element: refused before anything runs.
    scratch.pop();
    let e = model.infer_on(
        &left,
        &right,
        &mut scratch,
        &mut Outputs::default(),
        &mut (),
        exec,
    );
    assert!(matches!(e, Err(Error::ScratchTooSmall { .. })), "{e:?}");
    Run {
        disparity,
        labels,
        logits,
        stats,
        rec,
    }
}

#[test]
fn a_stereo_file_loads_runs_and_taps_every_layer_in_order() {
    let tensors = tensors_for(STEREO, 1);
    let file = build(STEREO, &tensors, INTEGER_SCHEME);
    let mut table = TensorTable::new();
    let model = Int8Model::new(&file, &mut table).unwrap();
    let (h, w) = (45, 70);
    let r = run(&model, h, w);
    let bytes = model.scratch_bytes(h, w).unwrap();
    assert_eq!(r.stats.scratch_high_water, bytes);
    assert_eq!(model.scratch_len(h, w).unwrap() * 4, bytes);
    let macs = model.conv_macs(h, w).unwrap();
    assert_eq!(r.stats.conv_macs, macs);
    // The network runs on the input padded to 64×96; at twice its sides, four times the MACs.
    assert_eq!(model.conv_macs(64, 96).unwrap(), macs);
    assert_eq!(model.conv_macs(128, 192).unwrap(), 4 * macs);
    // Disparity written (q/2^16 of an i32: finite), logits and labels left alone.
    assert!(r.disparity.iter().all(|d| d.is_finite()));
    assert!(
        r.disparity.iter().any(|&d| d != r.disparity[0]),
        "a constant disparity"
    );
    assert!(r.logits.iter().all(|v| v.is_nan()) && r.labels.iter().all(|&l| l == 255));
    assert_eq!(
        r.rec.stages,
        [
            Stage::Input,
            Stage::Encoder,
            Stage::Correlation,
            Stage::Update,
            Stage::Upsample,
            Stage::Output
        ]
    );

    let names: Vec<&str> = r.rec.taps.iter().map(|t| t.0.as_str()).collect();
    assert_eq!(names.first(), Some(&"stereo.encoder.stem.conv"));
    assert_eq!(names.last(), Some(&"stereo.upsample"));
    // Every conv and add of the file is a tap; the left and right encoders tap the same names.
    for name in tensors.keys() {
        if let Some(conv) = name.strip_suffix(".weight") {
            assert!(names.contains(&conv), "{conv} not tapped");
        }
        if let Some(add) = name.strip_suffix(".add") {
            assert!(names.contains(&add), "{add} not tapped");
        }
    }
    let count = |n: &str| names.iter().filter(|&&t| t == n).count();
    assert_eq!(count("stereo.encoder.stem.conv"), 2);
    assert_eq!(count("stereo.encoder.layer3.1"), 2);
    assert_eq!(count("stereo.encoder.layer4.1"), 1);
    assert_eq!(count("stereo.encoder.matching_conv"), 2);
    for per_iteration in [
        "stereo.corr",
        "stereo.flow",
        "stereo.update.grus.0",
        "stereo.update.grus.1",
    ] {
        assert_eq!(count(per_iteration), 2, "{per_iteration}");
    }
    assert_eq!(count("stereo.update.mask_head.conv2"), 1);
    let at = |n: &str| names.iter().position(|&t| t == n).unwrap();
    assert!(at("stereo.encoder.context.0.hidden.conv") < at("stereo.encoder.context.0.hidden"));
    assert!(at("stereo.encoder.context.0.hidden") < at("stereo.encoder.context.0.zqr"));
    assert!(at("stereo.corr") < at("stereo.update.grus.1.convz"));
    assert!(at("stereo.update.grus.1") < at("stereo.update.motion.corr1"));
    assert!(at("stereo.update.grus.0") < at("stereo.update.flow_head.conv1"));
    assert!(at("stereo.update.flow_head.conv2") < at("stereo.flow"));
    // Tap shapes and types: the lookup int8, the state Q0.15, the field and D Q16.16.
    let tap = |n: &str| r.rec.taps.iter().find(|t| t.0 == n).unwrap();
    let (hp, wp) = (64, 96);
    assert_eq!(
        (tap("stereo.corr").1, tap("stereo.corr").2),
        ([6, hp / 4, wp / 4], 'b')
    );
    assert_eq!(tap("stereo.update.grus.0").2, 'h');
    assert_eq!(tap("stereo.update.grus.0.convz").2, 'h');
    assert_eq!(
        (tap("stereo.flow").1, tap("stereo.flow").2),
        ([1, hp / 4, wp / 4], 'i')
    );
    assert_eq!(
        (tap("stereo.upsample").1, tap("stereo.upsample").2),
        ([1, hp, wp], 'i')
    );
    assert_eq!(
        tap("stereo.update.mask_head.conv2").1,
        [9 * 16, hp / 4, wp / 4]
    );

    // Deterministic, and the same with or without taps.
    let again = run(&model, h, w);
    assert_eq!(again.rec.taps, r.rec.taps);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&again.disparity), bits(&r.disparity));
}

#[test]
fn loading_names_what_is_missing_unused_or_out_of_range() {
    let tensors = tensors_for(STEREO, 2);
    let error = |t: &BTreeMap<String, Spec>| {
        Int8Model::new(&build(STEREO, t, INTEGER_SCHEME), &mut TensorTable::new()).unwrap_err()
    };
    let name = |s: &str| Name::from(s);

    let mut missing = tensors.clone();
    missing.remove("stereo.update.grus.1.convq.requant");
    assert_eq!(
        error(&missing),
        Error::TensorMissing {
            name: name("stereo.update.grus.1.convq.requant")
        }
    );
    let mut extra = tensors.clone();
    let zero = extra["stereo.flow.zero"].clone();
    extra.insert("ffa.add.0.add".into(), zero);
    assert_eq!(
        error(&extra),
        Error::UnusedTensor {
            name: name("ffa.add.0.add")
        }
    );

    let mut bad = tensors.clone();
    bad.get_mut("stereo.encoder.layer2.0.conv1.requant")
        .unwrap()
        .data[..4]
        .copy_from_slice(&5i32.to_le_bytes());
    assert_eq!(
        error(&bad),
        Error::QuantParam {
            name: name("stereo.encoder.layer2.0.conv1.requant")
        }
    );
    let mut bad = tensors.clone();
    bad.get_mut("stereo.corr.zero").unwrap().data = le(&[128]);
    assert_eq!(
        error(&bad),
        Error::QuantParam {
            name: name("stereo.corr.zero")
        }
    );
    let mut bad = tensors.clone();
    // A Q3.12 conv's output zero point must be 0.
    bad.get_mut("stereo.update.grus.0.convz.zero").unwrap().data = le(&[0, 3]);
    assert_eq!(
        error(&bad),
        Error::QuantParam {
            name: name("stereo.update.grus.0.convz.zero")
        }
    );
    let mut bad = tensors.clone();
    bad.get_mut("stereo.upsample.exp").unwrap().data[..4].copy_from_slice(&65535i32.to_le_bytes());
    assert_eq!(
        error(&bad),
        Error::QuantParam {
            name: name("stereo.upsample.exp")
        }
    );
    let mut bad = tensors.clone();
    let b = bad.get_mut("stereo.encoder.stem.conv.bias").unwrap();
    b.dtype = "I16";
    b.shape = std::vec![b.data.len() / 2];
    assert!(matches!(error(&bad), Error::TensorShape { .. }));
    let mut bad = tensors.clone();
    let b = bad.get_mut("stereo.encoder.stem.conv.bias").unwrap();
    b.dtype = "I16";
    b.data.truncate(b.data.len() / 2);
    assert_eq!(
        error(&bad),
        Error::TensorDtype {
            name: name("stereo.encoder.stem.conv.bias")
        }
    );

    assert_eq!(
        Int8Model::new(
            &build(STEREO, &tensors, "s3m-int8/0"),
            &mut TensorTable::new()
        )
        .unwrap_err(),
        Error::IntegerScheme {
            found: name("s3m-int8/0"),
            supported: INTEGER_SCHEME
        }
    );
    // Instance norm in the matching head: not in the scheme.
    let paper = variant(
        r#""matching_norm":"batch""#,
        r#""matching_norm":"instance""#,
    );
    assert!(matches!(
        Int8Model::new(
            &build(&paper, &tensors, INTEGER_SCHEME),
            &mut TensorTable::new()
        ),
        Err(Error::Unsupported { .. })
    ));
    // Nor is the separate feature encoder (even with batch norm).
    let separate = variant(
        r#""matching_channels":8}"#,
        r#""matching_channels":8,"shared_backbone":false}"#,
    );
    assert!(matches!(
        Int8Model::new(
            &build(&separate, &tensors, INTEGER_SCHEME),
            &mut TensorTable::new()
        ),
        Err(Error::Unsupported { what }) if what.contains("shared_backbone false")
    ));
}

fn joint() -> String {
    variant(r#""task":"stereoonly""#, r#""task":"joint""#)
}

// Every task and knob as a test of its own: the harness runs them side by side (under QEMU in
// CI, one loop over them was most of the core suite's wall time).
#[test]
fn joint_runs_with_the_planned_scratch() {
    runs_with_the_planned_scratch(&joint(), 10);
}

#[test]
fn concat_fusion_runs_with_the_planned_scratch() {
    let config = joint().replace(r#""fusion":"add""#, r#""fusion":"concat""#);
    runs_with_the_planned_scratch(&config, 11);
}

#[test]
fn segmentation_only_runs_with_the_planned_scratch() {
    let config = joint().replace(r#""task":"joint""#, r#""task":"segmentationonly""#);
    runs_with_the_planned_scratch(&config, 12);
}

#[test]
fn three_gru_levels_run_with_the_planned_scratch() {
    runs_with_the_planned_scratch(&variant(r#""gru_levels":2"#, r#""gru_levels":3"#), 13);
}

#[test]
fn slow_fast_runs_with_the_planned_scratch() {
    runs_with_the_planned_scratch(&variant(r#""slow_fast":false"#, r#""slow_fast":true"#), 14);
}

#[test]
fn one_gru_level_at_one_eighth_runs_with_the_planned_scratch() {
    let config = variant(r#""gru_levels":2"#, r#""gru_levels":1"#)
        .replace(r#""n_downsample":2"#, r#""n_downsample":3"#);
    runs_with_the_planned_scratch(&config, 15);
}

#[test]
fn bottleneck_blocks_run_with_the_planned_scratch() {
    let config = joint().replace(r#""block":"basic""#, r#""block":"bottleneck""#);
    runs_with_the_planned_scratch(&config, 16);
}

/// `config` (tensors from `seed`) runs in exactly the scratch it plans, gives the same bits on
/// any number of workers, taps every conv, and its outputs have the task's form.
fn runs_with_the_planned_scratch(config: &str, seed: u64) {
    let tensors = tensors_for(config, seed);
    let file = build(config, &tensors, INTEGER_SCHEME);
    let mut table = TensorTable::new();
    let model = Int8Model::new(&file, &mut table).unwrap();
    let (h, w) = (33, 64);
    let r = run(&model, h, w);
    assert_eq!(
        r.stats.scratch_high_water,
        model.scratch_bytes(h, w).unwrap(),
        "{config}"
    );
    // Any number of workers: the same bits (each worker's rows in scratch of their own);
    // at twice the size the resizes and element-wise work are split too.
    for (workers, (h, w)) in [(2, (h, w)), (3, (h, w)), (2, (2 * h, 4 * w))] {
        let r = match h {
            33 => &r,
            _ => &run(&model, h, w),
        };
        let t = run_on(&model, h, w, &Threads(workers));
        let bits = |v: &[f32]| v.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&t.disparity),
            bits(&r.disparity),
            "{workers} workers {config}"
        );
        assert_eq!(
            bits(&t.logits),
            bits(&r.logits),
            "{workers} workers {config}"
        );
        assert_eq!(t.labels, r.labels, "{workers} workers {config}");
        assert!(t.stats.scratch_high_water >= r.stats.scratch_high_water);
        assert_eq!(t.stats.conv_macs, r.stats.conv_macs);
    }
    let cfg = model.config();
    let names: Vec<&str> = r.rec.taps.iter().map(|t| t.0.as_str()).collect();
    for name in tensors.keys() {
        if let Some(conv) = name.strip_suffix(".weight") {
            assert!(names.contains(&conv), "{conv} not tapped ({config})");
        }
    }
    if cfg.task.has_semantics() {
        assert_eq!(names.last(), Some(&"decoder.classifier"));
        assert!(r.labels.iter().all(|&l| usize::from(l) < cfg.classes));
        // The logits are integers (q − z), and the labels their first arg-max.
        for p in 0..h * w {
            let l: Vec<f32> = (0..cfg.classes).map(|c| r.logits[c * h * w + p]).collect();
            assert!(l.iter().all(|v| v.fract() == 0.0 && v.abs() <= 255.0));
            let best = l.iter().cloned().fold(f32::MIN, f32::max);
            assert_eq!(
                l.iter().position(|&v| v == best),
                Some(usize::from(r.labels[p]))
            );
        }
    }
    if cfg.task.has_stereo() {
        assert!(r.disparity.iter().all(|d| d.is_finite()));
        if cfg.task.has_semantics() {
            let d = names.iter().position(|&t| t == "ffa.disparity").unwrap();
            assert!(names[..d].contains(&"stereo.upsample"));
        }
    } else {
        assert!(r.disparity.iter().all(|d| d.is_nan()));
    }
    if cfg.task == crate::config::Task::Joint && cfg.ffa.fusion == crate::config::Fusion::Add {
        assert!(names.contains(&"ffa.add.4"));
    }
}

#[test]
fn a_float_file_is_not_an_int8_model() {
    let file = build_as(STEREO, &BTreeMap::new(), "f32", "none");
    assert_eq!(
        WeightFile::parse(&file, &mut TensorTable::new())
            .unwrap()
            .precision(),
        Precision::F32
    );
    assert_eq!(
        Int8Model::new(&file, &mut TensorTable::new()).unwrap_err(),
        Error::BadMetadata { key: "precision" }
    );
}
