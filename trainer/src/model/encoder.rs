//! The joint encoder (architecture §1): one residual CNN shared by both images and by both
//! tasks. Its layer3 output gives the matching features of the correlation volume; the left
//! image's deeper layers give the context encoder's heads (GRU initial states and gate
//! context) and the shared maps F1…F5 that the FFA module remaps for the semantic branch.

use crate::config::{ModelConfig, Norm, Task};
use crate::model::blocks::Conv;
use crate::model::blocks::{ConvNormRelu, KaimingFanOut, ResidualBlock, conv};
use burn::module::Module;
use burn::tensor::activation::{relu, tanh};
use burn::tensor::{Device, Tensor};

/// What the stereo branch and the FFA module read from the joint encoder.
#[derive(Debug, Clone)]
pub struct EncoderOutput {
    /// Matching features of the left and right image, [B, matching_channels, H/f, W/f].
    pub fmap1: Tensor<4>,
    pub fmap2: Tensor<4>,
    /// Initial GRU states tanh(head 0), one per GRU level, finest (1/f) first.
    pub hidden: Vec<Tensor<4>>,
    /// Gate context (cz, cr, cq) per GRU level, finest first, computed once per pair.
    pub context: Vec<[Tensor<4>; 3]>,
    /// The left image's shared maps F1, F2, … (index 0 = layer1), one per layer built.
    pub features: Vec<Tensor<4>>,
}

/// One head of the context encoder: RAFT's "08"/"16" heads are a residual block and a 3×3
/// conv, the "32" head the conv alone. No norm after the conv.
#[derive(Module, Debug)]
pub struct ContextHead {
    pub block: Option<ResidualBlock>,
    pub conv: Conv,
}

impl ContextHead {
    fn new(cin: usize, cout: usize, with_block: bool, norm: Norm, device: &Device) -> Self {
        Self {
            block: with_block.then(|| ResidualBlock::new(cin, cin, norm, 1, device)),
            conv: conv(cin, cout, 3, 1, true, device),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let x = match &self.block {
            Some(block) => block.forward(x),
            None => x,
        };
        self.conv.forward(x)
    }
}

/// The context encoder of one GRU level: the hidden-state head, the context head and the conv
/// that turns the context into the three gate terms.
#[derive(Module, Debug)]
pub struct ContextLevel {
    pub hidden: ContextHead,
    pub context: ContextHead,
    pub zqr: Conv,
}

impl ContextLevel {
    fn forward(&self, x: Tensor<4>) -> (Tensor<4>, [Tensor<4>; 3]) {
        let h = tanh(self.hidden.forward(x.clone()));
        let c = self.zqr.forward(relu(self.context.forward(x)));
        let n = h.dims()[1];
        (h, [0, 1, 2].map(|i| c.clone().narrow(1, i * n, n)))
    }
}

/// RAFT-Stereo's separate feature encoder (`fnet`, `encoder.shared_backbone` false): stem and
/// layers 1–3 of the encoder's widths in the matching norm, and a 1×1 conv to the
/// correlation's D channels, on both images.
#[derive(Module, Debug)]
pub struct FeatureEncoder {
    pub stem: ConvNormRelu,
    pub layer1: Vec<ResidualBlock>,
    pub layer2: Vec<ResidualBlock>,
    pub layer3: Vec<ResidualBlock>,
    pub head: Conv,
}

impl FeatureEncoder {
    fn new(cfg: &ModelConfig, device: &Device) -> Self {
        let e = &cfg.encoder;
        let (w, norm) = (e.widths, e.matching_norm);
        let stride = |k| cfg.layer_stride(k);
        Self {
            stem: ConvNormRelu::new(3, w[0], 7, stride(0), norm, device),
            layer1: layer(w[0], w[0], stride(1), norm, device),
            layer2: layer(w[0], w[1], stride(2), norm, device),
            layer3: layer(w[1], w[2], stride(3), norm, device),
            head: conv(w[2], e.matching_channels, 1, 1, true, device),
        }
        .map(&mut KaimingFanOut)
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let x = self.stem.forward(x);
        let x = [&self.layer1, &self.layer2, &self.layer3]
            .into_iter()
            .fold(x, |x, l| run(l, x));
        self.head.forward(x)
    }

