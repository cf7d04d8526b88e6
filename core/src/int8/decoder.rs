//! The dense-skip decoder in integers (twin of `net/decoder.rs`): every map of a level shares
//! one scale, so the concatenations are the maps side by side; bilinear resizes keep their
//! input's scale; the classifier's int8 output is the logits.

use crate::Error;
use crate::arena::Map;
use crate::config::Config;
use crate::int8::blocks::QCtx;
use crate::int8::ffa::LEVELS;
use crate::int8::ops::resize::{bilinear, bilinear_rows};
use crate::int8::ops::zero_point;
use crate::name::Name;
use crate::net::decoder::node_order;

/// Logits [classes, H, W] (int8) of the padded input from the fused maps F^F_1..5, and
/// their zero point.
pub fn logits(
    ctx: &mut QCtx,
    cfg: &Config,
    fused: [Map<i8>; LEVELS],
) -> Result<(Map<i8>, i32), Error> {
    let f = cfg.level_channels();
    let p = Name::from("decoder");
    let mut grid = [[None::<Map<i8>>; LEVELS]; LEVELS];
    for (row, x) in grid.iter_mut().zip(fused) {
        row[0] = Some(x);
    }
    for (k, (i, j)) in node_order().enumerate() {
        let node = p.join("nodes").index(k);
        let mut inputs = [fused[0]; LEVELS + 1];
        for (slot, x) in inputs.iter_mut().zip(&grid[i - 1][..j]) {
            *slot = x.ok_or(Error::Layout)?;
        }
        let (skip, below) = (inputs[0], grid[i][j - 1].ok_or(Error::Layout)?);
        let mark = ctx.arena.mark();
        let up = bilinear(&mut ctx.arena, below, skip.h, skip.w)?;
        inputs[j] = ctx.conv_norm_relu(&node.join("up"), &[up], f[i - 1], 3, 1)?;
        let x = ctx.conv_norm_relu(&node.join("conv1"), &inputs[..=j], f[i - 1], 3, 1)?;
        let x = ctx.conv_norm_relu(&node.join("conv2"), &[x], f[i - 1], 3, 1)?;
        grid[i - 1][j] = Some(ctx.arena.keep(mark, x)?);
    }
    let top = grid[0][LEVELS - 1].ok_or(Error::Layout)?;
    classifier(ctx, cfg, &p.join("classifier"), top)
}

/// Output rows computed per band of the full-resolution classifier.
const BAND: usize = 32;

/// The plain 3×3 conv to the logits over Up(x_{1,4}), band by band (each band's input rows
/// carry one halo row on each side, whose outputs are dropped), tapped once whole.
fn classifier(
    ctx: &mut QCtx,
    cfg: &Config,
    name: &Name,
    top: Map<i8>,
) -> Result<(Map<i8>, i32), Error> {
    let (h, w) = (2 * top.h, 2 * top.w);
    let logits = ctx.arena.alloc::<i8>(cfg.classes, h, w)?;
    let mark = ctx.arena.mark();
    let zero = ctx.tensor(&name.join("zero"), &[2])?.i32_at(1)?;
    let zero = zero_point(zero).ok_or(Error::QuantParam {
        name: name.join("zero"),
    })?;
    for start in (0..h).step_by(BAND) {
        let end = (start + BAND).min(h);
        let (a, b) = (start.saturating_sub(1), (end + 1).min(h));
        let up = bilinear_rows(&mut ctx.arena, top, h, w, a..b)?;
        let band = ctx.conv8_untapped(name, &[up], cfg.classes, 3)?;
        if !ctx.arena.planning() {
            let (dst, src) = ctx.arena.pair(logits, band)?;
            for (d, s) in dst
                .chunks_exact_mut(h * w)
                .zip(src.chunks_exact((b - a) * w))
            {
                let rows = s.get((start - a) * w..(end - a) * w).ok_or(Error::Layout)?;
                d.get_mut(start * w..end * w)
                    .ok_or(Error::Layout)?
                    .copy_from_slice(rows);
            }
        }
        ctx.arena.release(mark);
    }
    ctx.tap(name, logits)?;
    Ok((logits, zero))
}
