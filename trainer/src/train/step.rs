//! One optimiser step's forward and backward passes: the step's micro-batches in turn
//! (`--accumulate`), each split over the devices (`--devices`, data parallel). Every device but
//! the first runs a replica forked from the model (Burn's `Module::fork`) on its own thread; the
//! replicas' gradients come to the first device (`GradientsParams::to_device`) and are summed
//! there (`GradientsAccumulator`), each shard's loss weighted by its share of the step's
//! samples: the step one device makes with the whole batch, up to float rounding, where no batch
//! norm learns statistics (those that do see each device's shard, as PyTorch's DDP does without
//! SyncBatchNorm). This is burn-train's multi-device strategy (optimiser on the main device);
//! Burn's collective all-reduce (`burn::tensor::distributed`) runs on CubeCL CUDA and
//! burn-remote devices only (README, "Training devices").

use super::batch::Batch;
use super::evaluate::accumulate;
use super::precision;
use super::run::{TrainConfig, TrainError};
use crate::config::ModelConfig;
use crate::loss::{loss_pixels, scg_loss};
use crate::model::network::{Mode, Output, S3mNet};
use burn::module::Module;
use burn::optim::{GradientsAccumulator, GradientsParams};
use burn::tensor::{Device, ElementConversion, Tensor};
use s3m_core::metrics::{ConfusionMatrix, StereoAccumulator};
use s3m_data::Sample;

/// What the passes of one optimiser step give.
pub struct Passes {
    /// The summed gradients on the first device; `None` if no sample had usable ground truth
    /// (its loss is an untracked zero: nothing to learn).
    pub grads: Option<GradientsParams>,
    /// Losses (total, segmentation, stereo), weighted as the gradients are.
    pub losses: [f64; 3],
    /// Mean EPE and mIoU of the shards that have that ground truth.
    pub epe: Option<f64>,
    pub miou: Option<f64>,
}

/// One shard's pass.
struct Shard {
    grads: Option<GradientsParams>,
    losses: [f64; 3],
    metrics: (Option<f64>, Option<f64>),
}

/// The passes of one step of `model` (on `devices[0]`, autodiff devices, the first the main one)
/// over its micro-batches, in `cfg.precision`; the gradients are those of the loss times
/// `loss_scale` (f16's, `train::precision`; 1 otherwise), the losses unscaled.
pub fn passes(
    model: &S3mNet,
    devices: &[Device],
    micro_batches: impl ExactSizeIterator<Item = Result<Vec<Sample>, TrainError>>,
    cfg: &TrainConfig,
    loss_scale: f64,
) -> Result<Passes, TrainError> {
    let Some(main) = devices.first() else {
        return Err(TrainError::Config("no training device".into()));
    };
    let n = micro_batches.len();
    let replicas: Vec<S3mNet> = devices[1..].iter().map(|d| model.clone().fork(d)).collect();
    let models: Vec<&S3mNet> = std::iter::once(model).chain(&replicas).collect();
    let mut grads = GradientsAccumulator::<S3mNet>::new();
    let (mut losses, mut metrics, mut tracked) = ([0.0; 3], Vec::new(), false);
    for samples in micro_batches {
        let samples = samples?;
        let shards = split(&samples, devices.len());
        // Each term's share of the batch's pixels, over the micro-batches' mean.
        let pixels = |s: &[Sample]| loss_pixels(s, cfg.model.classes, &cfg.loss);
        let total = pixels(&samples);
        let weight = |shard: &[Sample]| {
            let own = pixels(shard);
            [0, 1].map(|t| match total[t] {
                0 => 0.0,
                all => own[t] as f64 / (all * n) as f64,
            })
        };
        let results: Vec<Shard> = std::thread::scope(|s| {
            let others: Vec<_> = (1..shards.len())
                .map(|k| {
                    let (m, d, shard) = (models[k], &devices[k], shards[k]);
                    s.spawn(move || shard_pass(m, shard, weight(shard), loss_scale, cfg, d))
                })
                .collect();
            let first = shard_pass(model, shards[0], weight(shards[0]), loss_scale, cfg, main);
            std::iter::once(first)
                .chain(
                    others
                        .into_iter()
                        .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))),
                )
                .collect()
        });
        for r in results {
            if let Some(g) = r.grads {
                grads.accumulate(model, g.to_device(main, model));
                tracked = true;
            }
            losses.iter_mut().zip(r.losses).for_each(|(a, b)| *a += b);
            metrics.push(r.metrics);
        }
    }
    let (epe, miou): (Vec<_>, Vec<_>) = metrics.into_iter().unzip();
    Ok(Passes {
        grads: tracked.then(|| grads.grads()),
        losses,
        epe: mean_of(&epe),
        miou: mean_of(&miou),
    })
}

