//! The network's geometry (architecture §9, decisions 1–8): every value the forward pass needs
//! to know that the weights' shapes do not say. The trainer's presets are built from these
//! types and stored, as JSON, inside every exported weight file; their serde `Deserialize`
//! derives are the one schema of that JSON, read by the trainer (serde_json) and by the core
//! (serde-json-core, `file::metadata`). Structs refuse unknown fields: a key the core does not
//! know could change what the network computes. `Serialize` comes with the `serde` feature
//! (the trainer's), so the ECU build carries no serializer it never calls.

use core::fmt;

/// Input sides are replicate-padded to a multiple of this (decision 6): the decoder's five
/// ×2 levels must meet their skips exactly.
pub const PAD_MULTIPLE: usize = 32;

/// Upper bounds the core accepts, so that no file can make a loop or a size run away.
pub const MAX_CHANNELS: usize = 4096;
pub const MAX_ITERS: usize = 256;
pub const MAX_RADIUS: usize = 16;
pub const MAX_CORR_LEVELS: usize = 8;
pub const MAX_BLOCKS: usize = 64;
/// Labels are written as u8 and scored with a fixed confusion matrix.
pub const MAX_CLASSES: usize = crate::metrics::MAX_CLASSES;

/// Normalisation after a convolution inside a residual block.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[serde(rename_all = "lowercase")]
pub enum Norm {
    /// BatchNorm with fixed statistics during training (decision 11), foldable for int8.
    Batch,
    /// InstanceNorm without affine parameters (RAFT-Stereo's matching features).
    Instance,
    None,
}

/// How the correlation lookup is computed (decision 8); both give the same result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[serde(rename_all = "lowercase")]
pub enum CorrImpl {
    /// Precomputed all-pairs volume and pyramid: O(h·w·w) memory.
    Reg,
    /// On-the-fly dot products against pooled right features: O(h·w·D) memory.
    Alt,
}

/// How the FFA module joins the semantic features with the disparity encoder's (decision 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[serde(rename_all = "lowercase")]
pub enum Fusion {
    /// Element-wise addition (the paper's ⊕).
    Add,
    /// Concatenation followed by a 1×1 convolution (the paper's fusion ablation).
    Concat,
}

/// Which branches of S3M-Net are built: the joint network or the paper's single-task
/// baselines, all from the same code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[serde(rename_all = "lowercase")]
pub enum Task {
    Joint,
    /// The RAFT-Stereo branch alone (no FFA, no decoder).
    StereoOnly,
    /// The semantic branch on RGB alone: shared encoder + decoder, no disparity encoder.
    SegmentationOnly,
}

impl Task {
    pub const ALL: [Task; 3] = [Task::Joint, Task::StereoOnly, Task::SegmentationOnly];

    /// The name used on command lines, in reports and in the stored config.
    pub const fn name(self) -> &'static str {
        match self {
            Task::Joint => "joint",
            Task::StereoOnly => "stereo-only",
            Task::SegmentationOnly => "segmentation-only",
        }
    }

    pub const fn has_stereo(self) -> bool {
        !matches!(self, Task::SegmentationOnly)
    }

    pub const fn has_semantics(self) -> bool {
        !matches!(self, Task::StereoOnly)
    }
}

impl fmt::Display for Task {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl core::str::FromStr for Task {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Task::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or(UnknownName("joint, stereo-only or segmentation-only"))
    }
}

/// A name that is none of the listed ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownName(pub &'static str);

impl fmt::Display for UnknownName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown name (expected {})", self.0)
    }
}

impl core::error::Error for UnknownName {}

/// Residual block kind of the disparity encoder E^D (ResNet basic or bottleneck).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[serde(rename_all = "lowercase")]
pub enum BlockKind {
    Basic,
    Bottleneck,
}

impl BlockKind {
    /// Output channels of a block of inner width `width`.
    pub const fn out_channels(self, width: usize) -> usize {
        match self {
            BlockKind::Basic => width,
            BlockKind::Bottleneck => 4 * width,
        }
    }
}

