//! The network's configuration as typed presets (`paper`, `edge`, `tiny`, architecture §9,
//! decisions 1–8). Every knob the paper leaves open is a field with a documented default; the
//! whole value is serialised into checkpoints and exported weight files.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Input sides are replicate-padded to a multiple of this (decision 6): the decoder's five
/// ×2 levels must meet their skips exactly.
pub const PAD_MULTIPLE: usize = 32;

/// Normalisation after a convolution inside a residual block.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Norm {
    /// BatchNorm with fixed statistics during training (decision 11), foldable for int8.
    Batch,
    /// InstanceNorm without affine parameters (RAFT-Stereo's matching features).
    Instance,
    None,
}

/// How the correlation lookup is computed (decision 8); both give the same result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CorrImpl {
    /// Precomputed all-pairs volume and pyramid: O(h·w·w) memory.
    Reg,
    /// On-the-fly dot products against pooled right features: O(h·w·D) memory.
    Alt,
}

/// How the FFA module joins the semantic features with the disparity encoder's (decision 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Fusion {
    /// Element-wise addition (the paper's ⊕).
    Add,
    /// Concatenation followed by a 1×1 convolution (the paper's fusion ablation).
    Concat,
}

/// Which branches of S3M-Net are built: the joint network or the paper's single-task
/// baselines, all from the same code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    Joint,
    /// The RAFT-Stereo branch alone (no FFA, no decoder).
    StereoOnly,
    /// The semantic branch on RGB alone: shared encoder + decoder, no disparity encoder.
    SegmentationOnly,
}

impl FromStr for Task {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "joint" => Ok(Task::Joint),
            "stereo-only" => Ok(Task::StereoOnly),
            "segmentation-only" => Ok(Task::SegmentationOnly),
            _ => Err(format!(
                "unknown task `{s}` (joint, stereo-only or segmentation-only)"
            )),
        }
    }
}

/// Residual block kind of the disparity encoder E^D (ResNet basic or bottleneck).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BlockKind {
    Basic,
    Bottleneck,
}

/// The joint (shared) encoder of both images (architecture §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EncoderConfig {
    /// Channels of stem/layer1, layer2, layer3 and of the left-only layers 4–5.
    pub widths: [usize; 4],
    /// log2 of the disparity field's downsampling (2: 1/4 as the paper, 3: 1/8 for `edge`).
    pub n_downsample: usize,
    /// Norm of the shared encoder and context heads.
    pub norm: Norm,
    /// Norm of the matching-feature head's residual block (decision 7).
    pub matching_norm: Norm,
    /// Output channels of the matching-feature head (the correlation's D).
    pub matching_channels: usize,
}

/// The correlation pyramid and its lookup (architecture §2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CorrConfig {
    pub levels: usize,
    pub radius: usize,
    pub implementation: CorrImpl,
}

/// The multi-level GRU update operator (architecture §3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    pub fn motion_channels(&self) -> usize {
        self.motion[1] + self.motion[3]
    }
}

/// The disparity encoder E^D of the FFA module (decision 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DisparityEncoderConfig {
    pub block: BlockKind,
    /// Blocks per stage (ResNet-18: [2,2,2,2], -152: [3,8,36,3]).
    pub blocks: [usize; 4],
    /// Stem channels (7×7 stride-2 conv on the 1-channel disparity).
    pub stem: usize,
    /// Inner widths of the four stages (the output is ×4 for bottlenecks).
    pub widths: [usize; 4],
}

/// The FFA module: remap R, semantic encoding E and fusion (decision 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FfaConfig {
    pub disparity_encoder: DisparityEncoderConfig,
    /// Shared-encoder map (1 = layer1 … 5 = layer5) remapped into fused levels 1–3; each
    /// must sit at its level's resolution or twice it (then the remap conv has stride 2).
    pub taps: [usize; 3],
    pub fusion: Fusion,
    /// Stop the semantic loss's gradients at D_n (default false: they flow into the stereo
    /// branch, as in the paper's joint training).
    pub detach_disparity: bool,
}

/// The whole network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    /// Preset this configuration started from, for people reading a weight file.
    pub preset: String,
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

/// The three presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    Paper,
    Edge,
    Tiny,
}

