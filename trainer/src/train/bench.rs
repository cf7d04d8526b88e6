//! Training throughput: full steps (forward in training mode, SCG loss, backward, clipping,
//! AdamW) on random inputs of the crop size; content does not change the work done.

use super::clip::clip_global_norm;
use crate::config::ModelConfig;
use crate::loss::{LossConfig, StereoTarget, Targets, scg_loss};
use crate::model::network::{Mode, S3mNet};
use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::{Device, Distribution, Int, Tensor};
use std::time::Instant;

/// Seconds per training step, after one warm-up step.
#[derive(Debug, Clone, Copy)]
pub struct Throughput {
    pub seconds_per_step: f64,
    pub steps_per_second: f64,
    /// Input pixels (batch × crop) trained on per second.
    pub pixels_per_second: f64,
}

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
    let mut timed = 0.0;
    for step in 0..=steps {
        let t = Instant::now();
        let out = model.forward(image(), image(), Mode::Train);
        let parts = scg_loss(
            out.logits,
            &out.disparities,
            targets(),
            cfg.classes,
            &loss_cfg,
            &device,
        );
        let mut grads = GradientsParams::from_grads(parts.total.backward(), &model);
        clip_global_norm(&model, &mut grads, 1.0);
        model = optim.step(1e-4, model, grads);
        if step > 0 {
            timed += t.elapsed().as_secs_f64();
        }
    }
    let seconds_per_step = timed / steps.max(1) as f64;
    Throughput {
        seconds_per_step,
        steps_per_second: 1.0 / seconds_per_step,
        pixels_per_second: (batch * h * w) as f64 / seconds_per_step,
    }
}
