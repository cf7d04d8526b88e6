//! The densely connected skip-connection decoder (SNE-RoadSeg's, decision 4; trainer
//! `model/decoder.rs`), generated from the level list: node x_{i,j} = ConvBlock_i(concat[
//! x_{i,0}, …, x_{i,j−1}, Up(x_{i+1,j−1})]), then ×2 and a plain 3×3 conv to the logits.

use crate::Error;
use crate::arena::Map;
use crate::config::{Config, Norm};
use crate::name::Name;
use crate::net::blocks::Ctx;
use crate::net::ffa::LEVELS;
use crate::ops::resize::bilinear;

/// The nodes (i, j), j ≥ 1, i + j ≤ 5, column by column, finest level first: the k-th pair's
/// weights are `decoder.nodes.<k>`.
pub fn node_order() -> impl Iterator<Item = (usize, usize)> {
    (1..LEVELS).flat_map(|j| (1..=LEVELS - j).map(move |i| (i, j)))
}

/// Logits [classes, H, W] of the padded input from the fused maps F^F_1..5.
pub fn logits(ctx: &mut Ctx, cfg: &Config, fused: [Map; LEVELS]) -> Result<Map, Error> {
    let f = cfg.level_channels();
    let p = Name::from("decoder");
    // grid[i − 1][j] = x_{i,j}
    let mut grid = [[None::<Map>; LEVELS]; LEVELS];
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
        inputs[j] = ctx.conv_norm_relu(&node.join("up"), &[up], f[i - 1], 3, 1, Norm::Batch)?;
        let x = ctx.conv_norm_relu(
            &node.join("conv1"),
            &inputs[..=j],
            f[i - 1],
            3,
            1,
            Norm::Batch,
        )?;
        let x = ctx.conv_norm_relu(&node.join("conv2"), &[x], f[i - 1], 3, 1, Norm::Batch)?;
        grid[i - 1][j] = Some(ctx.arena.keep(mark, x)?);
    }
    let top = grid[0][LEVELS - 1].ok_or(Error::Layout)?;
    let mark = ctx.arena.mark();
    let up = bilinear(&mut ctx.arena, top, 2 * top.h, 2 * top.w)?;
    let logits = ctx.conv(&p.join("classifier"), &[up], cfg.classes, 3, 1, true)?;
    ctx.arena.keep(mark, logits)
}
