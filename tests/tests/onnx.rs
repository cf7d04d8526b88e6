//! The ONNX export (`s3m_trainer::export::onnx`) against the core: the graph passes ONNX's full
//! check, and ONNX Runtime's outputs on the bundled sample pair equal the core's f32 outputs.
//! ONNX Runtime comes from PyPI into a venv (scripts/onnxruntime.sh); where it cannot be
//! installed the test skips and says so, except under CI=true, where it fails.

use image::RgbImage;
use s3m::onnx::Session;
use s3m_core::net::Outputs;
use s3m_core::{Model, TensorTable};
use s3m_tests::parity::image;
use s3m_tests::repo_root;
use s3m_trainer::config::Preset;
use s3m_trainer::export::onnx::{Activations, Size, Storage};
use s3m_trainer::export::{Precision, onnx, random_model};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The venv's python, or `None` (skip) where it cannot be made outside CI.
fn python() -> Option<PathBuf> {
    let out = Command::new("bash")
        .arg(repo_root().join("scripts/onnxruntime.sh"))
        .output()
        .expect("bash runs");
    if out.status.success() {
        let path = String::from_utf8_lossy(&out.stdout).trim().to_string();
        return Some(PathBuf::from(path));
    }
    let why = String::from_utf8_lossy(&out.stderr);
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "scripts/onnxruntime.sh failed under CI=true: {why}"
    );
    eprintln!("SKIPPED: ONNX Runtime could not be installed (scripts/onnxruntime.sh: {why})");
    None
}

fn sample_pair() -> (RgbImage, RgbImage) {
    let read = |side: &str| {
        let path = repo_root().join(format!("samples/street/{side}.png"));
        s3m_data::read_rgb(&path).expect("the bundled sample reads")
    };
    (read("left"), read("right"))
}

/// Disparity, logits and labels of one run.
struct Run {
    disparity: Vec<f32>,
    logits: Vec<f32>,
    labels: Vec<u8>,
}

fn core_run(file: &[u8], (l, r): &(RgbImage, RgbImage)) -> Run {
    let (w, h) = (l.width() as usize, l.height() as usize);
    let mut table = TensorTable::new();
    let model = Model::new(file, &mut table).expect("the file loads");
    let classes = model.config().classes;
    let mut scratch = vec![0.0f32; model.scratch_len(h, w).expect("scratch size")];
    let mut run = Run {
        disparity: vec![0.0; h * w],
        logits: vec![0.0; classes * h * w],
        labels: vec![0; h * w],
    };
    let mut out = Outputs {
        disparity: Some(&mut run.disparity),
        labels: Some(&mut run.labels),
        logits: Some(&mut run.logits),
    };
    model
        .infer(&image(l), &image(r), &mut scratch, &mut out, &mut ())
        .expect("the core runs");
    run
}

/// ONNX Runtime's run of `graph` (checked in full first) on `pair`.
fn onnx_run(python: &Path, graph: &[u8], (l, r): &(RgbImage, RgbImage)) -> Run {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let size = (l.width() as usize, l.height() as usize);
    let mut session = Session::start(python, graph, size, dir.path().join("ort"))
        .expect("ONNX Runtime checks and loads the graph");
    let out = session.run(l, r).expect("ONNX Runtime runs the graph");
    Run {
        disparity: out.disparity.expect("a disparity output"),
        logits: out.logits.expect("a logits output"),
        labels: out.labels.expect("a labels output"),
    }
}

/// Largest |a − b| and, relative to the largest |b|, of the logits.
fn max_diff(a: &[f32], b: &[f32]) -> (f32, f32) {
    assert_eq!(a.len(), b.len(), "output sizes");
    let d = a
        .iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max);
    let m = b.iter().map(|v| v.abs()).fold(0.0, f32::max);
    (d, d / m.max(f32::MIN_POSITIVE))
}

#[test]
fn onnx_runtime_computes_what_the_core_computes() {
    let Some(python) = python() else { return };
    let pair = sample_pair();
    let (w, h) = (pair.0.width() as usize, pair.0.height() as usize);
    let bundled = std::fs::read(repo_root().join("models/edge-synthetic-f16.safetensors"))
        .expect("the bundled f16 model");
    let tiny = random_model(Preset::Tiny, 11, false).expect("a random tiny model");
    for (name, file, precision) in [
        ("tiny", &tiny, Precision::F32),
        ("bundled", &bundled, Precision::F32),
        ("bundled", &bundled, Precision::F16),
    ] {
        let size = Size::Fixed {
            height: h,
            width: w,
        };
        let graph = onnx::export(file, size, Storage::Float(precision)).expect("the export");
        let got = onnx_run(&python, &graph.bytes, &pair);
        agree(&format!("{name} {precision}"), &got, &core_run(file, &pair));
    }
}

/// RAFT-Stereo's geometries (separate instance-norm feature encoder, 2 and 3 GRU levels, the
/// slow-fast schedule, n_downsample 2 and 3) on a pair whose sides are no multiple of 32, so
/// the graph pads on every side. (`paper` matches as closely, 2e-5 px, but a random 162 M
/// parameter model takes most of a minute of CI to make.)
#[test]
fn raft_stereo_geometries_export_to_what_the_core_computes() {
    let Some(python) = python() else { return };
    let pair = s3m_synth::synthetic_pair(100, 70, 4, 3);
    for preset in [Preset::RaftRealtime, Preset::RaftSceneflow] {
        let file = random_model(preset, 5, false).expect("a random model");
        let size = Size::Fixed {
            height: 70,
            width: 100,
        };
        let graph = onnx::export(&file, size, Storage::Float(Precision::F32)).expect("the export");
        let got = onnx_run(&python, &graph.bytes, &pair);
        agree(&preset.to_string(), &got, &core_run(&file, &pair));
    }
}

