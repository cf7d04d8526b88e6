//! Training throughput: full steps (forward in training mode, SCG loss, backward, clipping,
//! AdamW) on random inputs of the crop size; content does not change the work done.

use super::clip::clip_global_norm;
use crate::config::ModelConfig;
use crate::loss::{LossConfig, StereoTarget, Targets, scg_loss};
use crate::model::network::{Mode, S3mNet};
use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::{Device, Distribution, Int, Tensor};
use std::time::Instant;

/// Seconds per training step, after one warm-up step, and where they go.
#[derive(Debug, Clone, Copy)]
pub struct Throughput {
    pub seconds_per_step: f64,
    /// Mean seconds of the forward pass, the SCG loss, backward + clipping, and the AdamW update.
    pub phases: [f64; 4],
    pub steps_per_second: f64,
    /// Input pixels (batch × crop) trained on per second.
    pub pixels_per_second: f64,
}

/// Splits elapsed time into phases.
struct Lap(Instant, [f64; 4]);

impl Lap {
    fn mark(&mut self, phase: usize) {
        self.1[phase] = self.0.elapsed().as_secs_f64();
        self.0 = Instant::now();
    }
}

/// Times `steps` (≥ 1) training steps of `cfg` at `crop` with batch `batch`.
pub fn train_throughput(
    cfg: &ModelConfig,
    crop: [usize; 2],
    batch: usize,
    steps: usize,
    device: &Device,
) -> Throughput {
    let device = device.clone().autodiff();
    let mut model = S3mNet::new(cfg, &device).expect("a preset's config is valid");
    let mut optim = AdamWConfig::new().init();
    let [h, w] = crop;
    let image = || Tensor::<4>::random([batch, 3, h, w], Distribution::Uniform(-1.0, 1.0), &device);
    let targets = || Targets {
        labels: Some(Tensor::<3, Int>::random(
            [batch, h, w],
            Distribution::Uniform(0.0, cfg.classes as f64),
            &device,
        )),
        stereo: Some(StereoTarget {
            disparity: Tensor::random([batch, 1, h, w], Distribution::Uniform(1.0, 100.0), &device),
            valid: Tensor::<4>::ones([batch, 1, h, w], &device).greater_elem(0.5),
        }),
    };
    let loss_cfg = LossConfig::default();
    let mut phases = [0.0; 4];
    for step in 0..=steps {
        let (left, right, targets) = (image(), image(), targets());
        let mut lap = Lap(Instant::now(), [0.0; 4]);
        let out = model.forward(left, right, Mode::Train);
        // Reading a value forces the lazily scheduled work, so each phase is timed on its own.
        let _ = out
            .disparities
            .last()
            .map(|d| d.clone().sum().into_scalar::<f32>());
        lap.mark(0);
        let parts = scg_loss(
            out.logits,
            &out.disparities,
            targets,
            cfg.classes,
            &loss_cfg,
            &device,
        );
        let _ = parts.total.clone().into_scalar::<f32>();
        lap.mark(1);
        let mut grads = GradientsParams::from_grads(parts.total.backward(), &model);
        clip_global_norm(&model, &mut grads, 1.0);
        lap.mark(2);
        model = optim.step(1e-4, model, grads);
        lap.mark(3);
        if step > 0 {
            phases
                .iter_mut()
                .zip(lap.1)
                .for_each(|(p, t)| *p += t / steps as f64);
        }
    }
    let seconds_per_step: f64 = phases.iter().sum();
    Throughput {
        seconds_per_step,
        phases,
        steps_per_second: 1.0 / seconds_per_step,
        pixels_per_second: (batch * h * w) as f64 / seconds_per_step,
    }
}
