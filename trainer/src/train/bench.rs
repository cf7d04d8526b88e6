//! Training throughput: full steps (forward in training mode, SCG loss, backward, clipping,
//! AdamW) on random inputs of the crop size; content does not change the work done.

use super::clip::clip_global_norm;
use super::precision::{self, LossScale, TrainPrecision};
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
    /// Peak memory of the timed steps, where it can be measured, and how it was.
    pub peak_bytes: Option<u64>,
    pub peak_source: &'static str,
}

/// The high-water mark of memory while steps run: a device's allocator pool where the backend
/// reports one (sampled after each phase), else the process's peak resident set (Linux
/// VmHWM, reset before the timed steps), which on a CPU backend is the tensors' memory.
struct Peak {
    pool: Option<u64>,
}

impl Peak {
    fn start(device: &Device) -> Self {
        // Writing 5 to clear_refs resets VmHWM to the current RSS (proc(5)).
        let _ = std::fs::write("/proc/self/clear_refs", "5");
        Self {
            pool: device.memory_pool_usage().map(|u| u.bytes_reserved),
        }
    }

    fn sample(&mut self, device: &Device) {
        if let (Some(p), Some(u)) = (&mut self.pool, device.memory_pool_usage()) {
            *p = (*p).max(u.bytes_reserved);
        }
    }

    fn finish(self) -> (Option<u64>, &'static str) {
        if self.pool.is_some() {
            return (self.pool, "device memory pool");
        }
        let hwm = std::fs::read_to_string("/proc/self/status")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find_map(|l| l.strip_prefix("VmHWM:"))
                    .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
            });
        (hwm.map(|kb| kb * 1024), "process peak RSS")
    }
}

/// Splits elapsed time into phases.
struct Lap(Instant, [f64; 4]);

impl Lap {
    fn mark(&mut self, phase: usize, peak: &mut Option<Peak>, device: &Device) {
        self.1[phase] = self.0.elapsed().as_secs_f64();
        if let Some(p) = peak {
            p.sample(device);
        }
        self.0 = Instant::now();
    }
}

/// Times `steps` (≥ 1) training steps of `cfg` at `crop` with batch `batch`, computing in
/// `precision` (f16 with a fixed loss scale: overflow handling is not timed).
pub fn train_throughput(
    cfg: &ModelConfig,
    crop: [usize; 2],
    batch: usize,
    steps: usize,
    precision: TrainPrecision,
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
    let mut peak = None;
    for step in 0..=steps {
        if step == 1 {
            peak = Some(Peak::start(&device));
        }
        let (left, right, targets) = (image(), image(), targets());
        let mut lap = Lap(Instant::now(), [0.0; 4]);
        let out = precision::forward(&model, precision, left, right, Mode::Train);
        // Reading a value forces the lazily scheduled work, so each phase is timed on its own.
        let _ = out
            .disparities
            .last()
            .map(|d| d.clone().sum().into_scalar::<f32>());
        lap.mark(0, &mut peak, &device);
        let parts = scg_loss(
            out.logits,
            &out.disparities,
            targets,
            cfg.classes,
            &loss_cfg,
            &device,
        );
        let _ = parts.total.clone().into_scalar::<f32>();
        lap.mark(1, &mut peak, &device);
        let scale = LossScale::new(precision).scale;
        let loss = parts.total.mul_scalar(scale);
        let mut grads = GradientsParams::from_grads(loss.backward(), &model);
        clip_global_norm(&model, &mut grads, 1.0, scale);
        lap.mark(2, &mut peak, &device);
        model = optim.step(1e-4, model, grads);
        lap.mark(3, &mut peak, &device);
        if step > 0 {
            phases
                .iter_mut()
                .zip(lap.1)
                .for_each(|(p, t)| *p += t / steps as f64);
        }
    }
    let seconds_per_step: f64 = phases.iter().sum();
    let (peak_bytes, peak_source) = peak.map_or((None, "-"), Peak::finish);
    Throughput {
        peak_bytes,
        peak_source,
        seconds_per_step,
        phases,
        steps_per_second: 1.0 / seconds_per_step,
        pixels_per_second: (batch * h * w) as f64 / seconds_per_step,
    }
}
