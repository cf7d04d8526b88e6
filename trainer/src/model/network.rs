//! S3M-Net assembled (paper Fig. 1): the stereo branch's last disparity feeds the FFA module,
//! whose fused maps the dense-skip decoder turns into class logits. The same code builds the
//! paper's single-task baselines (`Task::StereoOnly`, `Task::SegmentationOnly`).

use crate::config::{ConfigError, ModelConfig, PAD_MULTIPLE, Task};
use crate::model::blocks::BatchStatistics;
use crate::model::decoder::Decoder;
use crate::model::encoder::JointEncoder;
use crate::model::ffa::Ffa;
use crate::model::stereo::StereoBranch;
use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::ops::PadMode;
use burn::tensor::{Device, Int, Tensor};

/// Training runs `train_iters` and returns every iteration's disparity (the sequence loss
/// needs them); testing runs `test_iters` and upsamples only the last.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Train,
    Test,
}

/// The network's outputs at the input's size.
#[derive(Debug, Clone)]
pub struct Output {
    /// Positive disparity [B, 1, H, W] per returned iteration (empty for segmentation only).
    pub disparities: Vec<Tensor<4>>,
    /// Class logits [B, classes, H, W] (absent for stereo only).
    pub logits: Option<Tensor<4>>,
}

impl Output {
    /// The final disparity, if the network predicts one.
    pub fn disparity(&self) -> Option<&Tensor<4>> {
        self.disparities.last()
    }

    /// Arg-max class per pixel, [B, H, W].
    pub fn labels(&self) -> Option<Tensor<3, Int>> {
        self.logits
            .as_ref()
            .map(|l| l.clone().argmax(1).squeeze_dim::<3>(1))
    }
}

#[derive(Module, Debug)]
pub struct S3mNet {
    /// RAFT-Stereo branch with the joint encoder (joint and stereo-only).
    pub stereo: Option<StereoBranch>,
    /// The joint encoder on the left image alone (segmentation only).
    pub encoder: Option<JointEncoder>,
    pub ffa: Option<Ffa>,
    pub decoder: Option<Decoder>,
    #[module(skip)]
    config: ModelConfig,
}

/// Replicate padding that brings `n` to a multiple of 32, split evenly (decision 6).
fn padding(n: usize) -> (usize, usize) {
    let total = n.div_ceil(PAD_MULTIPLE) * PAD_MULTIPLE - n;
    (total / 2, total - total / 2)
}

impl S3mNet {
    pub fn new(config: &ModelConfig, device: &Device) -> Result<Self, ConfigError> {
        config.validate()?;
        let semantic = config.task != Task::StereoOnly;
        let net = Self {
            stereo: (config.task != Task::SegmentationOnly)
                .then(|| StereoBranch::new(config, device)),
            encoder: (config.task == Task::SegmentationOnly)
                .then(|| JointEncoder::new(config, device)),
            ffa: semantic.then(|| Ffa::new(config, device)),
            decoder: semantic.then(|| Decoder::new(config, device)),
            config: config.clone(),
        };
        net.visit(&mut DrawParameters);
        Ok(net)
    }

    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// The same weights running `iters` update iterations at test time (a knob of the paper,
    /// not of training: the exported file records it and the core runs what the file says).
    pub fn with_test_iters(mut self, iters: usize) -> Result<Self, ConfigError> {
        self.config.update.test_iters = iters;
        self.config.validate()?;
        Ok(self)
    }

    /// The same network with `which` batch norms learning statistics in training (a training
    /// knob: the record and the exported file do not store it, so set it after loading).
    pub fn with_batch_statistics(mut self, which: BatchStatistics) -> Self {
        if which == BatchStatistics::Matching
            && let Some(e) = self.stereo.as_mut().map(|s| &mut s.encoder)
        {
            if let Some(block) = e.matching_block.as_mut() {
                block.learn_statistics();
            }
            if let Some(feature) = e.feature.as_mut() {
                feature.learn_statistics();
            }
        }
        self
    }

    /// Runs the network on a rectified pair [B, 3, H, W] in [−1, 1] of any size: the pair is
    /// replicate-padded to a multiple of 32 and the outputs are cropped back.
    pub fn forward(&self, left: Tensor<4>, right: Tensor<4>, mode: Mode) -> Output {
        let [_, _, h, w] = left.dims();
        let ((top, bottom), (lft, rgt)) = (padding(h), padding(w));
        let pad = |x: Tensor<4>| {
            if top + bottom + lft + rgt == 0 {
                x
            } else {
                x.pad([(top, bottom), (lft, rgt)], PadMode::Edge)
            }
        };
        let crop = |x: Tensor<4>| {
            let [b, c, _, _] = x.dims();
            x.slice([0..b, 0..c, top..top + h, lft..lft + w])
        };
        let (left, right) = (pad(left), pad(right));
        let u = &self.config.update;
        let (iters, all) = match mode {
            Mode::Train => (u.train_iters, true),
            Mode::Test => (u.test_iters, false),
        };
        let (disparities, features) = match (&self.stereo, &self.encoder) {
            (Some(stereo), _) => {
                let out = stereo.forward(left, right, iters, all);
                (out.disparities, out.features)
            }
            (None, Some(encoder)) => (Vec::new(), encoder.left_features(left)),
            (None, None) => unreachable!("S3mNet::new builds one of the two"),
        };
        let logits = match (&self.ffa, &self.decoder) {
            (Some(ffa), Some(decoder)) => {
                let fused = ffa.forward(&features, disparities.last().cloned());
                Some(crop(decoder.forward(fused)))
            }
            _ => None,
        };
        Output {
            disparities: disparities.into_iter().map(crop).collect(),
            logits,
        }
    }
}