/// `samples` in `parts` consecutive shards, sizes differing by at most one, none empty while
/// there are samples enough (the run checks that the batch has one per device).
fn split<T>(samples: &[T], parts: usize) -> Vec<&[T]> {
    let parts = parts.clamp(1, samples.len().max(1));
    let (size, extra) = (samples.len() / parts, samples.len() % parts);
    let mut rest = samples;
    (0..parts)
        .map(|k| {
            let (shard, tail) = rest.split_at(size + usize::from(k < extra));
            rest = tail;
            shard
        })
        .collect()
}

/// Forward, SCG loss (its segmentation and stereo terms times `weight`) and backward of one
/// shard on its device; backward takes the loss times `loss_scale`.
fn shard_pass(
    model: &S3mNet,
    samples: &[Sample],
    weight: [f64; 2],
    loss_scale: f64,
    cfg: &TrainConfig,
    device: &Device,
) -> Shard {
    let batch = Batch::new(samples, device);
    let output = precision::forward(model, cfg.precision, batch.left, batch.right, Mode::Train);
    let metrics = batch_metrics(&output, samples, &cfg.model);
    let parts = scg_loss(
        output.logits,
        &output.disparities,
        batch.targets,
        cfg.model.classes,
        &cfg.loss,
        device,
    );
    let [seg, stereo] = [&parts.segmentation, &parts.stereo].map(scalar);
    let losses = [
        seg * weight[0] + stereo * weight[1],
        seg * weight[0],
        stereo * weight[1],
    ];
    let grads = parts.total.is_tracked().then(|| {
        // A whole batch on one device is weighted 1: its gradients are the plain loss's.
        let weight = weight.map(|w| w * loss_scale);
        let loss = if weight == [1.0, 1.0] {
            parts.total
        } else {
            parts.segmentation.mul_scalar(weight[0] as f32)
                + parts.stereo.mul_scalar(weight[1] as f32)
        };
        GradientsParams::from_grads(loss.backward(), model)
    });
    Shard {
        grads,
        losses,
        metrics,
    }
}

/// EPE and mIoU of one training batch (its last disparity and arg-max labels).
fn batch_metrics(
    out: &Output,
    samples: &[Sample],
    cfg: &ModelConfig,
) -> (Option<f64>, Option<f64>) {
    let mut stereo = StereoAccumulator::new(cfg.max_disparity);
    let Ok(mut matrix) = ConfusionMatrix::new(cfg.classes) else {
        return (None, None);
    };
    let (d, l) = accumulate(out, samples, &mut stereo, &mut matrix);
    (
        d.then(|| stereo.metrics().epe),
        l.then(|| matrix.metrics().miou),
    )
}

/// The mean of the values present, if any.
fn mean_of(values: &[Option<f64>]) -> Option<f64> {
    let present: Vec<f64> = values.iter().flatten().copied().collect();
    (!present.is_empty()).then(|| present.iter().sum::<f64>() / present.len() as f64)
}

fn scalar(t: &Tensor<1>) -> f64 {
    t.clone().into_scalar::<f32>().elem::<f64>()
}

#[cfg(test)]
mod tests {
    use super::split;

    #[test]
    fn shards_are_consecutive_and_even() {
        let samples = [0, 1, 2, 3, 4];
        let sizes = |p| {
            split(&samples, p)
                .iter()
                .map(|s| s.len())
                .collect::<Vec<_>>()
        };
        assert_eq!(split(&samples, 2), [&[0, 1, 2][..], &[3, 4]]);
        assert_eq!(sizes(1), [5]);
        assert_eq!(sizes(2), [3, 2]);
        assert_eq!(sizes(3), [2, 2, 1]);
        assert_eq!(sizes(5), [1, 1, 1, 1, 1]);
        assert_eq!(sizes(9), [1, 1, 1, 1, 1], "never an empty shard");
    }
}
