//! The densely connected skip-connection decoder (SNE-RoadSeg's, decision 4; trainer
//! `model/decoder.rs`), generated from the level list: node x_{i,j} = ConvBlock_i(concat[
//! x_{i,0}, …, x_{i,j−1}, Up(x_{i+1,j−1})]), then ×2 and a plain 3×3 conv to the logits.

use crate::Error;
use crate::arena::Map;
use crate::config::{Config, Norm};
use crate::name::Name;
use crate::net::blocks::Ctx;
use crate::net::ffa::LEVELS;
use crate::ops::resize::{bilinear, bilinear_rows};

/// The nodes (i, j), j ≥ 1, i + j ≤ 5, column by column, finest level first: the k-th pair's
/// weights are `decoder.nodes.<k>`.
pub fn node_order() -> impl Iterator<Item = (usize, usize)> {
    (1..LEVELS).flat_map(|j| (1..=LEVELS - j).map(move |i| (i, j)))
}

/// Logits [classes, H, W] of the padded input from the fused maps F^F_1..5.
pub fn logits(ctx: &mut Ctx, cfg: &Config, fused: [Map<f32>; LEVELS]) -> Result<Map<f32>, Error> {
    let f = cfg.level_channels();
    let p = Name::from("decoder");
    // grid[i − 1][j] = x_{i,j}
    let mut grid = [[None::<Map<f32>>; LEVELS]; LEVELS];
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
    classifier(ctx, cfg, &p.join("classifier"), top)
}

/// Output rows computed per band of the full-resolution classifier: the ×2 upsampled x_{1,4}
/// (as many channels as level 1, at the input's size) never exists whole.
const BAND: usize = 32;

/// The plain 3×3 conv to the logits over Up(x_{1,4}), band by band: each band's input rows
/// carry one halo row on each side (the true image border keeps its zero padding), and the
/// halo's output rows are dropped, so every logit is the full-map computation's.
fn classifier(ctx: &mut Ctx, cfg: &Config, name: &Name, top: Map<f32>) -> Result<Map<f32>, Error> {
    let (h, w) = (2 * top.h, 2 * top.w);
    let logits = ctx.arena.alloc::<f32>(cfg.classes, h, w)?;
    let mark = ctx.arena.mark();
    for start in (0..h).step_by(BAND) {
        let end = (start + BAND).min(h);
        let (a, b) = (start.saturating_sub(1), (end + 1).min(h));
        let up = bilinear_rows(&mut ctx.arena, top, h, w, a..b)?;
        let band = ctx.conv(name, &[up], cfg.classes, 3, 1, true)?;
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
    Ok(logits)
}