/// Burn draws a parameter's initial values lazily, at its first use. Drawing them all at
/// construction, in module order, makes a new network's weights a function of the seed alone,
/// not of what touches them first (a forward, a fork to another device, an export): without it,
/// a data-parallel run (which forks before the first forward) started from other weights than a
/// one-device run with the same seed.
struct DrawParameters;

impl ModuleVisitor for DrawParameters {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let _ = param.val();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Preset;
    use burn::tensor::Distribution;

    #[test]
    fn any_input_size_comes_back_at_that_size_for_every_task() {
        let device = Device::flex();
        device.seed(3);
        for task in [Task::Joint, Task::StereoOnly, Task::SegmentationOnly] {
            let mut cfg = Preset::Tiny.config(5);
            cfg.task = task;
            let net = S3mNet::new(&cfg, &device).unwrap();
            let image =
                || Tensor::<4>::random([1, 3, 40, 70], Distribution::Uniform(-1.0, 1.0), &device);
            let out = net.forward(image(), image(), Mode::Train);
            let n = if task == Task::SegmentationOnly {
                0
            } else {
                cfg.update.train_iters
            };
            assert_eq!(out.disparities.len(), n, "{task:?}");
            assert!(out.disparities.iter().all(|d| d.dims() == [1, 1, 40, 70]));
            assert_eq!(
                out.logits.as_ref().map(|l| l.dims()),
                (task != Task::StereoOnly).then_some([1, 5, 40, 70])
            );
            let test = net.forward(image(), image(), Mode::Test);
            assert_eq!(
                test.disparities.len(),
                usize::from(task != Task::SegmentationOnly)
            );
        }
        assert_eq!(padding(40), (12, 12));
        assert_eq!(padding(375), (4, 5));
        assert_eq!(padding(64), (0, 0));
    }

    #[test]
    fn test_iterations_are_a_knob_of_the_trained_weights() {
        let device = Device::flex();
        device.seed(5);
        let net = S3mNet::new(&Preset::Tiny.config(5), &device).unwrap();
        assert!(net.clone().with_test_iters(0).is_err(), "validated");
        let image =
            || Tensor::<4>::random([1, 3, 32, 64], Distribution::Uniform(-1.0, 1.0), &device);
        let (left, right) = (image(), image());
        let disparity = |iters| {
            let net = net.clone().with_test_iters(iters).unwrap();
            assert_eq!(net.config().update.test_iters, iters);
            let mut out = net.forward(left.clone(), right.clone(), Mode::Test);
            out.disparities
                .remove(0)
                .into_data()
                .try_to_vec_as::<f32>()
                .unwrap()
        };
        assert_ne!(
            disparity(1),
            disparity(3),
            "more iterations refine the field"
        );
    }

    #[test]
    fn only_the_chosen_batch_norms_learn_statistics_in_training() {
        let device = Device::flex().autodiff();
        device.seed(9);
        let image =
            || Tensor::<4>::random([1, 3, 32, 64], Distribution::Uniform(-1.0, 1.0), &device);
        let (left, right) = (image(), image());
        // (matching head's first BN, stem BN) running means after one training forward.
        let means = |which| {
            let net = S3mNet::new(&Preset::Tiny.config(5), &device)
                .unwrap()
                .with_batch_statistics(which);
            net.forward(left.clone(), right.clone(), Mode::Train);
            let encoder = &net.stereo.as_ref().unwrap().encoder;
            let block = encoder.matching_block.as_ref().unwrap();
            let bn = |n: &crate::model::blocks::NormLayer| {
                let v = n.batch.as_ref().unwrap().running_mean.value_sync();
                v.abs().sum().into_scalar::<f32>()
            };
            (bn(&block.norm1), bn(&encoder.stem.norm))
        };
        // Stored statistics start at mean 0; only a learning norm moves them.
        assert_eq!(means(BatchStatistics::Fixed), (0.0, 0.0));
        let (matching, stem) = means(BatchStatistics::Matching);
        assert!(
            matching > 1e-3,
            "the matching head tracks its batches: {matching}"
        );
        assert_eq!(stem, 0.0, "the rest stays frozen");
    }

    #[test]
    fn single_task_variants_hold_only_their_branches() {
        let device = Device::flex();
        let params = |task| {
            let mut cfg = Preset::Tiny.config(5);
            cfg.task = task;
            S3mNet::new(&cfg, &device).unwrap().num_params()
        };
        let (joint, stereo, seg) = (
            params(Task::Joint),
            params(Task::StereoOnly),
            params(Task::SegmentationOnly),
        );
        assert!(stereo < joint && seg < joint, "{stereo} {seg} {joint}");
        let mut bad = Preset::Tiny.config(5);
        bad.classes = 0;
        assert!(S3mNet::new(&bad, &device).is_err());
    }
}
