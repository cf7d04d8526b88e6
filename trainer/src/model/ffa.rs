//! The feature fusion adaptation (FFA) module, built as the paper intends (decision 2): the
//! disparity encoder E^D, the adaptation A_i (remap R for levels 1–3, encoding E for 4–5) and
//! the fusion ⊕, all persistent trained modules, each level at its own resolution 1/2^i.

use crate::config::{BlockKind, Fusion, ModelConfig, Norm, Task};
use crate::model::blocks::Conv;
use crate::model::blocks::{ConvNormRelu, NormLayer, ResNetBlock, conv, resnet_stage};
use burn::module::Module;
use burn::tensor::activation::relu;
use burn::tensor::module::max_pool2d;
use burn::tensor::ops::MaxPoolOptions;
use burn::tensor::{Device, Tensor};

/// Number of fused levels (1/2 … 1/32), the decoder's depth.
pub const LEVELS: usize = 5;

/// E^D (decision 3): a ResNet with a 1-channel stem over the normalised disparity D_n; its
/// five stage outputs E^D_1..5 sit at 1/2 … 1/32 with `level_channels()` channels.
#[derive(Module, Debug)]
pub struct DisparityEncoder {
    /// 7×7 stride-2 conv without bias (ResNet's conv1), 1 → stem channels.
    pub stem: Conv,
    pub stem_norm: NormLayer,
    /// ResNet layer1..4; layer1 follows the stem's max-pool at stride 1, the others stride 2.
    pub stages: Vec<Vec<ResNetBlock>>,
}

impl DisparityEncoder {
    pub fn new(cfg: &ModelConfig, device: &Device) -> Self {
        let e = &cfg.ffa.disparity_encoder;
        let mut cin = e.stem;
        let stages = (0..4)
            .map(|s| {
                let stage = resnet_stage(
                    e.block,
                    cin,
                    e.widths[s],
                    e.blocks[s],
                    if s == 0 { 1 } else { 2 },
                    device,
                );
                cin = ResNetBlock::out_channels(e.block, e.widths[s]);
                stage
            })
            .collect();
        Self {
            stem: conv(1, e.stem, 7, 2, false, device),
            stem_norm: NormLayer::new(Norm::Batch, e.stem, device),
            stages,
        }
    }

    /// E^D_1..5 of an already normalised disparity map [B, 1, H, W].
    pub fn forward(&self, disparity: Tensor<4>) -> Vec<Tensor<4>> {
        let stem = relu(self.stem_norm.forward(self.stem.forward(disparity)));
        let pool = MaxPoolOptions::new([3, 3])
            .with_stride([2, 2])
            .with_padding([1, 1]);
        let mut x = max_pool2d(stem.clone(), pool);
        let mut out = vec![stem];
        for stage in &self.stages {
            x = stage.iter().fold(x, |x, block| block.forward(x));
            out.push(x.clone());
        }
        out
    }
}

/// The FFA module: F^F_i = A_i ⊕ E^D_i, where A_i = R(F_{taps[i]}) for levels 1–3 and
/// A_i = E(F^F_{i−1}) (a strided residual block on the fused level above) for levels 4–5.
#[derive(Module, Debug)]
pub struct Ffa {
    /// E^D; `None` for [`Task::SegmentationOnly`], where F^F_i = A_i.
    pub disparity_encoder: Option<DisparityEncoder>,
    /// R of levels 1–3: 3×3 conv + BN + ReLU, stride 2 where the tap is at twice the
    /// level's resolution.
    pub remap: Vec<ConvNormRelu>,
    /// E of levels 4–5: one stride-2 residual block of E^D's block kind.
    pub encode: Vec<ResNetBlock>,
    /// ⊕ as concatenation: one 1×1 conv per level; empty for additive fusion.
    pub fuse: Vec<Conv>,
    /// Shared-encoder map (1-based) remapped into levels 1–3.
    pub taps: [usize; 3],
    /// E^D's input is D_n / max_disparity.
    pub max_disparity: f32,
    /// Whether the semantic gradients stop at D_n.
    pub detach_disparity: bool,
}

impl Ffa {
    /// Builds the module for a configuration that passed [`ModelConfig::validate`], which
    /// guarantees every tap sits at its level's resolution or twice it.
    pub fn new(cfg: &ModelConfig, device: &Device) -> Self {
        let ch = cfg.level_channels();
        let block = cfg.ffa.disparity_encoder.block;
        let remap = cfg
            .ffa
            .taps
            .iter()
            .enumerate()
            .map(|(level, &tap)| {
                let level_scale = 2 << level;
                let stride = if cfg.feature_scale(tap) * 2 == level_scale {
                    2
                } else {
                    1
                };
                ConvNormRelu::new(
                    cfg.feature_channels(tap),
                    ch[level],
                    3,
                    stride,
                    Norm::Batch,
                    device,
                )
            })
            .collect();
        let encode = (3..LEVELS)
            .map(|level| {
                let width = match block {
                    BlockKind::Basic => ch[level],
                    BlockKind::Bottleneck => ch[level] / 4,
                };
                ResNetBlock::new(block, ch[level - 1], width, 2, device)
            })
            .collect();
        let joint = cfg.task != Task::SegmentationOnly;
        let fuse = match cfg.ffa.fusion {
            Fusion::Concat if joint => ch
                .iter()
                .map(|&c| conv(2 * c, c, 1, 1, true, device))
                .collect(),
            _ => Vec::new(),
        };
        Self {
            disparity_encoder: joint.then(|| DisparityEncoder::new(cfg, device)),
            remap,
            encode,
            fuse,
            taps: cfg.ffa.taps,
            max_disparity: cfg.max_disparity,
            detach_disparity: cfg.ffa.detach_disparity,
        }
    }