impl Preset {
    pub const ALL: [Preset; 3] = [Preset::Paper, Preset::Edge, Preset::Tiny];

    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Edge => "edge",
            Preset::Tiny => "tiny",
        }
    }

    /// The preset's configuration for `classes` output classes.
    pub fn config(self, classes: usize) -> ModelConfig {
        let preset = self.name().to_string();
        match self {
            // Decision 1: the authors' concrete choices where the paper is silent.
            Preset::Paper => ModelConfig {
                preset,
                task: Task::Joint,
                encoder: EncoderConfig {
                    widths: [64, 96, 128, 128],
                    n_downsample: 2,
                    norm: Norm::Batch,
                    matching_norm: Norm::Instance,
                    matching_channels: 256,
                },
                corr: CorrConfig {
                    levels: 4,
                    radius: 4,
                    implementation: CorrImpl::Reg,
                },
                update: UpdateConfig {
                    gru_levels: 3,
                    hidden: 128,
                    motion: [64, 64, 64, 64],
                    head_hidden: 256,
                    slow_fast: false,
                    train_iters: 16,
                    test_iters: 32,
                },
                ffa: FfaConfig {
                    disparity_encoder: DisparityEncoderConfig {
                        block: BlockKind::Bottleneck,
                        blocks: [3, 8, 36, 3],
                        stem: 64,
                        widths: [64, 128, 256, 512],
                    },
                    taps: [1, 3, 4],
                    fusion: Fusion::Add,
                    detach_disparity: false,
                },
                classes,
                max_disparity: 192.0,
            },
            // Architecture §9.2: RAFT-Stereo's real-time recipe plus narrow semantic parts.
            Preset::Edge => ModelConfig {
                preset,
                task: Task::Joint,
                encoder: EncoderConfig {
                    widths: [32, 48, 64, 64],
                    n_downsample: 3,
                    norm: Norm::Batch,
                    matching_norm: Norm::Batch,
                    matching_channels: 128,
                },
                corr: CorrConfig {
                    levels: 4,
                    radius: 4,
                    implementation: CorrImpl::Reg,
                },
                update: UpdateConfig {
                    gru_levels: 2,
                    hidden: 64,
                    motion: [32, 32, 32, 32],
                    head_hidden: 128,
                    slow_fast: true,
                    train_iters: 7,
                    test_iters: 7,
                },
                ffa: FfaConfig {
                    disparity_encoder: DisparityEncoderConfig {
                        block: BlockKind::Basic,
                        blocks: [2, 2, 2, 2],
                        stem: 32,
                        widths: [32, 64, 128, 256],
                    },
                    taps: [1, 2, 3],
                    fusion: Fusion::Add,
                    detach_disparity: false,
                },
                classes,
                max_disparity: 192.0,
            },
            // Architecture §9.3: the paper's topology at toy widths, for tests on 2 cores.
            Preset::Tiny => ModelConfig {
                preset,
                task: Task::Joint,
                encoder: EncoderConfig {
                    widths: [8, 12, 16, 16],
                    n_downsample: 2,
                    norm: Norm::Batch,
                    matching_norm: Norm::Batch,
                    matching_channels: 16,
                },
                corr: CorrConfig {
                    levels: 2,
                    radius: 2,
                    implementation: CorrImpl::Reg,
                },
                update: UpdateConfig {
                    gru_levels: 3,
                    hidden: 16,
                    motion: [8, 8, 8, 8],
                    head_hidden: 16,
                    slow_fast: false,
                    train_iters: 3,
                    test_iters: 3,
                },
                ffa: FfaConfig {
                    disparity_encoder: DisparityEncoderConfig {
                        block: BlockKind::Basic,
                        blocks: [1, 1, 1, 1],
                        stem: 8,
                        widths: [8, 16, 32, 64],
                    },
                    taps: [1, 3, 4],
                    fusion: Fusion::Add,
                    detach_disparity: false,
                },
                classes,
                max_disparity: 192.0,
            },
        }
    }
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Preset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| format!("unknown preset `{s}` (paper, edge or tiny)"))
    }
}

/// A configuration that cannot be built, with what to change.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid model config: {0}")]
pub struct ConfigError(pub String);

impl ModelConfig {
    /// Resolution divisor of shared-encoder map `k` (1 = layer1 … 5 = layer5), RAFT-Stereo's
    /// stride rule: the stem strides iff n_downsample > 2, layer2 iff > 1, layer3 iff > 0.
    pub fn feature_scale(&self, k: usize) -> usize {
        let ds = self.encoder.n_downsample;
        let base = 1 << usize::from(ds > 2);
        match k {
            1 => base,
            2 => base << usize::from(ds > 1),
            _ => (base << usize::from(ds > 1) << usize::from(ds > 0)) << (k.saturating_sub(3)),
        }
    }

    /// Channels of shared-encoder map `k`.
    pub fn feature_channels(&self, k: usize) -> usize {
        let w = self.encoder.widths;
        match k {
            1 => w[0],
            2 => w[1],
            3 => w[2],
            _ => w[3],
        }
    }

