//! Building blocks shared by the network's parts: convolutions with PyTorch's padding rule,
//! normalisation layers with fixed BN statistics, RAFT-Stereo's residual block and ResNet's
//! basic and bottleneck blocks.

use crate::config::{BlockKind, Norm};
use burn::module::{Module, ModuleMapper, Param};
use burn::nn::conv::Conv2dConfig;
use burn::nn::{BatchNorm, BatchNormConfig, InstanceNorm, InstanceNormConfig, PaddingConfig2d};
use burn::tensor::activation::relu;
use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Distribution, FloatDType, Tensor};
use serde::{Deserialize, Serialize};
use std::cell::Cell;
use std::fmt;
use std::str::FromStr;

thread_local! {
    /// Multiply-accumulates run on this thread while counting is on.
    static MACS: Cell<Option<u64>> = const { Cell::new(None) };
}

/// Runs `f` and returns its result with the MACs it performed (architecture §9's unit: conv
/// weights × output pixels and the correlation's dot products; norms, activations, pooling
/// and sampling excluded).
pub fn count_macs<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let outer = MACS.replace(Some(0));
    let r = f();
    let n = MACS.replace(outer).unwrap_or(0);
    (r, n)
}

/// Adds MACs while counting is on (a no-op otherwise).
pub fn add_macs(n: u64) {
    MACS.with(|m| m.set(m.get().map(|c| c + n)));
}

/// A 2-D convolution with PyTorch's padding rule (k/2) whose forward counts its MACs.
/// Parameter names are those of Burn's `Conv2d` (`weight` [out, in, k, k], `bias`).
#[derive(Module, Debug)]
pub struct Conv {
    pub weight: Param<Tensor<4>>,
    pub bias: Option<Param<Tensor<1>>>,
    pub stride: usize,
}

/// `x` in the float type of `other` (a no-op where they agree): where a mixed-precision pass
/// (`train::precision`) hands maps between its f32 parts and its compute-type parts.
pub fn like<const D: usize, const E: usize>(x: Tensor<D>, other: &Tensor<E>) -> Tensor<D> {
    x.cast(FloatDType::from(other.dtype()))
}

impl Conv {
    /// The input is cast to the weights' type first (see [`like`]).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let [cout, cin, kh, kw] = self.weight.dims();
        let weight = self.weight.val();
        let y = conv2d(
            like(x, &weight),
            weight,
            self.bias.as_ref().map(|b| b.val()),
            ConvOptions::new([self.stride; 2], [kh / 2, kw / 2], [1, 1], 1),
        );
        let [b, _, h, w] = y.dims();
        add_macs((b * cout * cin * kh * kw * h * w) as u64);
        y
    }
}

/// A k×k convolution with padding k/2 and the given stride (PyTorch's default initialisation).
pub fn conv(cin: usize, cout: usize, k: usize, stride: usize, bias: bool, device: &Device) -> Conv {
    let p = k / 2;
    let c = Conv2dConfig::new([cin, cout], [k, k])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
        .with_bias(bias)
        .init(device);
    Conv {
        weight: c.weight,
        bias: c.bias,
        stride,
    }
}

/// RAFT-Stereo's encoder initialisation (architecture §1.1), applied to a built module: every
/// conv weight Kaiming-normal with fan_out and the ReLU gain, std = √(2 / (out·k·k)); biases
/// and norm layers keep theirs (norms start at γ 1, β 0). With PyTorch's default instead, each
/// conv of the frozen-BN encoder shrinks its activations: the matching features came out ~20×
/// too small (mean |f| 0.08 against 1.7), the correlation (|c| ≈ 0.09) drowned in the motion
/// encoder's biases, and `edge` learned a monocular prior instead of matching (it ignored the
/// right image; with this init it learns a pure-matching task in 300–400 steps, as the
/// authors' RAFT-Stereo does).
pub struct KaimingFanOut;

impl ModuleMapper for KaimingFanOut {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        // Conv weights are the only 4-D parameters of the encoders.
        if D != 4 {
            return param;
        }
        param.map(|w| {
            let dims = w.dims();
            let fan_out = dims[0] * dims[2] * dims[3];
            let std = (2.0 / fan_out as f64).sqrt();
            let fresh = Tensor::random(dims, Distribution::Normal(0.0, std), &w.device());
            // The fresh tensor must stay tracked where the old one was (autodiff devices).
            match w.is_require_grad() {
                true => fresh.require_grad(),
                false => fresh,
            }
        })
    }
}