    /// The five fused maps F^F_1..5, finest first.
    ///
    /// `features[k − 1]` is the shared encoder's map F_k of the left image and must reach the
    /// deepest tap; `disparity` is the last full-resolution prediction D_n [B, 1, H, W],
    /// positive, ignored for [`Task::SegmentationOnly`].
    ///
    /// # Panics
    /// If the module has E^D (joint task) and `disparity` is `None`.
    pub fn forward(&self, features: &[Tensor<4>], disparity: Option<Tensor<4>>) -> Vec<Tensor<4>> {
        let mut encoded = self.disparity_encoder.as_ref().map(|e| {
            let d = disparity.expect("the joint FFA needs the disparity D_n") / self.max_disparity;
            e.forward(if self.detach_disparity { d.detach() } else { d })
                .into_iter()
        });
        let mut fused: Vec<Tensor<4>> = Vec::with_capacity(LEVELS);
        for level in 0..LEVELS {
            let adapted = match level {
                0..3 => self.remap[level].forward(features[self.taps[level] - 1].clone()),
                _ => self.encode[level - 3].forward(fused[level - 1].clone()),
            };
            let out = match encoded.as_mut().and_then(Iterator::next) {
                None => adapted,
                Some(e) if self.fuse.is_empty() => adapted + e,
                Some(e) => self.fuse[level].forward(Tensor::cat(vec![adapted, e], 1)),
            };
            fused.push(out);
        }
        fused
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::config::Preset;
    use burn::tensor::Distribution;

    pub(crate) const B: usize = 2;
    pub(crate) const H: usize = 64;
    pub(crate) const W: usize = 128;

    /// `tiny` with additive fusion, with concatenation, and segmentation only.
    pub(crate) fn variants() -> [ModelConfig; 3] {
        let add = Preset::Tiny.config(5);
        let mut concat = add.clone();
        concat.ffa.fusion = Fusion::Concat;
        let mut seg = add.clone();
        seg.task = Task::SegmentationOnly;
        [add, concat, seg]
    }

    /// Random shared maps F_1..5 of `cfg` for a B×H×W input and a positive disparity D_n.
    pub(crate) fn inputs(cfg: &ModelConfig, device: &Device) -> (Vec<Tensor<4>>, Tensor<4>) {
        let features = (1..=5)
            .map(|k| {
                let s = cfg.feature_scale(k);
                let shape = [B, cfg.feature_channels(k), H / s, W / s];
                Tensor::random(shape, Distribution::Normal(0.0, 1.0), device)
            })
            .collect();
        let disparity = Tensor::random([B, 1, H, W], Distribution::Uniform(0.0, 120.0), device);
        (features, disparity)
    }

    #[test]
    fn fused_levels_sit_at_their_resolution_with_level_channels() {
        let device = Device::flex();
        device.seed(21);
        for cfg in variants() {
            cfg.validate().unwrap();
            let ffa = Ffa::new(&cfg, &device);
            let joint = cfg.task == Task::Joint;
            assert_eq!(ffa.disparity_encoder.is_some(), joint);
            assert_eq!(
                ffa.fuse.len(),
                if joint && cfg.ffa.fusion == Fusion::Concat {
                    LEVELS
                } else {
                    0
                }
            );
            let (features, disparity) = inputs(&cfg, &device);
            let fused = ffa.forward(&features, joint.then_some(disparity));
            let ch = cfg.level_channels();
            let want: Vec<_> = (0..LEVELS)
                .map(|l| [B, ch[l], H >> (l + 1), W >> (l + 1)])
                .collect();
            assert_eq!(
                fused.iter().map(Tensor::dims).collect::<Vec<_>>(),
                want,
                "{:?}",
                cfg.ffa.fusion
            );
        }
    }

    #[test]
    fn semantic_gradients_reach_the_disparity_unless_detached() {
        let device = Device::flex().autodiff();
        device.seed(22);
        for detach in [false, true] {
            let mut cfg = Preset::Tiny.config(5);
            cfg.ffa.detach_disparity = detach;
            let ffa = Ffa::new(&cfg, &device);
            let (features, disparity) = inputs(&cfg, &device);
            let disparity = disparity.require_grad();
            let fused = ffa.forward(&features, Some(disparity.clone()));
            let loss = fused
                .into_iter()
                .map(|x| x.sum())
                .reduce(|a, b| a + b)
                .unwrap();
            let grad = disparity.grad(&loss.backward());
            let reached = grad.is_some_and(|g| g.abs().sum().into_scalar::<f32>() > 0.0);
            assert_eq!(reached, !detach);
        }
    }
}
