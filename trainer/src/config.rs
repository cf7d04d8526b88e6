//! The network's configuration as typed presets (`paper`, `edge`, `tiny`, architecture §9,
//! decisions 1–8). Every knob the paper leaves open is a field with a documented default; the
//! whole value is serialised into checkpoints and exported weight files.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

pub use s3m_core::config::{
    BlockKind, Config, CorrConfig, CorrImpl, DisparityEncoderConfig, EncoderConfig, FfaConfig,
    Fusion, Norm, PAD_MULTIPLE, Task, UpdateConfig,
};
use std::ops::{Deref, DerefMut};

/// The whole network: the core's geometry (one definition for the trainer, the exporter and
/// the core) and the preset it started from, for people reading a weight file. Stored as one
/// object: `preset` beside the [`Config`]'s fields.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelConfig {
    pub preset: String,
    #[serde(flatten)]
    pub net: Config,
}

/// Read through a JSON value rather than serde's `flatten`: `flatten` buffers the fields in
/// serde's private `Content`, where serde_json's `arbitrary_precision` (which a workspace
/// build switches on for every crate: firmware-sim/host's defmt-decoder asks for it) turns
/// each number into a map, and every f32 of the config failed to read.
impl<'de> Deserialize<'de> for ModelConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let mut value = serde_json::Value::deserialize(d)?;
        let preset = value
            .as_object_mut()
            .and_then(|o| o.remove("preset"))
            .ok_or_else(|| D::Error::missing_field("preset"))?;
        Ok(ModelConfig {
            preset: String::deserialize(preset).map_err(D::Error::custom)?,
            net: Config::deserialize(value).map_err(D::Error::custom)?,
        })
    }
}

impl Deref for ModelConfig {
    type Target = Config;
    fn deref(&self) -> &Config {
        &self.net
    }
}

impl DerefMut for ModelConfig {
    fn deref_mut(&mut self) -> &mut Config {
        &mut self.net
    }
}

/// The presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    Paper,
    Edge,
    Tiny,
    /// RAFT-Stereo's real-time model exactly (`--shared_backbone --n_downsample 3
    /// --n_gru_layers 2 --slow_fast_gru`, 7 iterations, standard widths) with edge's semantic
    /// side: the geometry of the official `raftstereo-realtime.pth`
    /// (`s3m_trainer::import::raft_stereo`).
    RaftRealtime,
    /// RAFT-Stereo's SceneFlow model exactly (separate instance-norm feature encoder and
    /// batch-norm context encoder, n_downsample 2, 3 GRU levels, 16 training and 32 test
    /// iterations, standard widths) with edge's semantic side on taps 1, 3, 4: the geometry
    /// of the official `raftstereo-sceneflow.pth` (and the Middlebury and ETH3D models).
    RaftSceneflow,
}

impl Preset {
    pub const ALL: [Preset; 5] = [
        Preset::Paper,
        Preset::Edge,
        Preset::Tiny,
        Preset::RaftRealtime,
        Preset::RaftSceneflow,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Edge => "edge",
            Preset::Tiny => "tiny",
            Preset::RaftRealtime => "raft-realtime",
            Preset::RaftSceneflow => "raft-sceneflow",
        }
    }

    /// The preset's configuration for `classes` output classes.
    pub fn config(self, classes: usize) -> ModelConfig {
        let preset = self.name().to_string();
        match self {
            Preset::RaftRealtime => {
                let mut c = Preset::Edge.config(classes);
                c.preset = preset;
                c.encoder = EncoderConfig {
                    widths: [64, 96, 128, 128],
                    n_downsample: 3,
                    norm: Norm::Batch,
                    matching_norm: Norm::Instance,
                    matching_channels: 256,
                    shared_backbone: true,
                };
                c.corr = CorrConfig {
                    levels: 4,
                    radius: 4,
                    implementation: CorrImpl::Reg,
                };
                c.update = UpdateConfig {
                    gru_levels: 2,
                    hidden: 128,
                    motion: [64, 64, 64, 64],
                    head_hidden: 256,
                    slow_fast: true,
                    train_iters: 7,
                    test_iters: 7,
                };
                c
            }
            Preset::RaftSceneflow => {
                let mut c = Preset::RaftRealtime.config(classes);
                c.preset = preset;
                c.encoder.n_downsample = 2;
                c.encoder.shared_backbone = false;
                c.update.gru_levels = 3;
                c.update.slow_fast = false;
                c.update.train_iters = 16;
                c.update.test_iters = 32;
                // At 1/4 the maps of fused levels 1/2, 1/4, 1/8 are layers 1, 3 and 4.
                c.ffa.taps = [1, 3, 4];
                c
            }
            // Decision 1: the authors' concrete choices where the paper is silent.
            Preset::Paper => ModelConfig {
                preset,
                net: Config {
                    task: Task::Joint,
                    encoder: EncoderConfig {
                        widths: [64, 96, 128, 128],
                        n_downsample: 2,
                        norm: Norm::Batch,
                        matching_norm: Norm::Instance,
                        matching_channels: 256,
                        shared_backbone: true,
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
            },
            // Architecture §9.2: RAFT-Stereo's real-time recipe plus narrow semantic parts.
            Preset::Edge => ModelConfig {
                preset,
                net: Config {
                    task: Task::Joint,
                    encoder: EncoderConfig {
                        widths: [32, 48, 64, 64],
                        n_downsample: 3,
                        norm: Norm::Batch,
                        matching_norm: Norm::Batch,
                        matching_channels: 128,
                        shared_backbone: true,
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
            },
            // Architecture §9.3: the paper's topology at toy widths, for tests on 2 cores.
            Preset::Tiny => ModelConfig {
                preset,
                net: Config {
                    task: Task::Joint,
                    encoder: EncoderConfig {
                        widths: [8, 12, 16, 16],
                        n_downsample: 2,
                        norm: Norm::Batch,
                        matching_norm: Norm::Batch,
                        matching_channels: 16,
                        shared_backbone: true,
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
            .ok_or_else(|| {
                let names: Vec<_> = Preset::ALL.iter().map(|p| p.name()).collect();
                format!("unknown preset `{s}` ({})", names.join(", "))
            })
    }
}

/// A configuration that cannot be built, with what to change.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid model config: {0}")]
pub struct ConfigError(pub String);

impl ModelConfig {
    /// Checks everything a forward pass relies on; the message says what to change.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.net.validate().map_err(|e| ConfigError(e.to_string()))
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