/// Which batch norms learn their statistics from each training batch; the others use their
/// stored ones (decision 11: RAFT-Stereo's frozen BN, so small batches cannot destabilise it).
/// Either way inference uses the stored statistics, which is what the int8 exporter folds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BatchStatistics {
    /// Every batch norm frozen at its stored statistics (decision 11 as written).
    Fixed,
    /// Default: the matching head's batch norms (edge and tiny, decision 7) learn statistics,
    /// as RAFT-Stereo's instance norm there normalises per image; the rest stay frozen. Frozen,
    /// they are identities at init and Adam shrinks the small conv weights behind them within
    /// 40–80 steps: the matching features collapse (mean |f| 1.7 → 0.1, correlation 20 → 0.08)
    /// before they can carry disparity, and the network settles on a monocular prior. With
    /// them learning, edge learns disparities 1–23 px on pure-matching pairs (EPE 0.9 px after
    /// 320 steps, where frozen it stays at 7.3).
    Matching,
}

impl BatchStatistics {
    pub const NAMES: &'static str = "fixed or matching";
}

impl fmt::Display for BatchStatistics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            BatchStatistics::Fixed => "fixed",
            BatchStatistics::Matching => "matching",
        })
    }
}

impl FromStr for BatchStatistics {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "fixed" => Ok(BatchStatistics::Fixed),
            "matching" => Ok(BatchStatistics::Matching),
            _ => Err(format!("`{s}`: expected {}", Self::NAMES)),
        }
    }
}

/// A normalisation layer. Batch norm uses its stored statistics whenever `fixed_statistics`
/// is set (see [`BatchStatistics`]); γ and β train either way.
#[derive(Module, Debug)]
pub struct NormLayer {
    pub batch: Option<BatchNorm>,
    pub instance: Option<InstanceNorm>,
    pub fixed_statistics: bool,
}

impl NormLayer {
    pub fn new(norm: Norm, channels: usize, device: &Device) -> Self {
        Self {
            batch: (norm == Norm::Batch).then(|| BatchNormConfig::new(channels).init(device)),
            instance: (norm == Norm::Instance).then(|| {
                InstanceNormConfig::new(channels)
                    .with_affine(false)
                    .init(device)
            }),
            fixed_statistics: true,
        }
    }

    /// Computes in f32 whatever the input's type (`train::precision`), and returns that type.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let dtype = x.dtype();
        let x = x.cast(FloatDType::F32);
        let y = match (&self.batch, &self.instance) {
            (Some(bn), _) if self.fixed_statistics => burn::tensor::module::batch_norm(
                x,
                bn.gamma.val(),
                bn.beta.val(),
                bn.running_mean.value(),
                bn.running_var.value(),
                bn.epsilon,
            ),
            (Some(bn), _) => bn.forward(x),
            (None, Some(inorm)) => inorm.forward(x),
            (None, None) => x,
        };
        y.cast(FloatDType::from(dtype))
    }
}

/// conv → norm → ReLU.
#[derive(Module, Debug)]
pub struct ConvNormRelu {
    pub conv: Conv,
    pub norm: NormLayer,
}

impl ConvNormRelu {
    pub fn new(
        cin: usize,
        cout: usize,
        k: usize,
        stride: usize,
        norm: Norm,
        device: &Device,
    ) -> Self {
        Self {
            conv: conv(cin, cout, k, stride, true, device),
            norm: NormLayer::new(norm, cout, device),
        }
    }

    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        relu(self.norm.forward(self.conv.forward(x)))
    }
}

/// 1×1 projection shortcut with its norm, for blocks that change stride or width.
#[derive(Module, Debug)]
pub struct Shortcut {
    pub conv: Conv,
    pub norm: NormLayer,
}

impl Shortcut {
    fn needed(
        cin: usize,
        cout: usize,
        stride: usize,
        norm: Norm,
        bias: bool,
        device: &Device,
    ) -> Option<Self> {
        (stride != 1 || cin != cout).then(|| Self {
            conv: conv(cin, cout, 1, stride, bias, device),
            norm: NormLayer::new(norm, cout, device),
        })
    }

