//! The stereo branch from a RAFT-Stereo checkpoint written by the official code
//! (`scripts/raft-stereo-fixture.py`, fixtures in `tests/fixtures/raft-stereo/`): the real-time
//! (shared backbone) and SceneFlow (separate feature encoder) geometries with hidden dims 32,
//! random weights, saved through DataParallel.

use burn::tensor::{Device, Tensor, TensorData};
use s3m_trainer::config::Preset;
use s3m_trainer::import::{Checkpoint, raft_stereo};
use s3m_trainer::model::network::{Mode, S3mNet};
use std::path::PathBuf;

fn fixture(name: &str) -> Checkpoint {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/raft-stereo");
    Checkpoint::open(&dir.join(name)).unwrap()
}

fn image(ckpt: &Checkpoint, name: &str, [h, w]: [usize; 2], device: &Device) -> Tensor<4> {
    let v: Vec<f32> = ckpt
        .read_f32(name)
        .unwrap()
        .iter()
        .map(|p| p * (2.0 / 255.0) - 1.0)
        .collect();
    Tensor::from_data(TensorData::new(v, [1, 3, h, w]), device)
}

fn net(preset: Preset) -> S3mNet {
    let mut cfg = preset.config(19);
    cfg.update.hidden = 32; // the fixtures' hidden dims
    S3mNet::new(&cfg, &Device::flex()).unwrap()
}

/// After the import, the trainer's forward gives the official forward's disparity to 1e-4 px
/// at both sizes, for both geometries.
#[test]
fn the_trainer_computes_the_official_disparity() {
    for (geometry, preset) in [
        ("realtime", Preset::RaftRealtime),
        ("sceneflow", Preset::RaftSceneflow),
    ] {
        official_disparity(geometry, preset);
    }
}

fn official_disparity(geometry: &str, preset: Preset) {
    let ckpt = fixture(&format!("{geometry}.pth"));
    let pairs = fixture(&format!("{geometry}-pairs.pth"));
    let device = Device::flex();
    let net = raft_stereo::load(net(preset), &ckpt).unwrap();
    for (crop, size) in [("64x128", [64, 128]), ("96x320", [96, 320])] {
        let left = image(&pairs, &format!("{crop}.left"), size, &device);
        let right = image(&pairs, &format!("{crop}.right"), size, &device);
        let ours = net
            .forward(left, right, Mode::Test)
            .disparities
            .pop()
            .unwrap();
        let ours = ours.into_data().try_to_vec_as::<f32>().unwrap();
        let theirs = pairs.read_f32(&format!("{crop}.disparity")).unwrap();
        assert_eq!(ours.len(), theirs.len());
        let err = ours
            .iter()
            .zip(&theirs)
            .fold(0f32, |m, (a, b)| m.max((a - b).abs()));
        let span = theirs.iter().fold(0f32, |m, v| m.max(v.abs()));
        eprintln!("{geometry} {crop}: max |Δd| {err:.3e} px (disparities up to {span:.2} px)");
        assert!(err <= 1e-4, "{geometry} {crop}: max |Δd| {err} px");
    }
}

/// A file of the other geometry is refused with the preset that takes it.
#[test]
fn a_checkpoint_of_the_other_geometry_names_the_preset_that_takes_it() {
    let err = raft_stereo::load(net(Preset::RaftRealtime), &fixture("sceneflow.pth")).unwrap_err();
    assert!(err.contains("separate feature encoder (fnet)"), "{err}");
    assert!(err.contains("--preset raft-sceneflow"), "{err}");
    let err = raft_stereo::load(net(Preset::RaftSceneflow), &fixture("realtime.pth")).unwrap_err();
    assert!(err.contains("--preset raft-realtime"), "{err}");
}

/// The fixture with one tensor removed, one renamed and one reshaped is refused, naming each.
#[test]
fn a_checkpoint_with_a_tensor_removed_renamed_and_reshaped_names_all_three() {
    let mut ckpt = fixture("realtime.pth");
    let t = ckpt.tensors_mut();
    t.remove("update_block.gru08.convq.bias").unwrap();
    let stem = t.remove("cnet.conv1.weight").unwrap();
    t.insert("cnet.conv1.weights".into(), stem);
    let small = t["cnet.norm1.bias"].clone();
    t.insert("update_block.mask.0.bias".into(), small);
    let err = raft_stereo::load(net(Preset::RaftRealtime), &ckpt).unwrap_err();
    eprintln!("{err}");
    for line in [
        "(4 problems)",
        "missing    `update_block.gru08.convq.bias` (needs [32])",
        "missing    `cnet.conv1.weight` (needs [64, 3, 7, 7])",
        "unexpected `cnet.conv1.weights` [64, 3, 7, 7]",
        "reshaped   `update_block.mask.0.bias`: the file has [64], needs [256]",
    ] {
        assert!(err.contains(line), "`{line}` not in:\n{err}");
    }
}
