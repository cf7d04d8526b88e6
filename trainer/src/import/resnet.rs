//! E^D from a torchvision ResNet (`resnet18` … `resnet152` state dicts, ImageNet or any other
//! weights with torchvision's names; decision 3).
//!
//! - The geometry comes from the file ([`geometry`]): block kind, blocks per stage, stem and
//!   stage widths; it replaces the preset's E^D, and the FFA and decoder follow its widths.
//! - The stem: torchvision's conv1 takes RGB, E^D's takes the one-channel normalised
//!   disparity. The three input channels are summed, so E^D on a map D computes what the
//!   ResNet computes on D replicated to RGB. ImageNet's input normalisation is not folded in:
//!   D_n = D / max_disparity is no image, and its statistics are nobody's.
//! - Ignored: the classifier head (`fc`) and the batch norms' `num_batches_tracked`.
//! - The batch norms' running statistics are taken with γ and β: E^D's norms use fixed
//!   statistics (decision 11), as torchvision's in eval mode.

use super::{Checkpoint, Source, Transform};
use crate::config::{BlockKind, DisparityEncoderConfig, ModelConfig, Task};
use crate::model::ffa::DisparityEncoder;
use crate::model::network::S3mNet;
use std::path::Path;

/// torchvision's name for an E^D tensor path (paths as [`DisparityEncoder`]'s fields name them).
fn torchvision_name(path: &str) -> String {
    let norm = |p: &str| {
        match p {
            "gamma" => "weight",
            "beta" => "bias",
            other => other,
        }
        .to_string()
    };
    let parts: Vec<&str> = path.split('.').collect();
    match parts.as_slice() {
        ["stem", "weight"] => "conv1.weight".into(),
        ["stem_norm", "batch", p] => format!("bn1.{}", norm(p)),
        ["stages", s, b, rest @ ..] => {
            let layer = s.parse::<usize>().map_or(0, |s| s + 1);
            let tail = match rest {
                ["convs", i, "weight"] => {
                    format!("conv{}.weight", i.parse::<usize>().map_or(0, |i| i + 1))
                }
                ["norms", i, "batch", p] => {
                    format!("bn{}.{}", i.parse::<usize>().map_or(0, |i| i + 1), norm(p))
                }
                ["downsample", "conv", "weight"] => "downsample.0.weight".into(),
                ["downsample", "norm", "batch", p] => format!("downsample.1.{}", norm(p)),
                other => other.join("."),
            };
            format!("layer{layer}.{b}.{tail}")
        }
        _ => path.to_string(),
    }
}

fn ignored(name: &str) -> bool {
    name.starts_with("fc.") || name.ends_with(".num_batches_tracked")
}

/// The ResNet a torchvision state dict holds, as E^D's geometry.
pub fn geometry(ckpt: &Checkpoint) -> Result<DisparityEncoderConfig, String> {
    let shape = |name: &str| {
        ckpt.shape(name).ok_or_else(|| {
            format!(
                "{}: no `{name}`: not a torchvision ResNet state dict",
                ckpt.path.display()
            )
        })
    };
    let stem = shape("conv1.weight")?[0];
    let block = if ckpt.shape("layer1.0.conv3.weight").is_some() {
        BlockKind::Bottleneck
    } else {
        BlockKind::Basic
    };
    let mut blocks = [0; 4];
    let mut widths = [0; 4];
    for s in 0..4 {
        widths[s] = shape(&format!("layer{}.0.conv1.weight", s + 1))?[0];
        blocks[s] = (0..)
            .take_while(|b| {
                ckpt.shape(&format!("layer{}.{b}.conv1.weight", s + 1))
                    .is_some()
            })
            .count();
    }
    Ok(DisparityEncoderConfig {
        block,
        blocks,
        stem,
        widths,
    })
}

/// torchvision's name of a ResNet geometry, for messages.
pub fn name(e: &DisparityEncoderConfig) -> String {
    let depth = match (e.block, e.blocks) {
        (BlockKind::Basic, [2, 2, 2, 2]) => Some(18),
        (BlockKind::Basic, [3, 4, 6, 3]) => Some(34),
        (BlockKind::Bottleneck, [3, 4, 6, 3]) => Some(50),
        (BlockKind::Bottleneck, [3, 4, 23, 3]) => Some(101),
        (BlockKind::Bottleneck, [3, 8, 36, 3]) => Some(152),
        _ => None,
    };
    match depth {
        Some(d) if e.stem == 64 && e.widths == [64, 128, 256, 512] => format!("ResNet-{d}"),
        _ => format!(
            "a {:?} ResNet with blocks {:?}, stem {}, widths {:?}",
            e.block, e.blocks, e.stem, e.widths
        ),
    }
}

/// Loads a torchvision ResNet state dict into `encoder`, whose geometry must be the file's
/// (build it from [`geometry`]).
pub fn load(encoder: DisparityEncoder, ckpt: &Checkpoint) -> Result<DisparityEncoder, String> {
    super::load(
        encoder,
        ckpt,
        "E^D",
        |path, shape| {
            let stem = path == "stem.weight";
            let mut file_shape = shape.to_vec();
            if stem {
                file_shape[1] = 3;
            }
            Source {
                name: torchvision_name(path),
                shape: file_shape,
                transform: if stem {
                    Transform::SumInputs
                } else {
                    Transform::Copy
                },
            }
        },
        ignored,
    )
}

/// The torchvision ResNet state dict at `path`, if `cfg` has E^D (the joint task) with the
/// file's geometry: checked before a run writes anything.
pub fn open_for(path: &Path, cfg: &ModelConfig) -> Result<Checkpoint, String> {
    if cfg.task != Task::Joint {
        return Err(format!(
            "{}: the {} network has no disparity encoder",
            path.display(),
            cfg.task
        ));
    }
    let ckpt = Checkpoint::open(path)?;
    let (file, ours) = (geometry(&ckpt)?, cfg.ffa.disparity_encoder);
    if file != ours {
        return Err(format!(
            "{}: holds {}, the network's E^D is {}",
            path.display(),
            name(&file),
            name(&ours)
        ));
    }
    Ok(ckpt)
}

/// Loads a state dict checked by [`open_for`] into `net`'s E^D.
pub fn load_into(mut net: S3mNet, ckpt: &Checkpoint) -> Result<S3mNet, String> {
    let task = net.config().task;
    let no_encoder = || {
        format!(
            "{}: the {task} network has no disparity encoder",
            ckpt.path.display()
        )
    };
    let ffa = net.ffa.as_mut().ok_or_else(no_encoder)?;
    let encoder = ffa.disparity_encoder.take().ok_or_else(no_encoder)?;
    ffa.disparity_encoder = Some(load(encoder, ckpt)?);
    Ok(net)
}

#[cfg(test)]
mod tests {
    use super::torchvision_name;

    #[test]
    fn e_d_paths_take_torchvision_names() {
        for (path, name) in [
            ("stem.weight", "conv1.weight"),
            ("stem_norm.batch.gamma", "bn1.weight"),
            ("stem_norm.batch.running_var", "bn1.running_var"),
            ("stages.0.1.convs.1.weight", "layer1.1.conv2.weight"),
            ("stages.2.0.norms.2.batch.beta", "layer3.0.bn3.bias"),
            (
                "stages.3.0.downsample.conv.weight",
                "layer4.0.downsample.0.weight",
            ),
            (
                "stages.1.0.downsample.norm.batch.running_mean",
                "layer2.0.downsample.1.running_mean",
            ),
        ] {
            assert_eq!(torchvision_name(path), name);
        }
    }
}
