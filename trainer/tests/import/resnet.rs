//! E^D from a torchvision ResNet-18 state dict written by torchvision itself
//! (`scripts/torchvision-fixture.py`, fixtures in `tests/fixtures/torchvision/`).

use burn::tensor::{Device, Tensor, TensorData};
use s3m_trainer::config::{BlockKind, DisparityEncoderConfig, ModelConfig, Preset};
use s3m_trainer::import::{Checkpoint, resnet};
use s3m_trainer::model::ffa::DisparityEncoder;
use std::path::PathBuf;

use super::cli::s3m_train;

fn fixture(name: &str) -> Checkpoint {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/torchvision")
        .join(name);
    Checkpoint::open(&path).unwrap()
}

fn with_encoder(e: DisparityEncoderConfig) -> ModelConfig {
    let mut cfg = Preset::Edge.config(19);
    cfg.ffa.disparity_encoder = e;
    cfg
}

#[test]
fn the_file_s_geometry_is_resnet_18() {
    let e = resnet::geometry(&fixture("resnet18.pth")).unwrap();
    assert_eq!(
        e,
        DisparityEncoderConfig {
            block: BlockKind::Basic,
            blocks: [2, 2, 2, 2],
            stem: 64,
            widths: [64, 128, 256, 512],
        }
    );
    assert_eq!(resnet::name(&e), "ResNet-18");
}

/// E^D's five stage outputs on a grey map equal torchvision's on that map replicated to RGB,
/// to 1e-5 of each stage's largest value.
#[test]
fn e_d_computes_what_torchvision_computes_on_the_grey_image() {
    let ckpt = fixture("resnet18.pth");
    let stages = fixture("resnet18-stages.pth");
    let device = Device::flex();
    let cfg = with_encoder(resnet::geometry(&ckpt).unwrap());
    let encoder = resnet::load(DisparityEncoder::new(&cfg, &device), &ckpt).unwrap();
    let grey = stages.read_f32("grey").unwrap();
    let input = Tensor::<4>::from_data(TensorData::new(grey, [1, 1, 64, 96]), &device);
    let outputs = encoder.forward(input);
    for (name, ours) in ["stem", "layer1", "layer2", "layer3", "layer4"]
        .iter()
        .zip(outputs)
    {
        let theirs = stages.read_f32(name).unwrap();
        assert_eq!(ours.dims().to_vec(), stages.shape(name).unwrap(), "{name}");
        let ours = ours.into_data().try_to_vec_as::<f32>().unwrap();
        let scale = theirs.iter().fold(0f32, |m, v| m.max(v.abs()));
        let err = ours
            .iter()
            .zip(&theirs)
            .fold(0f32, |m, (a, b)| m.max((a - b).abs()));
        eprintln!("{name}: max |Δ| {err:.3e} of max |x| {scale:.3e}");
        assert!(scale > 0.1, "{name}: the reference is all but zero");
        assert!(
            err <= 1e-5 * scale,
            "{name}: max |Δ| {err} against max |x| {scale}"
        );
    }
}

/// The stem is torchvision's conv1 summed over RGB; every other tensor is the file's.
#[test]
fn the_stem_is_the_sum_of_the_rgb_filters() {
    let ckpt = fixture("resnet18.pth");
    let device = Device::flex();
    let cfg = with_encoder(resnet::geometry(&ckpt).unwrap());
    let encoder = resnet::load(DisparityEncoder::new(&cfg, &device), &ckpt).unwrap();
    let rgb = ckpt.read_f32("conv1.weight").unwrap();
    let stem = encoder
        .stem
        .weight
        .val()
        .into_data()
        .try_to_vec_as::<f32>()
        .unwrap();
    assert_eq!(stem.len(), 64 * 49);
    for (i, v) in stem.iter().enumerate() {
        let (o, k) = (i / 49, i % 49);
        let sum: f32 = (0..3).map(|c| rgb[(o * 3 + c) * 49 + k]).sum();
        assert_eq!(*v, sum, "stem weight {i}");
    }
    let gamma = encoder.stages[2][1].norms[1]
        .batch
        .as_ref()
        .unwrap()
        .gamma
        .val();
    let file = ckpt.read_f32("layer3.1.bn2.weight").unwrap();
    assert_eq!(gamma.into_data().try_to_vec_as::<f32>().unwrap(), file);
}