/// The joint (shared) encoder of both images (architecture §1).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[serde(deny_unknown_fields)]
pub struct EncoderConfig {
    /// Channels of stem/layer1, layer2, layer3 and of the left-only layers 4–5.
    pub widths: [usize; 4],
    /// log2 of the disparity field's downsampling (2: 1/4 as the paper, 3: 1/8 for `edge`).
    pub n_downsample: usize,
    /// Norm of the shared encoder and context heads.
    pub norm: Norm,
    /// Norm of the matching-feature head's residual block (decision 7), or of the whole
    /// separate feature encoder (`shared_backbone` false).
    pub matching_norm: Norm,
    /// Output channels of the matching-feature head (the correlation's D).
    pub matching_channels: usize,
    /// One backbone for matching and context (default: the paper's S3M-Net and RAFT-Stereo's
    /// real-time model), or, when false, RAFT-Stereo's separate feature encoder (`fnet`: stem
    /// and layers 1–3 of `widths` in `matching_norm`, a 1×1 conv to `matching_channels`) on
    /// both images, with this encoder on the left image only (context and semantic maps).
    /// Written only when false, so files of the shared geometry stay as they were.
    #[serde(default = "shared_backbone")]
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "is_shared"))]
    pub shared_backbone: bool,
}

const fn shared_backbone() -> bool {
    true
}

#[cfg(feature = "serde")]
#[allow(clippy::trivially_copy_pass_by_ref)] // serde's skip_serializing_if passes a reference
const fn is_shared(shared: &bool) -> bool {
    *shared
}

/// The correlation pyramid and its lookup (architecture §2).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[serde(deny_unknown_fields)]
pub struct CorrConfig {
    pub levels: usize,
    pub radius: usize,
    pub implementation: CorrImpl,
}

impl CorrConfig {
    /// Channels of the lookup's output: 2r + 1 samples per level.
    pub const fn channels(&self) -> usize {
        self.levels * (2 * self.radius + 1)
    }
}

/// The multi-level GRU update operator (architecture §3).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[serde(deny_unknown_fields)]
pub struct UpdateConfig {
    /// Number of GRU levels (1–3); level k runs at 1/2^(n_downsample+k).
    pub gru_levels: usize,
    /// Hidden channels of every GRU level.
    pub hidden: usize,
    /// Motion encoder widths: correlation 1×1, correlation 3×3, flow 7×7, flow 3×3.
    pub motion: [usize; 4],
    /// Hidden channels of the flow and mask heads.
    pub head_hidden: usize,
    /// RAFT-Stereo's slow-fast schedule (coarse levels updated more often).
    pub slow_fast: bool,
    pub train_iters: usize,
    pub test_iters: usize,
}

impl UpdateConfig {
    /// Channels of the motion features the finest GRU reads: the width of the concatenated
    /// correlation and flow branches (RAFT-Stereo: 64 + 64 = 126 fused + the raw flow).
    pub const fn motion_channels(&self) -> usize {
        self.motion[1] + self.motion[3]
    }
}

/// The disparity encoder E^D of the FFA module (decision 3).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[serde(deny_unknown_fields)]
pub struct DisparityEncoderConfig {
    pub block: BlockKind,
    /// Blocks per stage (ResNet-18: `[2,2,2,2]`, -152: `[3,8,36,3]`).
    pub blocks: [usize; 4],
    /// Stem channels (7×7 stride-2 conv on the 1-channel disparity).
    pub stem: usize,
    /// Inner widths of the four stages (the output is ×4 for bottlenecks).
    pub widths: [usize; 4],
}

/// The FFA module: remap R, semantic encoding E and fusion (decision 2).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[serde(deny_unknown_fields)]
pub struct FfaConfig {
    pub disparity_encoder: DisparityEncoderConfig,
    /// Shared-encoder map (1 = layer1 … 5 = layer5) remapped into fused levels 1–3; each
    /// must sit at its level's resolution or twice it (then the remap conv has stride 2).
    pub taps: [usize; 3],
    pub fusion: Fusion,
    /// Stop the semantic loss's gradients at D_n (default false: they flow into the stereo
    /// branch, as in the paper's joint training). Training only; inference ignores it.
    pub detach_disparity: bool,
}

