//! The core's f32 (and f16-weight) forward pass against the trainer's Burn forward: `tiny`
//! and `edge`, every task, sizes that are and are not multiples of 32 (decision 18); and
//! against the official RAFT-Stereo on a checkpoint its code wrote (the trainer's fixture,
//! `scripts/raft-stereo-fixture.py`), imported and exported: the core's f32 disparity equals
//! the official forward's to 1e-4 px.

use burn::tensor::Device;
use image::RgbImage;
use s3m_core::classes::VKITTI2;
use s3m_core::net::Outputs;
use s3m_core::{Model, TensorTable};
use s3m_tests::parity::{Divergence, compare, image, stereo_pair};
use s3m_trainer::config::{Norm, Preset, Task};
use s3m_trainer::export::{Precision, class_table, export, round_to_f16};
use s3m_trainer::import::{Checkpoint, raft_stereo};
use s3m_trainer::model::network::S3mNet;
use std::path::Path;

fn device(seed: u64) -> Device {
    let device = Device::flex();
    device.seed(seed);
    device
}

fn check(what: &str, d: Divergence) {
    eprintln!("{what}: {d:?}");
    assert!(d.within_contract(), "{what}: {d:?}");
}

fn model(preset: Preset, task: Task, device: &Device) -> S3mNet {
    let mut cfg = preset.config(VKITTI2.len());
    cfg.task = task;
    S3mNet::new(&cfg, device).expect("preset config is valid")
}

#[test]
fn tiny_matches_burn_for_every_task_and_odd_sizes() {
    let device = device(41);
    for task in Task::ALL {
        let net = model(Preset::Tiny, task, &device);
        let file = export(&net, &VKITTI2, Precision::F32);
        for (h, w) in [(64, 96), (37, 70)] {
            let d = compare(&net, &file, &stereo_pair(h, w, 3, 7), &device);
            check(&format!("tiny {task} {h}x{w}"), d);
            if task.has_stereo() {
                assert!(
                    d.disparity_range > 1e-3,
                    "the disparity should not be all zeros: {d:?}"
                );
            }
        }
    }
}

/// RAFT-Stereo's separate feature encoder (instance norm, as its SceneFlow model) at tiny
/// widths: the core's f32 forward equals Burn's; int8 refuses it by name.
#[test]
fn a_separate_feature_encoder_matches_burn() {
    let device = device(44);
    for task in [Task::Joint, Task::StereoOnly] {
        let mut cfg = Preset::Tiny.config(VKITTI2.len());
        cfg.task = task;
        cfg.encoder.shared_backbone = false;
        cfg.encoder.matching_norm = Norm::Instance;
        let net = S3mNet::new(&cfg, &device).unwrap();
        assert!(net.stereo.as_ref().unwrap().encoder.matching_conv.is_none());
        let file = export(&net, &VKITTI2, Precision::F32);
        for (h, w) in [(64, 96), (37, 70)] {
            let d = compare(&net, &file, &stereo_pair(h, w, 3, 7), &device);
            check(&format!("tiny {task} separate {h}x{w}"), d);
            assert!(d.disparity_range > 1e-3, "{d:?}");
        }
        let mut table = TensorTable::new();
        let err = s3m_trainer::quant::plan::derive(&Model::new(&file, &mut table).unwrap())
            .unwrap_err()
            .to_string();
        assert!(err.contains("shared_backbone false"), "{err}");
    }
}

#[test]
fn edge_matches_burn() {
    let device = device(42);
    let net = model(Preset::Edge, Task::Joint, &device);
    let file = export(&net, &VKITTI2, Precision::F32);
    check(
        "edge 64x128",
        compare(&net, &file, &stereo_pair(64, 128, 4, 8), &device),
    );
    check(
        "edge 45x100",
        compare(&net, &file, &stereo_pair(45, 100, 2, 9), &device),
    );
}