/// A network whose E^D has one block more in layer2, one fewer in layer3 and a narrower
/// layer4 is refused with each missing, unexpected and reshaped tensor named.
#[test]
fn a_file_that_does_not_fit_names_every_tensor() {
    let ckpt = fixture("resnet18.pth");
    let device = Device::flex();
    let cfg = with_encoder(DisparityEncoderConfig {
        block: BlockKind::Basic,
        blocks: [2, 3, 1, 2],
        stem: 64,
        widths: [64, 128, 256, 384],
    });
    let err = resnet::load(DisparityEncoder::new(&cfg, &device), &ckpt).unwrap_err();
    eprintln!("{err}");
    for line in [
        "missing    `layer2.2.conv1.weight` (needs [128, 128, 3, 3])",
        "missing    `layer2.2.bn2.running_var` (needs [128])",
        "unexpected `layer3.1.conv2.weight` [256, 256, 3, 3]",
        "unexpected `layer3.1.bn1.bias` [256]",
        "reshaped   `layer4.0.conv1.weight`: the file has [512, 256, 3, 3], needs [384, 256, 3, 3]",
        "reshaped   `layer4.1.bn2.running_mean`: the file has [512], needs [384]",
    ] {
        assert!(err.contains(line), "`{line}` not in:\n{err}");
    }
    assert!(
        !err.contains("fc.") && !err.contains("num_batches_tracked"),
        "{err}"
    );
    // layer2.2 and layer3.1: 2 convs and 2 norms of 4 tensors each (10 missing, 10
    // unexpected); layer4: both blocks and the shortcut, 25 tensors (reshaped).
    assert!(err.contains("(45 problems)"), "{err}");
}

#[test]
fn not_a_resnet_is_named() {
    let err = resnet::geometry(&fixture("resnet18-stages.pth")).unwrap_err();
    assert!(
        err.contains("resnet18-stages.pth") && err.contains("`conv1.weight`"),
        "{err}"
    );
}

/// `s3m-train train --ed-init`: the file's ResNet replaces the preset's E^D and says so; a
/// file that is no ResNet is refused before anything else, naming it.
#[test]
fn the_command_line_takes_the_file_s_geometry() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/torchvision");
    let out = tempfile::tempdir().unwrap();
    let run = out.path().join("run");
    let data = out.path().join("no-such-set");
    let run_with = |file: &str| {
        let file = dir.join(file);
        let (file, data, run) = (file.to_str(), data.to_str(), run.to_str());
        s3m_train(&[
            "train",
            "--ed-init",
            file.unwrap(),
            "--preset",
            "edge",
            "--format",
            "kitti2015",
            "--data",
            data.unwrap(),
            "--out",
            run.unwrap(),
        ])
    };
    let (ok, stdout, stderr) = run_with("resnet18.pth");
    assert!(!ok);
    assert!(
        stdout.contains("E^D: ResNet-18 from ")
            && stdout.contains("(the preset's is a Basic ResNet with blocks [2, 2, 2, 2], stem 32, widths [32, 64, 128, 256])"),
        "{stdout}"
    );
    assert!(stderr.contains("no-such-set"), "{stderr}");
    let (ok, _, stderr) = run_with("resnet18-stages.pth");
    assert!(!ok);
    assert!(
        stderr.contains("resnet18-stages.pth: no `conv1.weight`"),
        "{stderr}"
    );
    assert!(!run.exists());
}
