//! Pooling as the trainer uses it: ResNet's 3×3/2 max pool, RAFT-Stereo's 3×3/2 average pool
//! that counts its zero padding, and the correlation pyramid's pairwise mean along x.

use crate::Error;
use crate::arena::{Arena, Elem, Map, view};
use crate::exec::in_parts;
use crate::ops::conv::out_side;

/// 3×3 windows, stride 2, padding 1: `fold` over each window's inside cells from `init`,
/// then `finish`; planes shared between the workers. The f32 pools below and the int8 path's
/// (`int8::ops::pool`) are this one walk.
pub fn pool3x3s2<T: Elem, U: Elem>(
    arena: &mut Arena,
    x: Map<T>,
    init: U,
    fold: impl Fn(U, T) -> U + Sync,
    finish: impl Fn(U) -> U + Sync,
) -> Result<Map<U>, Error> {
    let (ho, wo) = (out_side(x.h, 3, 2), out_side(x.w, 3, 2));
    let out = arena.alloc::<U>(x.c, ho, wo)?;
    if arena.planning() || x.is_empty() {
        return Ok(out);
    }
    let exec = arena.executor();
    let (lo, dst) = arena.io(out)?;
    let src = view(lo, x)?;
    in_parts(exec, (dst, src), (ho * wo, x.plane()), &|_, dst, src| {
        for (i, o) in src
            .chunks_exact(x.plane().max(1))
            .zip(dst.chunks_exact_mut((ho * wo).max(1)))
        {
            for oy in 0..ho {
                for ox in 0..wo {
                    let mut acc = init;
                    for iy in (2 * oy).saturating_sub(1)..(2 * oy + 2).min(x.h) {
                        let row = i.get(iy * x.w..(iy + 1) * x.w).ok_or(Error::LAYOUT)?;
                        let cols = (2 * ox).saturating_sub(1)..(2 * ox + 2).min(x.w);
                        for &v in row.get(cols).ok_or(Error::LAYOUT)? {
                            acc = fold(acc, v);
                        }
                    }
                    *o.get_mut(oy * wo + ox).ok_or(Error::LAYOUT)? = finish(acc);
                }
            }
        }
        Ok(())
    })?;
    Ok(out)
}

/// Max over the inside cells (the padding is −∞).
pub fn max_pool_3x3s2(arena: &mut Arena, x: Map<f32>) -> Result<Map<f32>, Error> {
    pool3x3s2(arena, x, f32::NEG_INFINITY, f32::max, |m| m)
}

/// The sum of the inside cells / 9 (the padding counts as zero cells, PyTorch's
/// count_include_pad).
pub fn avg_pool_3x3s2(arena: &mut Arena, x: Map<f32>) -> Result<Map<f32>, Error> {
    pool3x3s2(arena, x, 0.0, |s, v| s + v, |s| s / 9.0)
}

/// Rows of `x` ([rows, w] viewed as c·h rows) halved along x: the mean of each column pair, an
/// odd last column dropped.
pub fn halve_width(arena: &mut Arena, x: Map<f32>) -> Result<Map<f32>, Error> {
    let wo = x.w / 2;
    let out = arena.alloc::<f32>(x.c, x.h, wo)?;
    if arena.planning() || wo == 0 {
        return Ok(out);
    }
    let exec = arena.executor();
    let (lo, dst) = arena.io(out)?;
    let src = view(lo, x)?;
    // Rows shared between the workers.
    in_parts(exec, (dst, src), (wo, x.w), &|_, dst, src| {
        for (i, o) in src
            .chunks_exact(x.w.max(1))
            .zip(dst.chunks_exact_mut(wo.max(1)))
        {
            for (o, &[a, b]) in o.iter_mut().zip(i.as_chunks::<2>().0) {
                *o = (a + b) / 2.0;
            }
        }
        Ok(())
    })?;
    Ok(out)
}
