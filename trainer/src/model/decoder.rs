//! The densely connected skip-connection decoder (SNE-RoadSeg's UNet++-style decoder,
//! architecture §5, decision 4), generated from the level list rather than node by node.

use crate::config::{ModelConfig, Norm};
use crate::model::blocks::Conv;
use crate::model::blocks::{ConvNormRelu, conv};
use crate::model::ffa::LEVELS;
use burn::module::Module;
use burn::tensor::module::interpolate;
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};
use burn::tensor::{Device, Tensor};

/// Levels (i, j) of the nodes x_{i,j}, j ≥ 1, i + j ≤ 5, in evaluation order (column j by
/// column, finest level first): (1,1) (2,1) (3,1) (4,1) (1,2) (2,2) (3,2) (1,3) (2,3) (1,4).
/// [`Decoder::nodes`]`[k]` is the k-th pair, so its weights are named `nodes.<k>.…`.
pub fn node_order() -> impl Iterator<Item = (usize, usize)> {
    (1..LEVELS).flat_map(|j| (1..=LEVELS - j).map(move |i| (i, j)))
}

/// Bilinear resize with aligned corners (SNE-RoadSeg's ×2 upsampling) to an exact size, so
/// the result meets its skip maps.
fn upsample(x: Tensor<4>, size: [usize; 2]) -> Tensor<4> {
    interpolate(
        x,
        InterpolateOptions::new(InterpolateMode::Bilinear)
            .with_align_corners(true)
            .with_output_size(size),
    )
}

/// One node x_{i,j} = ConvBlock_i(concat[x_{i,0}, …, x_{i,j−1}, Up(x_{i+1,j−1})]).
#[derive(Module, Debug)]
pub struct Node {
    /// Up_{i+1→i}: 3×3 conv + BN + ReLU after the bilinear ×2, f_{i+1} → f_i (own weights).
    pub up: ConvNormRelu,
    /// ConvBlock_i: two 3×3 conv + BN + ReLU, (j + 1)·f_i → f_i → f_i.
    pub conv1: ConvNormRelu,
    pub conv2: ConvNormRelu,
}

impl Node {
    fn new(f_i: usize, f_below: usize, j: usize, device: &Device) -> Self {
        Self {
            up: ConvNormRelu::new(f_below, f_i, 3, 1, Norm::Batch, device),
            conv1: ConvNormRelu::new((j + 1) * f_i, f_i, 3, 1, Norm::Batch, device),
            conv2: ConvNormRelu::new(f_i, f_i, 3, 1, Norm::Batch, device),
        }
    }

    /// `skips` = x_{i,0..j−1} of this level, `below` = x_{i+1,j−1}.
    fn forward(&self, skips: &[Tensor<4>], below: Tensor<4>) -> Tensor<4> {
        let [_, _, h, w] = skips[0].dims();
        let up = self.up.forward(upsample(below, [h, w]));
        let x = Tensor::cat(skips.iter().cloned().chain([up]).collect(), 1);
        self.conv2.forward(self.conv1.forward(x))
    }
}

/// The decoder: the ten nodes of [`node_order`], then a ×2 upsampling of x_{1,4} to the
/// input resolution and a plain 3×3 conv to one logit per class (no BN/ReLU, decision 4).
#[derive(Module, Debug)]
pub struct Decoder {
    pub nodes: Vec<Node>,
    pub classifier: Conv,
}

impl Decoder {
    /// Filters f_i follow the fused levels (`level_channels()`).
    pub fn new(cfg: &ModelConfig, device: &Device) -> Self {
        let f = cfg.level_channels();
        Self {
            nodes: node_order()
                .map(|(i, j)| Node::new(f[i - 1], f[i], j, device))
                .collect(),
            classifier: conv(f[0], cfg.classes, 3, 1, true, device),
        }
    }

