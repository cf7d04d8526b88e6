//! The backends agree: from the same initial weights and the same batches, one step's loss and
//! global gradient norm on every compiled backend equal burn-flex's within 1e-4 relative, and
//! the losses of 20 steps within 1e-3, at the paper's learning rate (2e-4). At 1e-3 the tiny
//! preset's first AdamW steps amplify float differences (1e-7 at step 2, 5e-2 by step 16,
//! measured on tch-cpu): chaos, not a backend difference. Compiled only where the trainer is
//! built with another backend (`cargo test -p s3m-trainer --features tch --test backends`;
//! docs/results.md §8).
#![cfg(any(
    feature = "tch",
    feature = "cuda",
    feature = "rocm",
    feature = "wgpu",
    feature = "vulkan",
    feature = "cubecl-cpu"
))]

use s3m_data::Format;
use s3m_synth::{Layout, Rig, Variation, render_frame, write_frame};
use s3m_trainer::config::Preset;
use s3m_trainer::device::DeviceSpec;
use s3m_trainer::loss::LossConfig;
use s3m_trainer::model::blocks::BatchStatistics;
use s3m_trainer::train::precision::TrainPrecision;
use s3m_trainer::train::run::{OptimConfig, RunOptions, Start, StepLog, TrainConfig, train};
use std::path::Path;

fn config(data: &Path, steps: usize) -> TrainConfig {
    TrainConfig {
        model: Preset::Tiny.config(19),
        loss: LossConfig::default(),
        augment: None,
        optim: OptimConfig {
            lr: 2e-4,
            ..OptimConfig::default()
        },
        batch_statistics: BatchStatistics::Matching,
        init: None,
        raft_stereo: None,
        ed_init: None,
        steps,
        batch: 2,
        accumulate: 1,
        precision: TrainPrecision::F32,
        seed: 3,
        data: data.to_path_buf(),
        format: Format::Kitti2015,
        val_fraction: 0.2,
        val_every: 0,
        val_frames: 1,
        checkpoint_every: 0,
    }
}

fn run(cfg: &TrainConfig, out: &Path, spec: DeviceSpec) -> Vec<StepLog> {
    train(
        Start::New(cfg),
        out,
        &RunOptions::default(),
        &spec.device().unwrap(),
    )
    .unwrap()
}

#[test]
fn every_backend_trains_as_flex_does() {
    let dir = tempfile::tempdir().unwrap();
    let rig = Rig::default().resized(64, 32);
    for i in 0..5 {
        let f = render_frame(&rig, 42, i, Variation::Clone);
        write_frame(
            Layout::Kitti2015,
            dir.path(),
            1,
            i,
            Variation::Clone,
            &rig,
            &f,
        )
        .unwrap();
    }
    let data = dir.path().join("training");
    // The initial weights: a flex run's checkpoint after one step, which every run starts from.
    let mut first = config(&data, 1);
    first.checkpoint_every = 1;
    let init = dir.path().join("init");
    run(&first, &init, DeviceSpec::Flex);
    let mut cfg = config(&data, 20);
    cfg.init = Some(init);
    let flex = run(&cfg, &dir.path().join("flex"), DeviceSpec::Flex);
    let rel = |x: f64, y: f64| (x - y).abs() / x.abs().max(1e-12);
    let others: Vec<DeviceSpec> = DeviceSpec::compiled_in()
        .into_iter()
        .filter(|d| *d != DeviceSpec::Flex && d.trains())
        .collect();
    assert!(!others.is_empty(), "built with a backend besides flex");
    for spec in others {
        let theirs = run(&cfg, &dir.path().join(spec.to_string()), spec);
        let (a, b) = (&flex[0], &theirs[0]);
        eprintln!(
            "{spec}: step 1 loss {} vs flex {} ({:.1e}), |g| {} vs {} ({:.1e})",
            b.loss,
            a.loss,
            rel(a.loss, b.loss),
            b.grad_norm,
            a.grad_norm,
            rel(a.grad_norm, b.grad_norm)
        );
        assert!(
            rel(a.loss, b.loss) < 1e-4,
            "{spec}: loss {} vs {}",
            b.loss,
            a.loss
        );
        assert!(
            rel(a.grad_norm, b.grad_norm) < 1e-4,
            "{spec}: |g| {} vs {}",
            b.grad_norm,
            a.grad_norm
        );
        let worst = flex
            .iter()
            .zip(&theirs)
            .map(|(x, y)| rel(x.loss, y.loss))
            .fold(0.0, f64::max);
        eprintln!("{spec}: 20 steps, largest loss difference {worst:.1e} relative");
        assert!(
            worst < 1e-3,
            "{spec}: 20 steps' losses differ by {worst:.1e}"
        );
    }
}
