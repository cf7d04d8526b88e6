//! The FFA module in integers (twin of `net/ffa.rs`): point `ffa.disparity` on D (Q16.16 →
//! int8, 1/max_disparity folded in), E^D, the remap and encode convs, and the fusion Add
//! `ffa.add.<l>` (no ReLU) or concat conv `ffa.fuse.<l>`.

use crate::Error;
use crate::arena::Map;
use crate::config::{BlockKind, Config, Fusion};
use crate::int8::blocks::QCtx;
use crate::int8::encoder::Features;
use crate::int8::ops::pool::max_pool_3x3s2;
use crate::name::Name;

pub use crate::net::ffa::LEVELS;

/// E^D_1..5 of the disparity `disparity` [1, H, W] (Q16.16).
fn disparity_encoder(
    ctx: &mut QCtx,
    cfg: &Config,
    disparity: Map<i32>,
) -> Result<[Map<i8>; LEVELS], Error> {
    let e = &cfg.ffa.disparity_encoder;
    let p = Name::from("ffa.disparity_encoder");
    let mark = ctx.arena.mark();
    let point = Name::from("ffa.disparity");
    let d = ctx.requant_point(&point, disparity)?;
    ctx.tap(&point, d)?;
    let stem = ctx.conv8(&p.join("stem"), &[d], e.stem, 7, 2, true)?;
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
        let start = if s == 0 { mark } else { out[s].end() };
        // `end()` is not rounded to the arena's granule; the next allocation starts above it.
        let start = start.next_multiple_of(crate::int8::ALIGN);
        x = ctx.arena.keep(start, x)?;
        out[s + 1] = x;
    }
    Ok(out)
}

/// The five fused maps F^F_1..5, finest first.
pub fn fuse(
    ctx: &mut QCtx,
    cfg: &Config,
    features: &Features,
    disparity: Option<Map<i32>>,
) -> Result<[Map<i8>; LEVELS], Error> {
    let ch = cfg.level_channels();
    let encoded = match disparity {
        Some(d) => Some(disparity_encoder(ctx, cfg, d)?),
        None => None,
    };
    let p = Name::from("ffa");
    let mut fused: [Option<Map<i8>>; LEVELS] = [None; LEVELS];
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
                ctx.conv_norm_relu(&p.join("remap").index(level), &[f], ch[level], 3, stride)?
            }
            _ => {
                let above = fused[level - 1].ok_or(Error::Layout)?;
                let block = cfg.ffa.disparity_encoder.block;
                let width = match block {
                    BlockKind::Basic => ch[level],
                    BlockKind::Bottleneck => ch[level] / 4,
                };
                ctx.resnet_block(&p.join("encode").index(level - 3), above, block, width, 2)?
            }
        };
        let out = match (&encoded, cfg.ffa.fusion) {
            (None, _) => adapted,
            (Some(e), Fusion::Add) => {
                let name = p.join("add").index(level);
                ctx.add(&name, &name, (adapted, e[level]), true, false)?
            }
            (Some(e), Fusion::Concat) => {
                let name = p.join("fuse").index(level);
                ctx.conv8(&name, &[adapted, e[level]], ch[level], 1, 1, false)?
            }
        };
        fused[level] = Some(ctx.arena.keep(mark, out)?);
    }
    let mut out = [Map::new(0, 0, 0, 0); LEVELS];
    for (o, f) in out.iter_mut().zip(fused) {
        *o = f.ok_or(Error::Layout)?;
    }
    Ok(out)
}