    /// Channels of the five fused levels (1/2 … 1/32): the disparity encoder's stage outputs,
    /// which the decoder's filters follow.
    pub fn level_channels(&self) -> [usize; 5] {
        let e = &self.ffa.disparity_encoder;
        let expansion = match e.block {
            BlockKind::Basic => 1,
            BlockKind::Bottleneck => 4,
        };
        [
            e.stem,
            e.widths[0] * expansion,
            e.widths[1] * expansion,
            e.widths[2] * expansion,
            e.widths[3] * expansion,
        ]
    }

    /// Checks everything a forward pass relies on; the message says what to change.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let err = |m: String| Err(ConfigError(m));
        let (e, u, c) = (&self.encoder, &self.update, &self.corr);
        if !(2..=3).contains(&e.n_downsample) {
            return err(format!(
                "encoder.n_downsample is {}; use 2 or 3",
                e.n_downsample
            ));
        }
        if !(1..=3).contains(&u.gru_levels) {
            return err(format!(
                "update.gru_levels is {}; use 1, 2 or 3",
                u.gru_levels
            ));
        }
        if u.slow_fast && u.gru_levels < 2 {
            return err("update.slow_fast needs at least 2 GRU levels".into());
        }
        if c.levels == 0 || c.radius == 0 {
            return err("corr.levels and corr.radius must be at least 1".into());
        }
        if u.train_iters == 0 || u.test_iters == 0 {
            return err("update.train_iters and update.test_iters must be at least 1".into());
        }
        if u.motion.contains(&0)
            || e.widths.contains(&0)
            || e.matching_channels == 0
            || u.hidden == 0
        {
            return err(
                "every width (encoder.widths, update.motion, matching_channels, hidden) must be positive"
                    .into(),
            );
        }
        if self.classes == 0 || self.classes > s3m_core::metrics::MAX_CLASSES {
            return err(format!(
                "classes is {}; use 1..={}",
                self.classes,
                s3m_core::metrics::MAX_CLASSES
            ));
        }
        if self.max_disparity.is_nan() || self.max_disparity <= 0.0 {
            return err(format!(
                "max_disparity is {}; it must be positive",
                self.max_disparity
            ));
        }
        if self.task != Task::StereoOnly {
            let deepest = 2 + u.gru_levels;
            for (level, &tap) in self.ffa.taps.iter().enumerate() {
                if tap == 0 || tap > deepest.min(5) {
                    return err(format!(
                        "ffa.taps[{level}] = {tap}: the shared encoder has maps 1..={} with {} GRU levels",
                        deepest.min(5),
                        u.gru_levels
                    ));
                }
                let want = 2 << level;
                let have = self.feature_scale(tap);
                if have != want && have * 2 != want {
                    return err(format!(
                        "ffa.taps[{level}] = {tap} is at 1/{have}; fused level {} is at 1/{want} (use a map at 1/{want} or 1/{})",
                        level + 1,
                        want / 2
                    ));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_round_trip_as_json() {
        for p in Preset::ALL {
            let c = p.config(15);
            c.validate().unwrap();
            let json = serde_json::to_string(&c).unwrap();
            assert_eq!(serde_json::from_str::<ModelConfig>(&json).unwrap(), c);
            assert_eq!(p.name().parse::<Preset>().unwrap(), p);
        }
        assert!("big".parse::<Preset>().is_err());
    }

    #[test]
    fn feature_scales_follow_the_stride_rule() {
        let paper = Preset::Paper.config(19);
        assert_eq!(
            (1..=5).map(|k| paper.feature_scale(k)).collect::<Vec<_>>(),
            [1, 2, 4, 8, 16]
        );
        let edge = Preset::Edge.config(19);
        assert_eq!(
            (1..=4).map(|k| edge.feature_scale(k)).collect::<Vec<_>>(),
            [2, 4, 8, 16]
        );
        assert_eq!(paper.level_channels(), [64, 256, 512, 1024, 2048]);
        assert_eq!(edge.level_channels(), [32, 32, 64, 128, 256]);
        assert_eq!(Preset::Tiny.config(5).level_channels(), [8, 8, 16, 32, 64]);
    }

    #[test]
    fn bad_configs_say_what_to_change() {
        let mut c = Preset::Edge.config(15);
        c.ffa.taps = [1, 4, 3];
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("ffa.taps[1] = 4"), "{e}");
        let mut c = Preset::Tiny.config(15);
        c.update.gru_levels = 4;
        assert!(c.validate().unwrap_err().to_string().contains("gru_levels"));
        let mut c = Preset::Tiny.config(0);
        assert!(c.validate().is_err());
        c.classes = 5;
        c.update.slow_fast = true;
        c.update.gru_levels = 1;
        assert!(c.validate().is_err());
    }
}