/// The whole network's geometry.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub task: Task,
    pub encoder: EncoderConfig,
    pub corr: CorrConfig,
    pub update: UpdateConfig,
    pub ffa: FfaConfig,
    /// Output classes of the decoder (15 vKITTI2, 19 KITTI/Cityscapes).
    pub classes: usize,
    /// Maximum disparity (px): E^D's input is D_n / max_disparity; the loss ignores GT beyond it.
    pub max_disparity: f32,
}

/// A geometry the network cannot be built with; the message says what to change.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigError {
    /// `field` holds `value`, outside `min..=max`.
    OutOfRange {
        field: &'static str,
        value: usize,
        min: usize,
        max: usize,
    },
    /// The slow-fast schedule refreshes coarse levels; it needs at least two.
    SlowFastNeedsTwoLevels,
    /// `max_disparity` is not a positive finite number.
    MaxDisparity,
    /// `ffa.taps[level]` names a map the encoder does not build.
    TapMissing {
        level: usize,
        tap: usize,
        deepest: usize,
    },
    /// `ffa.taps[level]` sits at 1/`have`; the fused level needs 1/`want` or 1/(`want`/2).
    TapResolution {
        level: usize,
        tap: usize,
        have: usize,
        want: usize,
    },
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ConfigError::OutOfRange {
                field,
                value,
                min,
                max,
            } => write!(f, "{field} is {value}; use {min}..={max}"),
            ConfigError::SlowFastNeedsTwoLevels => {
                f.write_str("update.slow_fast needs at least 2 GRU levels (update.gru_levels)")
            }
            ConfigError::MaxDisparity => f.write_str("max_disparity must be positive and finite"),
            ConfigError::TapMissing {
                level,
                tap,
                deepest,
            } => write!(
                f,
                "ffa.taps[{level}] = {tap}: the shared encoder has maps 1..={deepest} with these GRU levels"
            ),
            ConfigError::TapResolution {
                level,
                tap,
                have,
                want,
            } => write!(
                f,
                "ffa.taps[{level}] = {tap} is at 1/{have}; fused level {} is at 1/{want} (use a map at 1/{want} or 1/{})",
                level + 1,
                want / 2
            ),
        }
    }
}

impl Config {
    /// Downsampling f of the disparity field (1/f of the padded input).
    pub const fn factor(&self) -> usize {
        1 << self.encoder.n_downsample
    }

    /// Resolution divisor of shared-encoder map `k` (1 = layer1 … 5 = layer5), RAFT-Stereo's
    /// stride rule: the stem strides iff n_downsample > 2, layer2 iff > 1, layer3 iff > 0.
    pub const fn feature_scale(&self, k: usize) -> usize {
        let ds = self.encoder.n_downsample;
        let (s0, s2, s3) = ((ds > 2) as usize, (ds > 1) as usize, (ds > 0) as usize);
        match k {
            1 => 1 << s0,
            2 => 1 << (s0 + s2),
            _ => 1 << (s0 + s2 + s3 + k.saturating_sub(3)),
        }
    }

    /// Channels of shared-encoder map `k`.
    pub const fn feature_channels(&self, k: usize) -> usize {
        let w = self.encoder.widths;
        match k {
            1 => w[0],
            2 => w[1],
            3 => w[2],
            _ => w[3],
        }
    }

    /// Stride of layer `k`'s first block (stem = 0), from the same rule.
    pub const fn layer_stride(&self, k: usize) -> usize {
        let ds = self.encoder.n_downsample;
        match k {
            0 => 1 + (ds > 2) as usize,
            1 => 1,
            2 => 1 + (ds > 1) as usize,
            _ => 2,
        }
    }

