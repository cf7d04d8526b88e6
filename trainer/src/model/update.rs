//! RAFT-Stereo's multi-level GRU update operator (architecture §3): the motion encoder, one
//! convolutional GRU per resolution level wired coarse → fine, and the flow and mask heads.
//!
//! The disparity field has **one** channel (the x-flow). RAFT-Stereo carries RAFT's 2-channel
//! optical flow with the y half forced to zero; that channel carries no information, so the
//! motion encoder takes the x-flow alone, its fusion conv outputs motion[1] + motion[3] − 1
//! channels and the raw x-flow is appended (RAFT-Stereo: 126 plus both flow channels = 128),
//! and the flow head predicts one channel.

use crate::config::ModelConfig;
use crate::model::blocks::{Conv, conv, like};
use burn::module::Module;
use burn::tensor::activation::{relu, sigmoid, tanh};
use burn::tensor::module::{avg_pool2d, interpolate};
use burn::tensor::ops::{AvgPoolOptions, InterpolateMode, InterpolateOptions};
use burn::tensor::{Device, Tensor};

/// Channels of the disparity field (x-flow only, see the module doc).
pub const FLOW_CHANNELS: usize = 1;

/// Encodes the correlation features and the current flow into the finest GRU's input.
#[derive(Module, Debug)]
pub struct MotionEncoder {
    corr1: Conv,
    corr2: Conv,
    flow1: Conv,
    flow2: Conv,
    fuse: Conv,
}

impl MotionEncoder {
    pub fn new(cfg: &ModelConfig, device: &Device) -> Self {
        let m = cfg.update.motion;
        let corr_channels = cfg.corr.levels * (2 * cfg.corr.radius + 1);
        Self {
            corr1: conv(corr_channels, m[0], 1, 1, true, device),
            corr2: conv(m[0], m[1], 3, 1, true, device),
            flow1: conv(FLOW_CHANNELS, m[2], 7, 1, true, device),
            flow2: conv(m[2], m[3], 3, 1, true, device),
            // validate() keeps the widths positive, so there is room for the flow.
            fuse: conv(
                m[1] + m[3],
                cfg.update.motion_channels() - FLOW_CHANNELS,
                3,
                1,
                true,
                device,
            ),
        }
    }

    /// [B, motion[1] + motion[3], h, w]: fused features followed by the raw flow.
    pub fn forward(&self, corr: Tensor<4>, flow: Tensor<4>) -> Tensor<4> {
        let c = relu(self.corr2.forward(relu(self.corr1.forward(corr))));
        let f = relu(self.flow2.forward(relu(self.flow1.forward(flow.clone()))));
        let fused = relu(self.fuse.forward(Tensor::cat(vec![c, f], 1)));
        let flow = like(flow, &fused);
        Tensor::cat(vec![fused, flow], 1)
    }
}

/// A convolutional GRU whose gates also receive the context maps (cz, cr, cq), computed once
/// per image pair by the context encoder.
#[derive(Module, Debug)]
pub struct ConvGru {
    pub convz: Conv,
    pub convr: Conv,
    pub convq: Conv,
}

impl ConvGru {
    pub fn new(hidden: usize, input: usize, device: &Device) -> Self {
        let gate = || conv(hidden + input, hidden, 3, 1, true, device);
        Self {
            convz: gate(),
            convr: gate(),
            convq: gate(),
        }
    }

    /// h ← (1 − z)·h + z·q with z, r = σ(conv([h, x]) + c_z|r), q = tanh(conv([r·h, x]) + cq);
    /// `inputs` are concatenated into x.
    pub fn forward(
        &self,
        h: Tensor<4>,
        context: &[Tensor<4>; 3],
        inputs: Vec<Tensor<4>>,
    ) -> Tensor<4> {
        let x = Tensor::cat(inputs, 1);
        let hx = Tensor::cat(vec![h.clone(), x.clone()], 1);
        let [cz, cr, cq] = context.clone();
        let z = sigmoid(self.convz.forward(hx.clone()) + cz);
        let r = sigmoid(self.convr.forward(hx) + cr);
        let q = tanh(self.convq.forward(Tensor::cat(vec![r * h.clone(), x], 1)) + cq);
        h.clone() + z * (q - h)
    }
}

/// Two convs with a ReLU between them, the shape of both output heads.
#[derive(Module, Debug)]
pub struct Head {
    conv1: Conv,
    conv2: Conv,
}

