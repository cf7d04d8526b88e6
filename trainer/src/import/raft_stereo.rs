//! The stereo branch from a RAFT-Stereo checkpoint (princeton-vl/RAFT-Stereo's `RAFTStereo`,
//! as its training script saves it), of either geometry: `cnet` is the joint encoder, and
//! the matching features come from `conv2` (the matching head of the shared backbone,
//! `--shared_backbone`, the real-time model's) or from `fnet` (the separate feature encoder
//! of the SceneFlow, Middlebury and ETH3D models; s3m's `encoder.shared_backbone` false).
//!
//! What the mapping has to bridge (docs/public-weights.md):
//! - RAFT-Stereo carries a y flow that is always zero (it zeroes the y update): its flow head
//!   has two outputs and its motion encoder's flow conv two inputs, where s3m has one. s3m takes
//!   the x row and the x column. Both keep RAFT-Stereo's sign inside (the x flow is minus the
//!   disparity); the branch's outputs are positive.
//! - Its motion encoder fuses to 126 channels and appends the 2-channel flow (128); s3m fuses
//!   to 127 and appends the x flow (128). s3m's 127th fused channel is all zero (weights and
//!   bias), and the finest GRU's input columns are moved to match: s3m's zero channel takes no
//!   weight, its x flow RAFT-Stereo's x flow column; the y flow's column is dropped.
//! - Ignored: `norm3` (the same batch norm as `downsample.1`, saved twice), the batch norms'
//!   `num_batches_tracked`, and what RAFT-Stereo builds but never runs: `cnet.layer4`/`layer5`
//!   where the network has no use for them, and the modules of GRU levels beyond the file's.

use super::{Checkpoint, Source, Transform};
use crate::config::UpdateConfig;
use crate::model::network::S3mNet;
use crate::model::stereo::StereoBranch;

/// RAFT-Stereo's names of GRU levels and context heads, finest first.
const LEVELS: [&str; 3] = ["08", "16", "32"];

fn norm(p: &str) -> &str {
    match p {
        "gamma" => "weight",
        "beta" => "bias",
        other => other,
    }
}

/// A residual block's tensor (s3m's `ResidualBlock` fields) under RAFT-Stereo's names.
fn block(rest: &[&str]) -> String {
    match rest {
        ["downsample", "conv", p] => format!("downsample.0.{p}"),
        ["downsample", "norm", "batch", p] => format!("downsample.1.{}", norm(p)),
        [n, "batch", p] => format!("{n}.{}", norm(p)),
        other => other.join("."),
    }
}

fn level(k: &str) -> &'static str {
    k.parse::<usize>()
        .ok()
        .and_then(|k| LEVELS.get(k))
        .copied()
        .unwrap_or("??")
}

/// RAFT-Stereo's name for a stereo-branch tensor path.
fn name(path: &str) -> String {
    let parts: Vec<&str> = path.split('.').collect();
    match parts.as_slice() {
        ["encoder", "stem", "conv", p] => format!("cnet.conv1.{p}"),
        ["encoder", "stem", "norm", "batch", p] => format!("cnet.norm1.{}", norm(p)),
        ["encoder", layer, b, rest @ ..] if layer.starts_with("layer") => {
            format!("cnet.{layer}.{b}.{}", block(rest))
        }
        ["encoder", "feature", "stem", "conv", p] => format!("fnet.conv1.{p}"),
        ["encoder", "feature", "stem", "norm", "batch", p] => format!("fnet.norm1.{}", norm(p)),
        ["encoder", "feature", "head", p] => format!("fnet.conv2.{p}"),
        ["encoder", "feature", layer, b, rest @ ..] => {
            format!("fnet.{layer}.{b}.{}", block(rest))
        }
        ["encoder", "matching_block", rest @ ..] => format!("conv2.0.{}", block(rest)),
        ["encoder", "matching_conv", p] => format!("conv2.1.{p}"),
        ["encoder", "context", k, "zqr", p] => format!("context_zqr_convs.{k}.{p}"),
        ["encoder", "context", k, head, rest @ ..] => {
            let i = usize::from(*head == "context");
            let out = format!("cnet.outputs{}.{i}", level(k));
            match rest {
                ["block", rest @ ..] => format!("{out}.0.{}", block(rest)),
                // The coarsest level's head is a plain conv; the others' follow a block.
                ["conv", p] if *k == "2" => format!("{out}.{p}"),
                ["conv", p] => format!("{out}.1.{p}"),
                other => format!("{out}.{}", other.join(".")),
            }
        }
        ["update", "motion", conv, p] => {
            let raft = match *conv {
                "corr1" => "convc1",
                "corr2" => "convc2",
                "flow1" => "convf1",
                "flow2" => "convf2",
                "fuse" => "conv",
                other => other,
            };
            format!("update_block.encoder.{raft}.{p}")
        }
        ["update", "grus", k, rest @ ..] => {
            format!("update_block.gru{}.{}", level(k), rest.join("."))
        }
        ["update", "flow_head", rest @ ..] => format!("update_block.flow_head.{}", rest.join(".")),
        ["update", "mask_head", "conv1", p] => format!("update_block.mask.0.{p}"),
        ["update", "mask_head", "conv2", p] => format!("update_block.mask.2.{p}"),
        _ => path.to_string(),
    }
}