    /// Its batch norms learn statistics from each training batch.
    pub fn learn_statistics(&mut self) {
        self.stem.norm.fixed_statistics = false;
        let blocks = [&mut self.layer1, &mut self.layer2, &mut self.layer3];
        for block in blocks.into_iter().flatten() {
            block.learn_statistics();
        }
    }
}

/// RAFT-Stereo's shared backbone ("MultiBasicEncoder" with the shared-backbone option), or
/// its context encoder beside a separate [`FeatureEncoder`].
#[derive(Module, Debug)]
pub struct JointEncoder {
    pub stem: ConvNormRelu,
    pub layer1: Vec<ResidualBlock>,
    pub layer2: Vec<ResidualBlock>,
    pub layer3: Vec<ResidualBlock>,
    /// Left-only deeper layers, built when a GRU level or an FFA tap needs them.
    pub layer4: Option<Vec<ResidualBlock>>,
    pub layer5: Option<Vec<ResidualBlock>>,
    /// The matching-feature head; absent in the segmentation-only variant and beside a
    /// separate feature encoder.
    pub matching_block: Option<ResidualBlock>,
    pub matching_conv: Option<Conv>,
    /// The separate feature encoder (`encoder.shared_backbone` false, with stereo).
    pub feature: Option<FeatureEncoder>,
    /// One context encoder per GRU level, finest first (on layer3, layer4, layer5); none in
    /// the segmentation-only variant.
    pub context: Vec<ContextLevel>,
}

/// Two residual blocks, the first carrying the stride and the width change.
fn layer(
    cin: usize,
    cout: usize,
    stride: usize,
    norm: Norm,
    device: &Device,
) -> Vec<ResidualBlock> {
    vec![
        ResidualBlock::new(cin, cout, norm, stride, device),
        ResidualBlock::new(cout, cout, norm, 1, device),
    ]
}

fn run(layer: &[ResidualBlock], x: Tensor<4>) -> Tensor<4> {
    layer.iter().fold(x, |x, block| block.forward(x))
}

impl JointEncoder {
    pub fn new(cfg: &ModelConfig, device: &Device) -> Self {
        let e = &cfg.encoder;
        let (w, norm, ds) = (e.widths, e.norm, e.n_downsample);
        let stereo = cfg.task != Task::SegmentationOnly;
        let shared = e.shared_backbone;
        let levels = if stereo { cfg.update.gru_levels } else { 0 };
        let tapped = |k| cfg.task != Task::StereoOnly && cfg.ffa.taps.contains(&k);
        // validate() keeps the taps within 2 + gru_levels, so layer5 is needed only with 3 levels.
        let has_layer4 = levels >= 2 || tapped(4);
        let context = (0..levels)
            .map(|k| {
                let cin = if k == 0 { w[2] } else { w[3] };
                let head = || ContextHead::new(cin, cfg.update.hidden, k < 2, norm, device);
                // The zqr conv belongs to RAFT-Stereo's top module: PyTorch's default init.
                ContextLevel {
                    hidden: head().map(&mut KaimingFanOut),
                    context: head().map(&mut KaimingFanOut),
                    zqr: conv(cfg.update.hidden, 3 * cfg.update.hidden, 3, 1, true, device),
                }
            })
            .collect();
        Self {
            stem: ConvNormRelu::new(3, w[0], 7, 1 + usize::from(ds > 2), norm, device)
                .map(&mut KaimingFanOut),
            layer1: layer(w[0], w[0], 1, norm, device).map(&mut KaimingFanOut),
            layer2: layer(w[0], w[1], 1 + usize::from(ds > 1), norm, device)
                .map(&mut KaimingFanOut),
            layer3: layer(w[1], w[2], 2, norm, device).map(&mut KaimingFanOut),
            layer4: has_layer4.then(|| layer(w[2], w[3], 2, norm, device).map(&mut KaimingFanOut)),
            layer5: (levels >= 3)
                .then(|| layer(w[3], w[3], 2, norm, device).map(&mut KaimingFanOut)),
            matching_block: (stereo && shared).then(|| {
                ResidualBlock::new(w[2], w[2], e.matching_norm, 1, device).map(&mut KaimingFanOut)
            }),
            matching_conv: (stereo && shared).then(|| {
                conv(w[2], e.matching_channels, 3, 1, true, device).map(&mut KaimingFanOut)
            }),
            feature: (stereo && !shared).then(|| FeatureEncoder::new(cfg, device)),
            context,
        }
    }

    /// Runs stem…layer3 on `x` (one or two images per batch entry) and the left-only deeper
    /// layers on the first `b` entries; returns F1… of those entries and layer3 of all.
    fn backbone(&self, x: Tensor<4>, b: usize) -> (Vec<Tensor<4>>, Tensor<4>) {
        let f1 = run(&self.layer1, self.stem.forward(x));
        let f2 = run(&self.layer2, f1.clone());
        let f3 = run(&self.layer3, f2.clone());
        let mut features: Vec<Tensor<4>> = [f1, f2, f3.clone()]
            .into_iter()
            .map(|f| f.narrow(0, 0, b))
            .collect();
        for deeper in [&self.layer4, &self.layer5].into_iter().flatten() {
            let x = run(deeper, features[features.len() - 1].clone());
            features.push(x);
        }
        (features, f3)
    }

    /// The left image's shared maps F1, F2, … alone (the segmentation-only variant).
    pub fn left_features(&self, left: Tensor<4>) -> Vec<Tensor<4>> {
        let b = left.dims()[0];
        self.backbone(left, b).0
    }