#[test]
fn f16_files_match_burn_with_the_same_rounded_weights() {
    let device = device(43);
    for preset in [Preset::Tiny, Preset::Edge] {
        let net = round_to_f16(model(preset, Task::Joint, &device));
        let file = export(&net, &VKITTI2, Precision::F16);
        check(
            &format!("{preset} f16"),
            compare(&net, &file, &stereo_pair(40, 72, 3, 10), &device),
        );
    }
}

/// Every open knob (tests/src/lib.rs `knob_variants`) against Burn.
#[test]
fn every_open_knob_matches_burn() {
    let device = device(44);
    let variants = s3m_tests::knob_variants(Preset::Tiny.config(VKITTI2.len()));
    for (what, cfg) in variants {
        let net = S3mNet::new(&cfg, &device).expect(what);
        let file = export(&net, &VKITTI2, Precision::F32);
        check(
            what,
            compare(&net, &file, &stereo_pair(40, 72, 3, 11), &device),
        );
    }
}

fn raft_fixture(name: &str) -> Checkpoint {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../trainer/tests/fixtures/raft-stereo");
    Checkpoint::open(&dir.join(name)).unwrap()
}

/// The fixture's 0–255 pixels (read from a PNG, so whole numbers) as an image.
fn rgb(pairs: &Checkpoint, name: &str, (h, w): (u32, u32)) -> RgbImage {
    let v = pairs.read_f32(name).unwrap();
    let plane = (h * w) as usize;
    RgbImage::from_fn(w, h, |x, y| {
        let i = (y * w + x) as usize;
        image::Rgb([0, 1, 2].map(|c| {
            let p = v[c * plane + i];
            assert_eq!(p, p.round(), "{name}: pixel {p}");
            p as u8
        }))
    })
}

#[test]
fn the_core_computes_the_official_raft_stereo_disparity() {
    for (geometry, preset) in [
        ("realtime", Preset::RaftRealtime),
        ("sceneflow", Preset::RaftSceneflow),
    ] {
        official_disparity(geometry, preset);
    }
}

fn official_disparity(geometry: &str, preset: Preset) {
    let ckpt = raft_fixture(&format!("{geometry}.pth"));
    let pairs = raft_fixture(&format!("{geometry}-pairs.pth"));
    let device = Device::flex();
    let mut cfg = preset.config(19);
    cfg.update.hidden = 32; // the fixtures' hidden dims
    let net = raft_stereo::load(S3mNet::new(&cfg, &device).unwrap(), &ckpt).unwrap();
    let classes = class_table(s3m_data::Format::Kitti2015, net.config()).unwrap();
    let file = export(&net, classes, Precision::F32);
    let mut table = TensorTable::new();
    let core = Model::new(&file, &mut table).unwrap();
    for (crop, (h, w)) in [("64x128", (64, 128)), ("96x320", (96, 320))] {
        let left = rgb(&pairs, &format!("{crop}.left"), (h, w));
        let right = rgb(&pairs, &format!("{crop}.right"), (h, w));
        let (h, w) = (h as usize, w as usize);
        let mut scratch = vec![0.0f32; core.scratch_len(h, w).unwrap()];
        let mut disparity = vec![0.0; h * w];
        let mut out = Outputs {
            disparity: Some(&mut disparity),
            labels: None,
            logits: None,
        };
        core.infer(
            &image(&left),
            &image(&right),
            &mut scratch,
            &mut out,
            &mut (),
        )
        .unwrap();
        let theirs = pairs.read_f32(&format!("{crop}.disparity")).unwrap();
        let err = disparity
            .iter()
            .zip(&theirs)
            .fold(0f32, |m, (a, b)| m.max((a - b).abs()));
        eprintln!("core, {geometry} {crop}: max |Δd| {err:.3e} px");
        assert!(err <= 1e-4, "{geometry} {crop}: max |Δd| {err} px");
    }
}
