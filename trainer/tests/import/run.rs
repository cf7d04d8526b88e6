//! `s3m-train import`: public weights as a run at step 0 that `export`, the core and
//! `train --init` take like a trained one.

use super::cli::s3m_train;
use burn::tensor::{Device, Tensor};
use s3m_synth::{Layout, Rig, Variation, render_frame, write_frame};
use s3m_trainer::config::Preset;
use s3m_trainer::import::run::{Import, write};
use s3m_trainer::import::{Checkpoint, resnet};
use s3m_trainer::train::run::{load_model, network_of};
use std::path::{Path, PathBuf};

fn fixture(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(path)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn values(t: Tensor<4>) -> Vec<f32> {
    t.into_data().try_to_vec_as::<f32>().unwrap()
}

/// An E^D import of `tiny` through the command line: the run holds the ResNet's weights and
/// geometry, exports to a file the core loads, cannot be resumed, and `train --init` without
/// --preset trains the imported network.
#[test]
fn an_imported_run_exports_and_starts_training_without_a_preset() {
    let dir = tempfile::tempdir().unwrap();
    let resnet18 = fixture("torchvision/resnet18.pth");
    let run = dir.path().join("imported");
    let import = [
        "import",
        "--preset",
        "tiny",
        "--ed-init",
        s(&resnet18),
        "--out",
        s(&run),
    ];
    let (ok, stdout, stderr) = s3m_train(&import);
    assert!(ok, "{stderr}");
    assert!(
        stdout.contains("(tiny joint, 19 classes) from "),
        "{stdout}"
    );
    let ckpt = Checkpoint::open(&resnet18).unwrap();
    let (model, stored) = load_model(&run, &Device::flex()).unwrap();
    assert_eq!(stored.steps, 0);
    assert_eq!(
        model.config().ffa.disparity_encoder,
        resnet::geometry(&ckpt).unwrap()
    );
    let encoder = model.ffa.unwrap().disparity_encoder.unwrap();
    assert_eq!(
        values(encoder.stages[2][0].convs[0].weight.val()),
        ckpt.read_f32("layer3.0.conv1.weight").unwrap()
    );
    let (ok, _, stderr) = s3m_train(&import);
    assert!(!ok && stderr.contains("already holds a run"), "{stderr}");

    let file = dir.path().join("imported.safetensors");
    let (ok, _, stderr) = s3m_train(&["export", "--checkpoint", s(&run), "--out", s(&file)]);
    assert!(ok, "{stderr}");
    let bytes = std::fs::read(&file).unwrap();
    let mut table = s3m_core::TensorTable::new();
    let core = s3m_core::Model::new(&bytes, &mut table).unwrap();
    assert_eq!(
        core.config().ffa.disparity_encoder.widths,
        [64, 128, 256, 512]
    );

    let (ok, _, stderr) = s3m_train(&["train", "--resume", s(&run)]);
    assert!(!ok, "a resumed import trains nothing");
    assert!(
        stderr.contains("holds imported weights") && stderr.contains("--init"),
        "{stderr}"
    );

    let rig = Rig::default().resized(64, 32);
    let frame = render_frame(&rig, 42, 0, Variation::Clone);
    write_frame(
        Layout::Kitti2015,
        dir.path(),
        1,
        0,
        Variation::Clone,
        &rig,
        &frame,
    )
    .unwrap();
    let data = dir.path().join("training");
    let tuned = dir.path().join("tuned");
    let (ok, _, stderr) = s3m_train(&[
        "train",
        "--init",
        s(&run),
        "--data",
        s(&data),
        "--format",
        "kitti2015",
        "--steps",
        "1",
        "--crop",
        "32x64",
        "--val-every",
        "0",
        "--out",
        s(&tuned),
    ]);
    assert!(ok, "{stderr}");
    assert_eq!(network_of(&tuned).unwrap(), network_of(&run).unwrap());
}

/// A RAFT-Stereo import (the official SceneFlow-geometry fixture) exports f32 for the core,
/// and a file of the wrong geometry leaves no folder behind.
#[test]
fn a_raft_stereo_import_exports_and_a_misfit_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let file = fixture("raft-stereo/sceneflow.pth");
    let import = |preset: Preset| {
        let mut model = preset.config(19);
        model.update.hidden = 32; // the fixture's hidden dims
        Import {
            model,
            format: s3m_data::Format::Kitti2015,
            seed: 3,
            raft_stereo: Some(file.clone()),
            ed_init: None,
        }
    };
    let misfit = dir.path().join("misfit");
    let err = write(&import(Preset::RaftRealtime), &misfit, &Device::flex()).unwrap_err();
    assert!(err.to_string().contains("--preset raft-sceneflow"), "{err}");
    assert!(!misfit.exists());

    let run = dir.path().join("sceneflow");
    write(&import(Preset::RaftSceneflow), &run, &Device::flex()).unwrap();
    let out = dir.path().join("sceneflow.safetensors");
    let (ok, stdout, stderr) = s3m_train(&["export", "--checkpoint", s(&run), "--out", s(&out)]);
    assert!(ok && stdout.contains("f32"), "{stderr}");
    let bytes = std::fs::read(&out).unwrap();
    let mut table = s3m_core::TensorTable::new();
    let core = s3m_core::Model::new(&bytes, &mut table).unwrap();
    assert!(!core.config().encoder.shared_backbone);
    assert_eq!(core.config().update.test_iters, 32);
}