/// Where a stereo-branch tensor of `shape` comes from in a RAFT-Stereo file.
fn source(path: &str, shape: &[usize], update: &UpdateConfig) -> Source {
    let (h, m) = (update.hidden, update.motion_channels());
    let mut file = shape.to_vec();
    let transform = if path.starts_with("update.flow_head.conv2.") {
        // x and y outputs; s3m keeps x.
        file[0] = 2;
        Transform::Rows(vec![Some(0)])
    } else if path == "update.motion.flow1.weight" {
        file[1] = 2;
        Transform::Inputs(vec![Some(0)])
    } else if path.starts_with("update.motion.fuse.") {
        // RAFT-Stereo fuses to m − 2 channels, s3m to m − 1: the last is zero.
        file[0] = m - 2;
        Transform::Rows((0..m - 2).map(Some).chain([None]).collect())
    } else if path.starts_with("update.grus.0.conv") && path.ends_with(".weight") {
        // Columns: hidden (h), motion (m), the coarser level's state. RAFT-Stereo's motion is
        // m − 2 fused channels then the x and y flow; s3m's m − 1 (the last zero) then x.
        let fused = h + m - 2;
        Transform::Inputs(
            (0..shape[1])
                .map(|c| match c {
                    c if c == fused => None,
                    c if c == fused + 1 => Some(fused),
                    c => Some(c),
                })
                .collect(),
        )
    } else {
        Transform::Copy
    };
    Source {
        name: name(path),
        shape: file,
        transform,
    }
}

/// GRU levels the file holds (one `context_zqr_convs` per level).
fn file_levels(ckpt: &Checkpoint) -> usize {
    (0..3)
        .take_while(|k| {
            ckpt.shape(&format!("context_zqr_convs.{k}.weight"))
                .is_some()
        })
        .count()
}

/// Loads a RAFT-Stereo checkpoint into `net`'s stereo branch (the semantic side is left as
/// it is).
pub fn load(mut net: S3mNet, ckpt: &Checkpoint) -> Result<S3mNet, String> {
    let update = net.config().update;
    let Some(branch) = net.stereo.take() else {
        return Err(format!(
            "{}: the {} network has no stereo branch",
            ckpt.path.display(),
            net.config().task
        ));
    };
    let separate = ckpt.shape("fnet.conv1.weight").is_some();
    if separate == net.config().encoder.shared_backbone {
        let (file, preset) = match separate {
            true => ("a separate feature encoder (fnet)", "raft-sceneflow"),
            false => ("the shared backbone (no fnet)", "raft-realtime"),
        };
        return Err(format!(
            "{}: the file has {file}, the {} network not (encoder.shared_backbone is {}); use e.g. --preset {preset}",
            ckpt.path.display(),
            net.config().preset,
            !separate
        ));
    }
    let built = file_levels(ckpt);
    let ignored = |name: &str| {
        let unused_level = LEVELS[built.min(3)..].iter().any(|l| {
            name.starts_with(&format!("cnet.outputs{l}."))
                || name.starts_with(&format!("update_block.gru{l}."))
        });
        name.ends_with(".num_batches_tracked")
            || name.contains(".norm3.")
            || name.starts_with("cnet.layer4.")
            || name.starts_with("cnet.layer5.")
            || unused_level
    };
    let branch: StereoBranch = super::load(
        branch,
        ckpt,
        "the stereo branch",
        |path, shape| source(path, shape, &update),
        ignored,
    )?;
    net.stereo = Some(branch);
    Ok(net)
}

#[cfg(test)]
mod tests {
    use super::name;

    #[test]
    fn stereo_branch_paths_take_raft_stereo_names() {
        for (path, raft) in [
            ("encoder.stem.conv.weight", "cnet.conv1.weight"),
            ("encoder.stem.norm.batch.gamma", "cnet.norm1.weight"),
            (
                "encoder.layer2.0.downsample.conv.bias",
                "cnet.layer2.0.downsample.0.bias",
            ),
            (
                "encoder.layer2.0.downsample.norm.batch.running_var",
                "cnet.layer2.0.downsample.1.running_var",
            ),
            (
                "encoder.layer3.1.norm2.batch.beta",
                "cnet.layer3.1.norm2.bias",
            ),
            (
                "encoder.matching_block.conv1.weight",
                "conv2.0.conv1.weight",
            ),
            ("encoder.matching_conv.bias", "conv2.1.bias"),
            ("encoder.feature.stem.conv.weight", "fnet.conv1.weight"),
            (
                "encoder.feature.layer2.0.downsample.conv.weight",
                "fnet.layer2.0.downsample.0.weight",
            ),
            (
                "encoder.feature.layer3.1.conv2.bias",
                "fnet.layer3.1.conv2.bias",
            ),
            ("encoder.feature.head.weight", "fnet.conv2.weight"),
            (
                "encoder.context.0.hidden.block.conv2.weight",
                "cnet.outputs08.0.0.conv2.weight",
            ),
            (
                "encoder.context.1.context.conv.weight",
                "cnet.outputs16.1.1.weight",
            ),
            (
                "encoder.context.2.context.conv.bias",
                "cnet.outputs32.1.bias",
            ),
            ("encoder.context.1.zqr.weight", "context_zqr_convs.1.weight"),
            (
                "update.motion.fuse.weight",
                "update_block.encoder.conv.weight",
            ),
            ("update.grus.1.convq.bias", "update_block.gru16.convq.bias"),
            (
                "update.mask_head.conv2.weight",
                "update_block.mask.2.weight",
            ),
        ] {
            assert_eq!(name(path), raft, "{path}");
        }
    }
}