    /// Encodes a rectified pair [B, 3, H, W] each, in [-1, 1], with H and W multiples of
    /// 2^(n_downsample + gru_levels − 1) (the model pads to 32, decision 6). Both images go
    /// through stem…layer3 (of the shared backbone, or of the separate feature encoder) as
    /// one 2B batch; everything after is per image, so batch entries never mix. Only built
    /// for tasks with stereo (the matching head or the feature encoder exists).
    pub fn forward(&self, left: Tensor<4>, right: Tensor<4>) -> EncoderOutput {
        let b = left.dims()[0];
        let pair = Tensor::cat(vec![left.clone(), right], 0);
        let (features, matching) = match (&self.feature, &self.matching_block, &self.matching_conv)
        {
            (Some(feature), _, _) => (self.backbone(left, b).0, feature.forward(pair)),
            (None, Some(block), Some(conv)) => {
                let (features, f3) = self.backbone(pair, b);
                (features, conv.forward(block.forward(f3)))
            }
            _ => unreachable!("StereoBranch builds its encoder with matching features"),
        };
        // Level k's heads read F(3 + k).
        let (hidden, context) = self
            .context
            .iter()
            .zip(&features[2..])
            .map(|(c, f)| c.forward(f.clone()))
            .unzip();
        EncoderOutput {
            fmap1: matching.clone().narrow(0, 0, b),
            fmap2: matching.narrow(0, b, b),
            hidden,
            context,
            features,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Preset;
    use burn::tensor::Distribution;

    fn std(w: Tensor<4>) -> f64 {
        let v = w.into_data().try_to_vec_as::<f32>().unwrap();
        let n = v.len() as f64;
        let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
        (v.iter()
            .map(|&x| (f64::from(x) - mean).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    }

    #[test]
    fn encoder_convs_start_kaiming_normal_fan_out_and_train() {
        let device = Device::flex().autodiff();
        device.seed(4);
        let encoder = JointEncoder::new(&Preset::Edge.config(19), &device);
        // 3×3 64→64 (fan_out 576) and the 7×7 stem 3→32 (fan_out 1568).
        for (w, fan_out) in [
            (encoder.layer3[1].conv1.weight.val(), 64 * 9),
            (encoder.stem.conv.weight.val(), 32 * 49),
        ] {
            let want = (2.0 / fan_out as f64).sqrt();
            let got = std(w);
            assert!((got / want - 1.0).abs() < 0.05, "std {got} vs {want}");
        }
        // RAFT-Stereo's zqr convs are not the encoder's: PyTorch's default, std 1/√(3·fan_in).
        let zqr = encoder.context[0].zqr.weight.val();
        let want = 1.0 / (3.0 * 64.0 * 9.0f64).sqrt();
        assert!((std(zqr) / want - 1.0).abs() < 0.05);
        // The re-drawn weights are still trainable parameters.
        let x = Tensor::<4>::random([1, 3, 64, 64], Distribution::Uniform(-1.0, 1.0), &device);
        let out = encoder.forward(x.clone(), x);
        let grads = out.fmap1.sum().backward();
        assert!(encoder.layer1[0].conv1.weight.grad(&grads).is_some());
    }

    #[test]
    fn tiny_shapes_at_64x128_for_two_images() {
        let device = Device::flex();
        device.seed(11);
        let cfg = Preset::Tiny.config(5);
        let encoder = JointEncoder::new(&cfg, &device);
        let image =
            || Tensor::<4>::random([2, 3, 64, 128], Distribution::Uniform(-1.0, 1.0), &device);
        let out = encoder.forward(image(), image());
        assert_eq!(out.fmap1.dims(), [2, 16, 16, 32]);
        assert_eq!(out.fmap2.dims(), [2, 16, 16, 32]);
        let sizes = [[16, 32], [8, 16], [4, 8]];
        assert_eq!(
            out.hidden.iter().map(|h| h.dims()).collect::<Vec<_>>(),
            sizes.map(|[h, w]| [2, 16, h, w])
        );
        for (c, [h, w]) in out.context.iter().zip(sizes) {
            assert!(c.iter().all(|t| t.dims() == [2, 16, h, w]));
        }
        let f: Vec<_> = out.features.iter().map(|f| f.dims()).collect();
        assert_eq!(
            f,
            [
                [2, 8, 64, 128],
                [2, 12, 32, 64],
                [2, 16, 16, 32],
                [2, 16, 8, 16],
                [2, 16, 4, 8]
            ]
        );
        let max = out.hidden[0].clone().abs().max().into_scalar::<f32>();
        // Kaiming-initialised heads saturate some states: exactly ±1 in f32 is still bounded.
        assert!(
            max > 0.0 && max <= 1.0,
            "hidden states are tanh-bounded, got {max}"
        );
    }

    #[test]
    fn deeper_layers_exist_only_when_a_level_or_a_tap_needs_them() {
        let device = Device::flex();
        let mut cfg = Preset::Tiny.config(5);
        cfg.update.gru_levels = 1;
        cfg.ffa.taps = [1, 2, 3];
        let e = JointEncoder::new(&cfg, &device);
        assert!(e.layer4.is_none() && e.layer5.is_none() && e.context.len() == 1);
        cfg.ffa.taps = [1, 3, 4];
        let e = JointEncoder::new(&cfg, &device);
        assert!(e.layer4.is_some() && e.layer5.is_none());
        assert!(e.context[0].hidden.block.is_some());
        let e = JointEncoder::new(&Preset::Paper.config(19), &device);
        assert!(e.layer5.is_some() && e.context[2].hidden.block.is_none());
    }
}