impl Head {
    fn new(hidden: usize, head_hidden: usize, out: usize, k2: usize, device: &Device) -> Self {
        Self {
            conv1: conv(hidden, head_hidden, 3, 1, true, device),
            conv2: conv(head_hidden, out, k2, 1, true, device),
        }
    }

    fn forward(&self, h: Tensor<4>) -> Tensor<4> {
        self.conv2.forward(relu(self.conv1.forward(h)))
    }
}

/// RAFT's mask scale "to balance gradients" (architecture §3.4).
const MASK_SCALE: f64 = 0.25;

/// The update operator: GRU level 0 runs at the disparity field's resolution 1/f, level k at
/// 1/(f·2^k).
#[derive(Module, Debug)]
pub struct UpdateBlock {
    pub motion: MotionEncoder,
    /// One GRU per level, finest first.
    pub grus: Vec<ConvGru>,
    pub flow_head: Head,
    pub mask_head: Head,
}

impl UpdateBlock {
    pub fn new(cfg: &ModelConfig, device: &Device) -> Self {
        let (levels, hidden) = (cfg.update.gru_levels, cfg.update.hidden);
        let f = 1 << cfg.encoder.n_downsample;
        let grus = (0..levels)
            .map(|k| {
                // Level 0 reads the motion features, the others the pooled finer state; all
                // but the coarsest also read the resized coarser state.
                let below = if k == 0 {
                    cfg.update.motion_channels()
                } else {
                    hidden
                };
                let above = if k + 1 < levels { hidden } else { 0 };
                ConvGru::new(hidden, below + above, device)
            })
            .collect();
        Self {
            motion: MotionEncoder::new(cfg, device),
            grus,
            flow_head: Head::new(hidden, cfg.update.head_hidden, FLOW_CHANNELS, 3, device),
            mask_head: Head::new(hidden, cfg.update.head_hidden, 9 * f * f, 1, device),
        }
    }

    /// The slow-fast schedule's extra passes: refreshes only the `n` coarsest levels, without
    /// motion features or heads. Level 0 is never refreshed here (it needs the motion
    /// features), so `n` is at most the number of levels − 1.
    pub fn refresh_coarse(&self, hidden: &mut [Tensor<4>], context: &[[Tensor<4>; 3]], n: usize) {
        let first = self.grus.len().saturating_sub(n).max(1);
        for k in (first..self.grus.len()).rev() {
            self.step(k, hidden, context, pool2x(hidden[k - 1].clone()));
        }
    }

    /// One full update call: every level coarse → fine, then Δflow [B, 1, h, w] and, if
    /// `with_mask`, the convex-upsampling mask logits [B, 9·f², h, w] (already × 0.25).
    /// `hidden` and `context` are finest first, one entry per level.
    pub fn forward(
        &self,
        hidden: &mut [Tensor<4>],
        context: &[[Tensor<4>; 3]],
        corr: Tensor<4>,
        flow: Tensor<4>,
        with_mask: bool,
    ) -> (Tensor<4>, Option<Tensor<4>>) {
        self.refresh_coarse(hidden, context, self.grus.len() - 1);
        self.step(0, hidden, context, self.motion.forward(corr, flow));
        let delta = self.flow_head.forward(hidden[0].clone());
        let mask = with_mask.then(|| {
            self.mask_head
                .forward(hidden[0].clone())
                .mul_scalar(MASK_SCALE)
        });
        (delta, mask)
    }

    /// Updates level k (architecture §3.4) from `below` (the pooled, not yet updated state of
    /// level k − 1, or the motion features for level 0) and the freshly updated state of
    /// level k + 1 resized to level k's size.
    fn step(
        &self,
        k: usize,
        hidden: &mut [Tensor<4>],
        context: &[[Tensor<4>; 3]],
        below: Tensor<4>,
    ) {
        let mut inputs = vec![below];
        if k + 1 < self.grus.len() {
            let [_, _, h, w] = hidden[k].dims();
            inputs.push(interp(hidden[k + 1].clone(), [h, w]));
        }
        hidden[k] = self.grus[k].forward(hidden[k].clone(), &context[k], inputs);
    }
}

/// Average pool 3×3, stride 2, padding 1, the zero padding counted in the mean (PyTorch's
/// default, which RAFT-Stereo uses to hand a level's state to the next coarser one).
pub fn pool2x(x: Tensor<4>) -> Tensor<4> {
    avg_pool2d(
        x,
        AvgPoolOptions::new([3, 3])
            .with_stride([2, 2])
            .with_padding([1, 1])
            .with_count_include_pad(true),
    )
}

