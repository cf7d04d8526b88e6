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

/// The knobs the presets leave at one value: instance-norm matching features (`paper`),
/// concatenation fusion, bottleneck E^D blocks, the `alt` correlation, fewer GRU levels,
/// slow-fast at 1/8, an E^D with deeper stages.
#[test]
fn every_open_knob_matches_burn() {
    use s3m_trainer::config::{BlockKind, CorrImpl, Fusion, Norm};
    let device = device(44);
    let base = Preset::Tiny.config(VKITTI2.len());
    let mut variants = Vec::new();
    let mut v = base.clone();
    v.encoder.matching_norm = Norm::Instance;
    v.encoder.norm = Norm::Instance;
    variants.push(("instance norm", v));
    let mut v = base.clone();
    v.ffa.fusion = Fusion::Concat;
    variants.push(("concat fusion", v));
    let mut v = base.clone();
    v.ffa.disparity_encoder.block = BlockKind::Bottleneck;
    v.ffa.disparity_encoder.blocks = [1, 2, 1, 1];
    variants.push(("bottleneck E^D", v));
    let mut v = base.clone();
    v.corr.implementation = CorrImpl::Alt;
    v.corr.levels = 3;
    variants.push(("alt correlation", v));
    let mut v = base.clone();
    v.update.gru_levels = 1;
    v.ffa.taps = [1, 2, 3];
    variants.push(("one GRU level", v));
    let mut v = base.clone();
    v.encoder.n_downsample = 3;
    v.update.gru_levels = 2;
    v.update.slow_fast = true;
    v.ffa.taps = [1, 2, 3];
    variants.push(("1/8 slow-fast", v));
    for (what, cfg) in variants {
        let net = S3mNet::new(&cfg, &device).expect(what);
        let file = export(&net, &VKITTI2, Precision::F32);
        check(
            what,
            compare(&net, &file, &stereo_pair(40, 72, 3, 11), &device),
        );
    }
}
