//! The feature fusion adaptation module (decision 2; trainer `model/ffa.rs`): the disparity
//! encoder E^D on D_n / max_disparity, the remap R of shared maps into levels 1–3, the encoding
//! E of the fused map above into levels 4–5, and the fusion ⊕ (addition or concat + 1×1).

use crate::Error;
use crate::arena::Map;
use crate::config::{BlockKind, Config, Fusion, Norm};
use crate::name::Name;
use crate::net::blocks::Ctx;
use crate::net::encoder::Features;
use crate::ops::pool::max_pool_3x3s2;

/// Number of fused levels (1/2 … 1/32), the decoder's depth.
pub const LEVELS: usize = 5;

/// E^D_1..5 of the positive disparity `disparity` [1, H, W].
fn disparity_encoder(
    ctx: &mut Ctx,
    cfg: &Config,
    disparity: Map<f32>,
) -> Result<[Map<f32>; LEVELS], Error> {
    let e = &cfg.ffa.disparity_encoder;
    let p = Name::from("ffa.disparity_encoder");
    let max = cfg.max_disparity;
    let mark = ctx.arena.mark();
    let d = ctx.arena.alloc::<f32>(1, disparity.h, disparity.w)?;
    ctx.arena.copy(disparity, d)?;
    ctx.arena.map(d, |v| v / max)?;
    ctx.tap(&Name::from("ffa.disparity"), d)?;
    let stem_name = p.join("stem");
    let stem = ctx.conv(&stem_name, &[d], e.stem, 7, 2, false)?;
    ctx.norm(&p.join("stem_norm"), Norm::Batch, stem)?;
    ctx.relu(stem)?;
    ctx.tap(&stem_name, stem)?;
    let stem = ctx.arena.keep(mark, stem)?;
    let mut out = [stem; LEVELS];
    let mark = ctx.arena.mark();
    let mut x = max_pool_3x3s2(&mut ctx.arena, stem)?;
    for s in 0..4 {
        let stage = p.join("stages").index(s);
        for b in 0..e.blocks[s] {
            let stride = if s > 0 && b == 0 { 2 } else { 1 };
            x = ctx.resnet_block(&stage.index(b), x, e.block, e.widths[s], stride)?;
        }
        // Keep E^D_{s+2} (at the stage's start: the max-pooled map is dead after stage 0).
        let start = if s == 0 { mark } else { out[s].end() };
        x = ctx.arena.keep(start, x)?;
        out[s + 1] = x;
    }
    Ok(out)
}

/// The five fused maps F^F_1..5, finest first, from the left image's shared maps and, for the
/// joint task, the last disparity D_n [1, H, W].
pub fn fuse(
    ctx: &mut Ctx,
    cfg: &Config,
    features: &Features,
    disparity: Option<Map<f32>>,
) -> Result<[Map<f32>; LEVELS], Error> {
    let ch = cfg.level_channels();
    let encoded = match disparity {
        Some(d) => Some(disparity_encoder(ctx, cfg, d)?),
        None => None,
    };
    let p = Name::from("ffa");
    let mut fused: [Option<Map<f32>>; LEVELS] = [None; LEVELS];
    for level in 0..LEVELS {
        let mark = ctx.arena.mark();
        let adapted = match level {
            0..3 => {
                let tap = cfg.ffa.taps[level];
                let f = features
                    .get(tap.wrapping_sub(1))
                    .copied()
                    .flatten()
                    .ok_or(Error::Layout)?;
                let stride = if cfg.feature_scale(tap) * 2 == 2 << level {
                    2
                } else {
                    1
                };
                ctx.conv_norm_relu(
                    &p.join("remap").index(level),
                    &[f],
                    ch[level],
                    3,
                    stride,
                    Norm::Batch,
                )?
            }
            _ => {
                let above = fused[level - 1].ok_or(Error::Layout)?;
                let width = match cfg.ffa.disparity_encoder.block {
                    BlockKind::Basic => ch[level],
                    BlockKind::Bottleneck => ch[level] / 4,
                };
                let block = cfg.ffa.disparity_encoder.block;
                ctx.resnet_block(&p.join("encode").index(level - 3), above, block, width, 2)?
            }
        };
        let out = match (&encoded, cfg.ffa.fusion) {
            (None, _) => adapted,
            (Some(e), Fusion::Add) => {
                ctx.arena.zip(adapted, e[level], |a, e| a + e)?;
                ctx.tap(&p.join("add").index(level), adapted)?;
                adapted
            }
            (Some(e), Fusion::Concat) => {
                let conv = p.join("fuse").index(level);
                let y = ctx.conv(&conv, &[adapted, e[level]], ch[level], 1, 1, true)?;
                ctx.tap(&conv, y)?;
                y
            }
        };
        fused[level] = Some(ctx.arena.keep(mark, out)?);
    }
    let mut out = [Map::<f32>::new(0, 0, 0, 0); LEVELS];
    for (o, f) in out.iter_mut().zip(fused) {
        *o = f.ok_or(Error::Layout)?;
    }
    Ok(out)
}
