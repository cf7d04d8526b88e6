//! The core's f32 (and f16-weight) forward pass against the trainer's Burn forward: `tiny`
//! and `edge`, every task, sizes that are and are not multiples of 32 (decision 18).

use burn::tensor::Device;
use s3m_core::classes::VKITTI2;
use s3m_tests::parity::{Divergence, compare, stereo_pair};
use s3m_trainer::config::{Preset, Task};
use s3m_trainer::export::{Precision, export, round_to_f16};
use s3m_trainer::model::network::S3mNet;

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