/// ONNX Runtime's `got` is the core's `want`: disparity within 1e-3 px, logits within 1e-4 of
/// their largest magnitude, and the same labels except where the core's two best logits are
/// that close.
fn agree(what: &str, got: &Run, want: &Run) {
    let (disp, _) = max_diff(&got.disparity, &want.disparity);
    let (_, logits) = max_diff(&got.logits, &want.logits);
    let plane = want.labels.len();
    let scale = want.logits.iter().map(|v| v.abs()).fold(0.0, f32::max);
    let at = |p: usize, c: u8| want.logits[usize::from(c) * plane + p];
    let (mut differ, mut unexplained) = (0, 0);
    for (p, (&a, &b)) in got.labels.iter().zip(&want.labels).enumerate() {
        if a != b {
            differ += 1;
            if at(p, b) - at(p, a) > 1e-4 * scale {
                unexplained += 1;
            }
        }
    }
    eprintln!(
        "{what}: disparity {disp:.2e} px, logits {logits:.2e} relative, {differ} labels differ"
    );
    assert!(disp <= 1e-3, "{what}: disparity {disp} px from the core's");
    assert!(
        logits <= 1e-4,
        "{what}: logits {logits} (relative) from the core's"
    );
    assert_eq!(unexplained, 0, "{what}: labels differ beyond near-ties");
}

/// One graph for any size: ONNX Runtime runs the dynamic export of the bundled and the tiny
/// model at the sample's size and at one that pads on every side, as the core computes them.
#[test]
fn a_dynamic_graph_takes_any_size() {
    let Some(python) = python() else { return };
    let bundled = std::fs::read(repo_root().join("models/edge-synthetic-f16.safetensors"))
        .expect("the bundled f16 model");
    let tiny = random_model(Preset::Tiny, 11, false).expect("a random tiny model");
    let pairs = [sample_pair(), s3m_synth::synthetic_pair(100, 70, 4, 3)];
    for (name, file) in [("tiny", &tiny), ("bundled", &bundled)] {
        let graph =
            onnx::export(file, Size::Dynamic, Storage::Float(Precision::F32)).expect("the export");
        for pair in &pairs {
            let got = onnx_run(&python, &graph.bytes, pair);
            let what = format!("{name} dynamic at {}x{}", pair.0.width(), pair.0.height());
            agree(&what, &got, &core_run(file, pair));
        }
    }
}

/// The QDQ graph of the bundled model (its f16 file with the int8 file's calibration) in ONNX
/// Runtime against the core's int8 network: they differ where the core stays integer and the
/// graph float (qdq.rs says where), so only closely: disparity within 0.5 px at 99 % of the
/// pixels, labels equal at 99 %, and closer to the core's int8 than the core's float is.
#[test]
fn the_qdq_graph_follows_the_core_int8_network() {
    let Some(python) = python() else { return };
    let pair = sample_pair();
    let read =
        |f: &str| std::fs::read(repo_root().join("models").join(f)).expect("a bundled model");
    let (float, int8) = (
        read("edge-synthetic-f16.safetensors"),
        read("edge-synthetic-int8.safetensors"),
    );
    let size = Size::Fixed {
        height: pair.0.height() as usize,
        width: pair.0.width() as usize,
    };
    let export = |a| onnx::export(&float, size, Storage::Int8(&int8, a)).expect("the QDQ export");
    let graph = export(Activations::Calibrated);
    let want = core_run(&int8, &pair);
    let n = want.disparity.len() as f64;
    // Shares of disparities within 0.5 px and of equal labels.
    let shares = |r: &Run| {
        let close = r
            .disparity
            .iter()
            .zip(&want.disparity)
            .filter(|(a, b)| (*a - *b).abs() <= 0.5);
        let same = r.labels.iter().zip(&want.labels).filter(|(a, b)| a == b);
        (close.count() as f64 / n, same.count() as f64 / n)
    };
    let (close, same) = shares(&onnx_run(&python, &graph.bytes, &pair));
    let (f_close, f_same) = shares(&core_run(&float, &pair));
    // TensorRT's variant halves the resolution of every one-sided map, so it is a coarser
    // quantisation of its own (measured 87.3 % and 94.4 %; docs/onnx.md).
    let symmetric = export(Activations::Symmetric);
    let (s_close, s_same) = shares(&onnx_run(&python, &symmetric.bytes, &pair));
    eprintln!(
        "symmetric QDQ: {:.2} %, {:.2} %",
        100.0 * s_close,
        100.0 * s_same
    );
    assert!(
        s_close >= 0.85 && s_same >= 0.92,
        "symmetric QDQ: {s_close}, {s_same}"
    );
    eprintln!(
        "against the core's int8: QDQ {:.2} % of disparities within 0.5 px, {:.2} % of labels equal; core f16 {:.2} %, {:.2} %",
        100.0 * close,
        100.0 * same,
        100.0 * f_close,
        100.0 * f_same
    );
    assert!(
        close >= 0.99,
        "{:.2} % of disparities within 0.5 px",
        100.0 * close
    );
    assert!(same >= 0.99, "{:.2} % of labels equal", 100.0 * same);
    assert!(
        close > f_close && same > f_same,
        "the QDQ graph is no closer to int8 than the float network"
    );
}
