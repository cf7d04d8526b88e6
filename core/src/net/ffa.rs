//! The feature fusion adaptation module (decision 2; trainer `model/ffa.rs`): the disparity
//! encoder E^D on D_n / max_disparity, the remap R of shared maps into levels 1–3, the encoding
//! E of the fused map above into levels 4–5, and the fusion ⊕ (addition or concat + 1×1).

use crate::Error;
use crate::arena::Map;
use crate::arith::{Arith, Conv, Disp, Feat};
use crate::config::{BlockKind, Config, Fusion, Norm};
use crate::name::Name;
use crate::net::blocks::{Ctx, conv_norm_relu, resnet_block};
use crate::net::encoder::Features;

/// Number of fused levels (1/2 … 1/32), the decoder's depth.
pub const LEVELS: usize = 5;

/// E^D_1..5 of the positive disparity `disparity` [1, H, W].
fn disparity_encoder<A: Arith>(
    ctx: &mut Ctx,
    cfg: &Config,
    disparity: Disp<A>,
) -> Result<[Feat<A>; LEVELS], Error> {
    let e = &cfg.ffa.disparity_encoder;
    let p = Name::from("ffa.disparity_encoder");
    let mark = ctx.arena.mark();
    let d = A::disparity_features(ctx, disparity, cfg.max_disparity)?;
    ctx.tap(&Name::from("ffa.disparity"), d)?;
    let bn = p.join("stem_norm");
    let stem = Conv::new(e.stem, 7)
        .stride(2)
        .no_bias()
        .norm(&bn, Norm::Batch);
    let stem = A::conv(ctx, &p.join("stem"), &[d], stem.relu())?;
    let stem = ctx.arena.keep(mark, stem)?;
    let mut out = [stem; LEVELS];
    let mark = ctx.arena.mark();
    let mut x = A::max_pool(ctx, stem)?;
    // E^D_{s+2} is kept at the stage's start (the max-pooled map is dead after stage 0), where
    // the next allocation after E^D_{s+1} starts.
    let mut start = mark;
    let stages = e.blocks.iter().zip(&e.widths).zip(out.iter_mut().skip(1));
    for (s, ((&blocks, &width), kept)) in stages.enumerate() {
        let stage = p.join("stages").index(s);
        for b in 0..blocks {
            let stride = if s > 0 && b == 0 { 2 } else { 1 };
            let name = stage.index(b);
            x = resnet_block::<A>(ctx, &name, x, e.block, (width, stride))?;
        }
        x = ctx
            .arena
            .keep(ctx.arena.aligned(start).ok_or(Error::LAYOUT)?, x)?;
        *kept = x;
        start = x.end();
    }
    Ok(out)
}

/// The five fused maps F^F_1..5, finest first, from the left image's shared maps and, for the
/// joint task, the last disparity D_n [1, H, W].
pub fn fuse<A: Arith>(
    ctx: &mut Ctx,
    cfg: &Config,
    features: &Features<A>,
    disparity: Option<Disp<A>>,
) -> Result<[Feat<A>; LEVELS], Error> {
    let ch = cfg.level_channels();
    let encoded = match disparity {
        Some(d) => Some(disparity_encoder::<A>(ctx, cfg, d)?),
        None => None,
    };
    let p = Name::from("ffa");
    let mut fused: [Option<Feat<A>>; LEVELS] = [None; LEVELS];
    let mut above = None;
    for (level, (slot, &c)) in fused.iter_mut().zip(&ch).enumerate() {
        let mark = ctx.arena.mark();
        let adapted = match level {
            0..3 => {
                let tap = *cfg.ffa.taps.get(level).ok_or(Error::LAYOUT)?;
                let f = features
                    .get(tap.wrapping_sub(1))
                    .copied()
                    .flatten()
                    .ok_or(Error::LAYOUT)?;
                let stride = if cfg.feature_scale(tap) * 2 == 2 << level {
                    2
                } else {
                    1
                };
                let name = p.join("remap").index(level);
                conv_norm_relu::<A>(ctx, &name, &[f], (c, 3, stride), Norm::Batch)?
            }
            _ => {
                let above = above.ok_or(Error::LAYOUT)?;
                let block = cfg.ffa.disparity_encoder.block;
                let width = match block {
                    BlockKind::Basic => c,
                    BlockKind::Bottleneck => c / 4,
                };
                let name = p.join("encode").index(level - 3);
                resnet_block::<A>(ctx, &name, above, block, (width, 2))?
            }
        };
        let e = match &encoded {
            Some(e) => Some(*e.get(level).ok_or(Error::LAYOUT)?),
            None => None,
        };
        let out = match (e, cfg.ffa.fusion) {
            (None, _) => adapted,
            (Some(e), Fusion::Add) => {
                let name = p.join("add").index(level);
                A::add(ctx, &name, (adapted, e), true, false)?
            }
            (Some(e), Fusion::Concat) => {
                let name = p.join("fuse").index(level);
                A::conv(ctx, &name, &[adapted, e], Conv::new(c, 1))?
            }
        };
        let out = ctx.arena.keep(mark, out)?;
        *slot = Some(out);
        above = Some(out);
    }
    let mut out = [Map::new(0, 0, 0, 0); LEVELS];
    for (o, f) in out.iter_mut().zip(fused) {
        *o = f.ok_or(Error::LAYOUT)?;
    }
    Ok(out)
}
