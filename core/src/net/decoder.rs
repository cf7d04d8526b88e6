//! The densely connected skip-connection decoder (SNE-RoadSeg's, decision 4; trainer
//! `model/decoder.rs`), generated from the level list: node x_{i,j} = ConvBlock_i(concat[
//! x_{i,0}, …, x_{i,j−1}, Up(x_{i+1,j−1})]), then ×2 and a plain 3×3 conv to the logits. In
//! int8 every map of a level shares one scale, so the concatenations are the maps side by
//! side, and resizes keep their input's scale.

use crate::Error;
use crate::arena::copy_slice;
use crate::arith::{Arith, Conv, Feat};
use crate::config::{Config, Norm};
use crate::name::Name;
use crate::net::blocks::{Ctx, conv_norm_relu, resize};
use crate::net::ffa::LEVELS;

/// The nodes (i, j), j ≥ 1, i + j ≤ 5, column by column, finest level first: the k-th pair's
/// weights are `decoder.nodes.<k>`.
pub fn node_order() -> impl Iterator<Item = (usize, usize)> {
    (1..LEVELS).flat_map(|j| (1..=LEVELS - j).map(move |i| (i, j)))
}

/// Logits [classes, H, W] of the padded input from the fused maps F^F_1..5.
pub fn logits<A: Arith>(
    ctx: &mut Ctx,
    cfg: &Config,
    fused: [Feat<A>; LEVELS],
) -> Result<A::Logits, Error> {
    let f = cfg.level_channels();
    let p = Name::from("decoder");
    // grid[i − 1][j] = x_{i,j}
    let mut grid = [[None::<Feat<A>>; LEVELS]; LEVELS];
    for (row, x) in grid.iter_mut().zip(fused) {
        row[0] = Some(x);
    }
    let node_at = |grid: &[[Option<Feat<A>>; LEVELS]; LEVELS], i: usize, j: usize| {
        grid.get(i).and_then(|r| r.get(j)).copied().flatten()
    };
    for (k, (i, j)) in node_order().enumerate() {
        let node = p.join("nodes").index(k);
        let mut inputs = [fused[0]; LEVELS + 1];
        let row = grid
            .get(i - 1)
            .and_then(|r| r.get(..j))
            .ok_or(Error::LAYOUT)?;
        for (slot, x) in inputs.iter_mut().zip(row) {
            *slot = x.ok_or(Error::LAYOUT)?;
        }
        let (skip, below) = (inputs[0], node_at(&grid, i, j - 1).ok_or(Error::LAYOUT)?);
        let mark = ctx.arena.mark();
        let up = resize::<A>(ctx, below, skip.h, skip.w)?;
        let shape = (*f.get(i - 1).ok_or(Error::LAYOUT)?, 3, 1);
        let block = |ctx: &mut Ctx, name: &str, inputs: &[Feat<A>]| {
            conv_norm_relu::<A>(ctx, &node.join(name), inputs, shape, Norm::Batch)
        };
        *inputs.get_mut(j).ok_or(Error::LAYOUT)? = block(ctx, "up", &[up])?;
        let concat = inputs.get(..=j).ok_or(Error::LAYOUT)?;
        let x = block(ctx, "conv1", concat)?;
        let x = block(ctx, "conv2", &[x])?;
        let out = grid
            .get_mut(i - 1)
            .and_then(|r| r.get_mut(j))
            .ok_or(Error::LAYOUT)?;
        *out = Some(ctx.arena.keep(mark, x)?);
    }
    let top = node_at(&grid, 0, LEVELS - 1).ok_or(Error::LAYOUT)?;
    classifier::<A>(ctx, cfg, &p.join("classifier"), top)
}

/// Output rows computed per band of the full-resolution classifier: the ×2 upsampled x_{1,4}
/// (as many channels as level 1, at the input's size) never exists whole.
const BAND: usize = 32;

/// The plain 3×3 conv to the logits over Up(x_{1,4}), band by band: each band's input rows
/// carry one halo row on each side (the true image border keeps its zero padding), and the
/// halo's output rows are dropped, so every logit is the full-map computation's; tapped once
/// whole.
fn classifier<A: Arith>(
    ctx: &mut Ctx,
    cfg: &Config,
    name: &Name,
    top: Feat<A>,
) -> Result<A::Logits, Error> {
    let (h, w) = (2 * top.h, 2 * top.w);
    let map = ctx.arena.alloc::<A::Feat>(cfg.classes, h, w)?;
    let mark = ctx.arena.mark();
    let logits = A::logits(ctx, name, map)?;
    for start in (0..h).step_by(BAND) {
        let end = (start + BAND).min(h);
        let (a, b) = (start.saturating_sub(1), (end + 1).min(h));
        let up = A::resize_rows(ctx, top, h, w, a..b)?;
        let band = A::conv(ctx, name, &[up], Conv::new(cfg.classes, 3).untapped())?;
        if !ctx.arena.planning() {
            let (dst, src) = ctx.arena.pair(map, band)?;
            // Rows start..end of each class's plane (the band's planes hold rows a..b).
            for c in 0..map.c {
                let (d, s) = (c * h + start, c * (b - a) + start - a);
                let n = end - start;
                let rows = src.get(s * w..(s + n) * w).ok_or(Error::LAYOUT)?;
                copy_slice(dst.get_mut(d * w..(d + n) * w).ok_or(Error::LAYOUT)?, rows)?;
            }
        }
        ctx.arena.release(mark);
    }
    ctx.tap(name, map)?;
    Ok(logits)
}