    fn forward(this: &Option<Self>, x: Tensor<4>) -> Tensor<4> {
        match this {
            Some(s) => s.norm.forward(s.conv.forward(x)),
            None => x,
        }
    }
}

/// RAFT-Stereo's residual block (architecture §1.1): two 3×3 convs with bias, norm and ReLU
/// after each, ReLU after the sum.
#[derive(Module, Debug)]
pub struct ResidualBlock {
    pub conv1: Conv,
    pub norm1: NormLayer,
    pub conv2: Conv,
    pub norm2: NormLayer,
    pub downsample: Option<Shortcut>,
}

impl ResidualBlock {
    pub fn new(cin: usize, cout: usize, norm: Norm, stride: usize, device: &Device) -> Self {
        Self {
            conv1: conv(cin, cout, 3, stride, true, device),
            norm1: NormLayer::new(norm, cout, device),
            conv2: conv(cout, cout, 3, 1, true, device),
            norm2: NormLayer::new(norm, cout, device),
            downsample: Shortcut::needed(cin, cout, stride, norm, true, device),
        }
    }

    /// The block's batch norms learn statistics from each training batch.
    pub fn learn_statistics(&mut self) {
        let shortcut = self.downsample.as_mut().map(|d| &mut d.norm);
        for n in [&mut self.norm1, &mut self.norm2]
            .into_iter()
            .chain(shortcut)
        {
            n.fixed_statistics = false;
        }
    }

    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let y = relu(self.norm1.forward(self.conv1.forward(x.clone())));
        let y = relu(self.norm2.forward(self.conv2.forward(y)));
        relu(Shortcut::forward(&self.downsample, x) + y)
    }
}

/// A ResNet block (torchvision v1.5: the stride sits on the 3×3 conv), convs without bias,
/// BN after each conv, ReLU after the sum. Basic: 3×3, 3×3. Bottleneck: 1×1, 3×3, 1×1 ×4.
#[derive(Module, Debug)]
pub struct ResNetBlock {
    pub convs: Vec<Conv>,
    pub norms: Vec<NormLayer>,
    pub downsample: Option<Shortcut>,
}

impl ResNetBlock {
    /// Output channels of a block of inner width `width`.
    pub fn out_channels(kind: BlockKind, width: usize) -> usize {
        match kind {
            BlockKind::Basic => width,
            BlockKind::Bottleneck => 4 * width,
        }
    }

    pub fn new(kind: BlockKind, cin: usize, width: usize, stride: usize, device: &Device) -> Self {
        let cout = Self::out_channels(kind, width);
        // (in, out, kernel, stride) of each conv
        let shapes: Vec<(usize, usize, usize, usize)> = match kind {
            BlockKind::Basic => vec![(cin, width, 3, stride), (width, width, 3, 1)],
            BlockKind::Bottleneck => vec![
                (cin, width, 1, 1),
                (width, width, 3, stride),
                (width, cout, 1, 1),
            ],
        };
        Self {
            convs: shapes
                .iter()
                .map(|&(i, o, k, s)| conv(i, o, k, s, false, device))
                .collect(),
            norms: shapes
                .iter()
                .map(|&(_, o, _, _)| NormLayer::new(Norm::Batch, o, device))
                .collect(),
            downsample: Shortcut::needed(cin, cout, stride, Norm::Batch, false, device),
        }
    }

    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let last = self.convs.len() - 1;
        let mut y = x.clone();
        for (i, (c, n)) in self.convs.iter().zip(&self.norms).enumerate() {
            y = n.forward(c.forward(y));
            if i < last {
                y = relu(y);
            }
        }
        relu(Shortcut::forward(&self.downsample, x) + y)
    }
}

/// A ResNet stage: `blocks` blocks, the first carrying the stride and the width change.
pub fn resnet_stage(
    kind: BlockKind,
    cin: usize,
    width: usize,
    blocks: usize,
    stride: usize,
    device: &Device,
) -> Vec<ResNetBlock> {
    let cout = ResNetBlock::out_channels(kind, width);
    (0..blocks.max(1))
        .map(|i| {
            if i == 0 {
                ResNetBlock::new(kind, cin, width, stride, device)
            } else {
                ResNetBlock::new(kind, cout, width, 1, device)
            }
        })
        .collect()
}