/// Bilinear resize with aligned corners, to hand a level's state to the next finer one.
pub fn interp(x: Tensor<4>, size: [usize; 2]) -> Tensor<4> {
    interpolate(
        x,
        InterpolateOptions::new(InterpolateMode::Bilinear)
            .with_align_corners(true)
            .with_output_size(size),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Param;
    use burn::tensor::{Distribution, TensorData};

    #[test]
    fn pool2x_counts_the_zero_padding() {
        let device = Device::flex();
        let x = Tensor::<4>::ones([1, 1, 4, 4], &device);
        // Windows over rows/cols {−1,0,1} and {1,2,3}: 4, 6, 6 and 9 of the 9 cells are inside.
        let got = pool2x(x).into_data().try_to_vec_as::<f32>().unwrap();
        let want = [4.0 / 9.0, 6.0 / 9.0, 6.0 / 9.0, 1.0];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{got:?}");
        }
        assert_eq!(got.len(), 4);
    }

    #[test]
    fn gru_blends_the_state_with_the_candidate_by_z() {
        let device = Device::flex();
        device.seed(5);
        let mut gru = ConvGru::new(2, 3, &device);
        // With zero convolutions the gates are the context terms alone.
        for c in [&mut gru.convz, &mut gru.convr, &mut gru.convq] {
            c.weight = Param::from_tensor(c.weight.val().zeros_like());
            c.bias = c
                .bias
                .as_ref()
                .map(|b| Param::from_tensor(b.val().zeros_like()));
        }
        let rand = || Tensor::<4>::random([1, 2, 2, 2], Distribution::Normal(0.0, 1.0), &device);
        let (h, cz, cr, cq) = (rand(), rand(), rand(), rand());
        let x = Tensor::<4>::random([1, 3, 2, 2], Distribution::Normal(0.0, 1.0), &device);
        let got = gru.forward(h.clone(), &[cz.clone(), cr, cq.clone()], vec![x]);
        let z = sigmoid(cz);
        let want = (z.clone().neg() + 1.0) * h + z * tanh(cq);
        let diff = (got - want).abs().max().into_scalar::<f32>();
        assert!(diff < 1e-6, "{diff}");
    }

    #[test]
    fn update_shapes_and_slow_fast_passes_touch_only_coarse_levels() {
        let device = Device::flex();
        device.seed(9);
        let cfg = crate::config::Preset::Tiny.config(5);
        let block = UpdateBlock::new(&cfg, &device);
        let hid = cfg.update.hidden;
        let sizes = [[8, 16], [4, 8], [2, 4]];
        let rand = |c: usize, [h, w]: [usize; 2]| {
            Tensor::<4>::random([2, c, h, w], Distribution::Normal(0.0, 1.0), &device)
        };
        let mut hidden: Vec<_> = sizes.iter().map(|&s| rand(hid, s)).collect();
        let context: Vec<[Tensor<4>; 3]> = sizes
            .iter()
            .map(|&s| [rand(hid, s), rand(hid, s), rand(hid, s)])
            .collect();
        let before = hidden.clone();
        block.refresh_coarse(&mut hidden, &context, 2);
        let changed = |a: &Tensor<4>, b: &Tensor<4>| {
            (a.clone() - b.clone()).abs().max().into_scalar::<f32>() > 0.0
        };
        assert!(!changed(&hidden[0], &before[0]));
        assert!(changed(&hidden[1], &before[1]) && changed(&hidden[2], &before[2]));
        let corr = rand(10, sizes[0]);
        let flow = Tensor::<4>::from_data(
            TensorData::new(vec![-1.5f32; 2 * 8 * 16], [2, 1, 8, 16]),
            &device,
        );
        let (delta, mask) = block.forward(&mut hidden, &context, corr, flow, true);
        assert_eq!(delta.dims(), [2, 1, 8, 16]);
        assert_eq!(mask.map(|m| m.dims()), Some([2, 9 * 16, 8, 16]));
        assert!(changed(&hidden[0], &before[0]));
        assert_eq!(
            hidden.iter().map(|h| h.dims()).collect::<Vec<_>>(),
            before.iter().map(|h| h.dims()).collect::<Vec<_>>()
        );
    }
}
