//! The stereo branch (RAFT-Stereo, architecture §1–§3): the joint encoder, the correlation
//! pyramid built per pair and the iterative GRU refinement of the disparity field.
//!
//! Internally the field is RAFT-Stereo's x-flow from the left to the right image (negative
//! disparity) so that x1 + flow is the right-image column; only positive disparity leaves this
//! module (decision 5).

use crate::config::{CorrConfig, ModelConfig};
use crate::model::blocks::like;
use crate::model::corr::CorrBlock;
use crate::model::encoder::JointEncoder;
use crate::model::update::UpdateBlock;
use crate::model::upsample::convex_upsample;
use burn::module::Module;
use burn::tensor::{Device, Int, Tensor};

/// What the stereo branch hands to the loss and to the FFA module.
#[derive(Debug, Clone)]
pub struct StereoOutput {
    /// Positive disparity in full-resolution pixels, [B, 1, H, W]: every iteration's map
    /// when upsampling all (training), else only the last.
    pub disparities: Vec<Tensor<4>>,
    /// The last iteration's positive disparity at 1/f, in 1/f-resolution pixels.
    pub low_res: Tensor<4>,
    /// The encoder's left maps F1, F2, … (index 0 = layer1), for the FFA module.
    pub features: Vec<Tensor<4>>,
}

/// RAFT-Stereo with the shared backbone.
#[derive(Module, Debug)]
pub struct StereoBranch {
    pub encoder: JointEncoder,
    pub update: UpdateBlock,
    #[module(skip)]
    corr: CorrConfig,
    /// The disparity field's downsampling f = 2^n_downsample.
    factor: usize,
    slow_fast: bool,
}

impl StereoBranch {
    /// Builds the branch; `cfg` must have passed `ModelConfig::validate`.
    pub fn new(cfg: &ModelConfig, device: &Device) -> Self {
        Self {
            encoder: JointEncoder::new(cfg, device),
            update: UpdateBlock::new(cfg, device),
            corr: cfg.corr,
            factor: 1 << cfg.encoder.n_downsample,
            slow_fast: cfg.update.slow_fast,
        }
    }