    /// GRU levels of the built variant (none for segmentation only).
    pub const fn stereo_levels(&self) -> usize {
        if self.task.has_stereo() {
            self.update.gru_levels
        } else {
            0
        }
    }

    /// Whether the FFA module reads shared map `k`.
    pub const fn tapped(&self, k: usize) -> bool {
        let t = self.ffa.taps;
        self.task.has_semantics() && (t[0] == k || t[1] == k || t[2] == k)
    }

    /// Whether the encoder builds layer4 / layer5 (when a GRU level or an FFA tap needs it).
    pub const fn has_layer(&self, k: usize) -> bool {
        match k {
            4 => self.stereo_levels() >= 2 || self.tapped(4),
            5 => self.stereo_levels() >= 3,
            _ => k >= 1 && k <= 3,
        }
    }

    /// Channels of the five fused levels (1/2 … 1/32): the disparity encoder's stage outputs,
    /// which the decoder's filters follow.
    pub const fn level_channels(&self) -> [usize; 5] {
        let e = &self.ffa.disparity_encoder;
        [
            e.stem,
            e.block.out_channels(e.widths[0]),
            e.block.out_channels(e.widths[1]),
            e.block.out_channels(e.widths[2]),
            e.block.out_channels(e.widths[3]),
        ]
    }

    /// Checks everything a forward pass relies on.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let range = |field, value: usize, min, max| {
            if (min..=max).contains(&value) {
                Ok(())
            } else {
                Err(ConfigError::OutOfRange {
                    field,
                    value,
                    min,
                    max,
                })
            }
        };
        let (e, u, c, d) = (
            &self.encoder,
            &self.update,
            &self.corr,
            &self.ffa.disparity_encoder,
        );
        range("encoder.n_downsample", e.n_downsample, 2, 3)?;
        range("update.gru_levels", u.gru_levels, 1, 3)?;
        if u.slow_fast && u.gru_levels < 2 {
            return Err(ConfigError::SlowFastNeedsTwoLevels);
        }
        range("corr.levels", c.levels, 1, MAX_CORR_LEVELS)?;
        range("corr.radius", c.radius, 1, MAX_RADIUS)?;
        range("update.train_iters", u.train_iters, 1, MAX_ITERS)?;
        range("update.test_iters", u.test_iters, 1, MAX_ITERS)?;
        for w in e.widths {
            range("encoder.widths", w, 1, MAX_CHANNELS)?;
        }
        for m in u.motion {
            range("update.motion", m, 1, MAX_CHANNELS)?;
        }
        range(
            "encoder.matching_channels",
            e.matching_channels,
            1,
            MAX_CHANNELS,
        )?;
        range("update.hidden", u.hidden, 1, MAX_CHANNELS)?;
        range("update.head_hidden", u.head_hidden, 1, MAX_CHANNELS)?;
        range("ffa.disparity_encoder.stem", d.stem, 1, MAX_CHANNELS)?;
        for w in d.widths {
            range("ffa.disparity_encoder.widths", w, 1, MAX_CHANNELS / 4)?;
        }
        for b in d.blocks {
            range("ffa.disparity_encoder.blocks", b, 1, MAX_BLOCKS)?;
        }
        range("classes", self.classes, 1, MAX_CLASSES)?;
        if !(self.max_disparity.is_finite() && self.max_disparity > 0.0) {
            return Err(ConfigError::MaxDisparity);
        }
        if self.task.has_semantics() {
            let deepest = if 2 + u.gru_levels < 5 {
                2 + u.gru_levels
            } else {
                5
            };
            for (level, &tap) in self.ffa.taps.iter().enumerate() {
                if tap == 0 || tap > deepest {
                    return Err(ConfigError::TapMissing {
                        level,
                        tap,
                        deepest,
                    });
                }
                let want = 2 << level;
                let have = self.feature_scale(tap);
                if have != want && have * 2 != want {
                    return Err(ConfigError::TapResolution {
                        level,
                        tap,
                        have,
                        want,
                    });
                }
            }
        }
        Ok(())
    }
}