    /// Logits [B, classes, H, W] from the fused maps F^F_1..5 (finest first, level i at
    /// 1/2^i of the input H×W).
    pub fn forward(&self, fused: Vec<Tensor<4>>) -> Tensor<4> {
        assert_eq!(
            fused.len(),
            LEVELS,
            "the decoder takes the {LEVELS} fused levels"
        );
        // grid[i − 1] holds x_{i,0}, x_{i,1}, … as they are computed.
        let mut grid: Vec<Vec<Tensor<4>>> = fused.into_iter().map(|x| vec![x]).collect();
        for ((i, j), node) in node_order().zip(&self.nodes) {
            let x = node.forward(&grid[i - 1], grid[i][j - 1].clone());
            grid[i - 1].push(x);
        }
        let top = grid.swap_remove(0).pop().expect("level 1 holds x_{1,4}");
        let [_, _, h, w] = top.dims();
        self.classifier.forward(upsample(top, [2 * h, 2 * w]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Preset, Task};
    use crate::model::ffa::Ffa;
    use crate::model::ffa::tests::{B, H, W, inputs, variants};
    use burn::store::ModuleSnapshot;
    use burn::tensor::{Tolerance, s};

    #[test]
    fn logits_cover_the_input_for_every_variant() {
        let device = Device::flex();
        device.seed(31);
        for cfg in variants() {
            let (ffa, decoder) = (Ffa::new(&cfg, &device), Decoder::new(&cfg, &device));
            let (features, disparity) = inputs(&cfg, &device);
            let fused = ffa.forward(&features, (cfg.task == Task::Joint).then_some(disparity));
            assert_eq!(
                decoder.forward(fused).dims(),
                [B, 5, H, W],
                "{:?} {:?}",
                cfg.task,
                cfg.ffa.fusion
            );
        }
    }

    /// Decision 6: the authors' code fed sample 0's features to every sample.
    #[test]
    fn a_sample_does_not_see_the_others() {
        let device = Device::flex();
        device.seed(32);
        let cfg = Preset::Tiny.config(5);
        let (ffa, decoder) = (Ffa::new(&cfg, &device), Decoder::new(&cfg, &device));
        let logits = |(features, disparity): (Vec<Tensor<4>>, Tensor<4>)| {
            decoder.forward(ffa.forward(&features, Some(disparity)))
        };
        let (features, disparity) = inputs(&cfg, &device);
        let (new_features, new_disparity) = inputs(&cfg, &device);
        // The same batch with sample 0's inputs replaced.
        let replace_first = |x: &Tensor<4>, new: Tensor<4>| {
            Tensor::cat(vec![new.slice(s![0..1]), x.clone().slice(s![1..2])], 0)
        };
        let changed = (
            features
                .iter()
                .zip(new_features)
                .map(|(x, n)| replace_first(x, n))
                .collect(),
            replace_first(&disparity, new_disparity),
        );
        let (before, after) = (logits((features, disparity)), logits(changed));
        let first_moved = (before.clone().slice(s![0..1]) - after.clone().slice(s![0..1]))
            .abs()
            .max();
        assert!(
            first_moved.into_scalar::<f32>() > 1e-3,
            "the test must change sample 0"
        );
        let (before, after) = (before.slice(s![1..2]), after.slice(s![1..2]));
        after
            .into_data()
            .assert_approx_eq::<f32>(&before.into_data(), Tolerance::absolute(1e-5));
    }

    #[test]
    fn tiny_decoder_has_the_hand_counted_parameters() {
        // A 3×3 conv + BN + ReLU a→b holds 9ab + b (bias) + 4b (BN γ, β and the running mean
        // and variance, which num_params counts). Node (i, j) = up f_{i+1}→f_i, conv1
        // (j+1)f_i→f_i, conv2 f_i→f_i = 9·f_i·(f_{i+1} + (j+2)·f_i) + 15·f_i, f = [8,8,16,32,64]:
        //   (1,1) 72·32 + 120 = 2424     (2,1) 72·40 + 120 = 3000
        //   (3,1) 144·80 + 240 = 11760   (4,1) 288·160 + 480 = 46560
        //   (1,2) 72·40 + 120 = 3000     (2,2) 72·48 + 120 = 3576    (3,2) 144·96 + 240 = 14064
        //   (1,3) 72·48 + 120 = 3576     (2,3) 72·56 + 120 = 4152
        //   (1,4) 72·56 + 120 = 4152
        // nodes 96264, classifier 9·8·5 + 5 = 365: 96629.
        let decoder = Decoder::new(&Preset::Tiny.config(5), &Device::flex());
        assert_eq!(decoder.nodes.len(), 10);
        assert_eq!(decoder.num_params(), 96_629);
        // nodes.9 is x_{1,4}: conv1 takes 5·f_1 = 40 channels.
        let shapes: std::collections::HashMap<_, _> = decoder
            .collect(None, None, false)
            .into_iter()
            .map(|t| (t.name, t.shape.to_vec()))
            .collect();
        assert_eq!(shapes["nodes.9.conv1.conv.weight"], [8, 40, 3, 3]);
        assert_eq!(shapes["nodes.3.up.conv.weight"], [32, 64, 3, 3]);
        assert_eq!(shapes["classifier.weight"], [5, 8, 3, 3]);
    }
}