    /// Runs `iters` (≥ 1) refinement steps from D0 = 0 on a padded pair (see
    /// [`JointEncoder::forward`]). Each step reads the correlation at detached coordinates, so
    /// gradients flow through the hidden states, not through the sequence of disparities.
    pub fn forward(
        &self,
        left: Tensor<4>,
        right: Tensor<4>,
        iters: usize,
        upsample_all: bool,
    ) -> StereoOutput {
        let enc = self.encoder.forward(left, right);
        let [b, _, h, w] = enc.fmap1.dims();
        let device = enc.fmap1.device();
        let corr = CorrBlock::new(enc.fmap1, enc.fmap2, &self.corr);
        let columns = Tensor::<1, Int>::arange(0..w as i64, &device)
            .float()
            .reshape([1, 1, 1, w])
            .expand([b, 1, h, w]);
        let (mut hidden, context) = (enc.hidden, enc.context);
        let mut flow = Tensor::<4>::zeros([b, 1, h, w], &device);
        let mut disparities = Vec::new();
        for i in 0..iters {
            flow = flow.detach();
            let features = corr.lookup(columns.clone() + flow.clone());
            if self.slow_fast {
                // RAFT-Stereo's real-time schedule: the coarse levels get extra passes.
                for n in 1..hidden.len() {
                    self.update.refresh_coarse(&mut hidden, &context, n);
                }
            }
            let upsample = upsample_all || i + 1 == iters;
            let (delta, mask) =
                self.update
                    .forward(&mut hidden, &context, features, flow.clone(), upsample);
            flow = flow.clone() + like(delta, &flow);
            if let Some(mask) = mask {
                disparities.push(convex_upsample(flow.clone(), mask, self.factor).neg());
            }
        }
        StereoOutput {
            disparities,
            low_res: flow.neg(),
            features: enc.features,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{CorrImpl, Preset};
    use burn::tensor::Distribution;

    fn max_diff(a: &Tensor<4>, b: &Tensor<4>) -> f32 {
        (a.clone() - b.clone()).abs().max().into_scalar::<f32>()
    }

    #[test]
    fn tiny_batch_of_two_has_the_right_shapes_and_independent_samples() {
        let device = Device::flex();
        device.seed(21);
        let cfg = Preset::Tiny.config(5);
        let branch = StereoBranch::new(&cfg, &device);
        let image =
            || Tensor::<4>::random([2, 3, 64, 128], Distribution::Uniform(-1.0, 1.0), &device);
        let (left, right) = (image(), image());
        let out = branch.forward(left.clone(), right.clone(), 2, true);
        assert_eq!(out.disparities.len(), 2);
        assert!(out.disparities.iter().all(|d| d.dims() == [2, 1, 64, 128]));
        assert_eq!(out.low_res.dims(), [2, 1, 16, 32]);
        assert_eq!(out.features.len(), 5);
        assert!(
            max_diff(&out.disparities[1], &out.disparities[0]) > 0.0,
            "the second step should move"
        );

        let one = |t: &Tensor<4>| t.clone().narrow(0, 1, 1);
        let alone = branch.forward(one(&left), one(&right), 2, false);
        assert_eq!(alone.disparities.len(), 1);
        assert!(max_diff(&alone.disparities[0], &one(&out.disparities[1])) < 1e-5);
        assert!(max_diff(&alone.low_res, &one(&out.low_res)) < 1e-5);
        for (a, f) in alone.features.iter().zip(&out.features) {
            assert!(max_diff(a, &one(f)) < 1e-5);
        }
    }

    #[test]
    fn real_time_topology_runs_with_slow_fast_and_alt() {
        let device = Device::flex();
        device.seed(22);
        // The edge preset's topology (ds 3, 2 levels, slow-fast) at tiny widths.
        let mut cfg = Preset::Tiny.config(5);
        cfg.encoder.n_downsample = 3;
        cfg.update.gru_levels = 2;
        cfg.update.slow_fast = true;
        cfg.corr.implementation = CorrImpl::Alt;
        cfg.ffa.taps = [1, 2, 3];
        cfg.validate().unwrap();
        let branch = StereoBranch::new(&cfg, &device);
        let image =
            || Tensor::<4>::random([1, 3, 32, 64], Distribution::Uniform(-1.0, 1.0), &device);
        let out = branch.forward(image(), image(), 2, false);
        assert_eq!(
            out.disparities.iter().map(|d| d.dims()).collect::<Vec<_>>(),
            [[1, 1, 32, 64]]
        );
        assert_eq!(out.low_res.dims(), [1, 1, 4, 8]);
        assert_eq!(out.features.len(), 4);
    }

    #[test]
    fn the_last_disparity_trains_the_encoder() {
        let device = Device::flex().autodiff();
        device.seed(23);
        let branch = StereoBranch::new(&Preset::Tiny.config(5), &device);
        let image =
            || Tensor::<4>::random([1, 3, 32, 64], Distribution::Uniform(-1.0, 1.0), &device);
        let out = branch.forward(image(), image(), 2, true);
        let grads = out.disparities[1].clone().mean().backward();
        let stem = branch.encoder.stem.conv.weight.val().grad(&grads);
        let matching = branch
            .encoder
            .matching_conv
            .as_ref()
            .unwrap()
            .weight
            .val()
            .grad(&grads);
        let norm = |g: Option<Tensor<4>>| g.map(|g| g.abs().sum().into_scalar::<f32>());
        assert!(
            norm(stem).is_some_and(|n| n > 0.0),
            "no gradient at the stem"
        );
        assert!(
            norm(matching).is_some_and(|n| n > 0.0),
            "no gradient through the correlation"
        );
    }
}
