//! Bilinear resizing with aligned corners (the trainer's `interpolate`, align_corners = true),
//! which hands GRU states between levels and upsamples the decoder.

use crate::Error;
use crate::arena::{Arena, Map, view};
use crate::exec::in_parts;

/// Source indices and weight of output index `o` over `n_in` samples, computed in f64 as
/// burn-flex does (ratio (n_in − 1)/(n_out − 1), weight rounded to f32 once).
fn source(o: usize, n_in: usize, n_out: usize) -> (usize, usize, f32) {
    let ratio = (n_in as f64 - 1.0) / (n_out.max(1) - 1).max(1) as f64;
    let pos = o as f64 * ratio;
    let i0 = (libm::floor(pos).max(0.0) as usize).min(n_in - 1);
    let i1 = (i0 + 1).min(n_in - 1);
    (i0, i1, (pos - i0 as f64).max(0.0) as f32)
}

/// Output columns whose sources are computed together (a table on the stack: 1.5 KiB).
pub const COLUMN_BLOCK: usize = 64;

/// `x` resized to h × w.
pub fn bilinear(arena: &mut Arena, x: Map<f32>, h: usize, w: usize) -> Result<Map<f32>, Error> {
    bilinear_rows(arena, x, h, w, 0..h)
}

/// Rows `rows` of `x` resized to h × w, as a map of `rows.len()` rows (so a consumer can work
/// through a large output band by band).
pub fn bilinear_rows(
    arena: &mut Arena,
    x: Map<f32>,
    h: usize,
    w: usize,
    rows: core::ops::Range<usize>,
) -> Result<Map<f32>, Error> {
    if x.h == 0 || x.w == 0 || rows.end > h || rows.start > rows.end {
        return Err(Error::LAYOUT);
    }
    let n = rows.end - rows.start;
    let out = arena.alloc::<f32>(x.c, n, w)?;
    if arena.planning() {
        return Ok(out);
    }
    let exec = arena.executor();
    let (lo, dst) = arena.io(out)?;
    let src = view(lo, x)?;
    // Channels shared between the workers, each plane resized on its own.
    in_parts(exec, (dst, src), (n * w, x.plane()), &|_, dst, src| {
        let sources = (|ox| source(ox, x.w, w), |oy| source(oy, x.h, h));
        by_column_blocks(
            (dst, src),
            (x.plane(), rows.clone(), w),
            sources,
            |i, ((y0, y1, wy), _), cols, out| {
                let row = |y: usize| i.get(y * x.w..(y + 1) * x.w).ok_or(Error::LAYOUT);
                let (row0, row1) = (row(y0)?, row(y1)?);
                for (o, &(x0, x1, wx)) in out.iter_mut().zip(cols) {
                    let at = |row: &[f32], x: usize| row.get(x).copied().ok_or(Error::LAYOUT);
                    let (a, b) = (at(row0, x0)?, at(row0, x1)?);
                    let (c, d) = (at(row1, x0)?, at(row1, x1)?);
                    *o = a * (1.0 - wx) * (1.0 - wy)
                        + b * wx * (1.0 - wy)
                        + c * (1.0 - wx) * wy
                        + d * wx * wy;
                }
                Ok(())
            },
        )
    })?;
    Ok(out)
}

/// The walk of both bilinear resizes (f32 and int8) over one worker's planes: for each block of
/// up to [`COLUMN_BLOCK`] output columns the columns' sources (`sources.0`, computed once for
/// every plane and row: an f64 floor or two divisions cost more per output than the
/// interpolation), then for every plane of `src` and output row `oy` of `rows`:
/// `f(plane, (sources.1(oy), fresh), the block's column sources, the block of dst's row)`,
/// `fresh` on the first row of each block and plane (what `f` kept from the row before is
/// of another plane or block).
pub fn by_column_blocks<S: Copy + Default, T, U>(
    (dst, src): (&mut [T], &[U]),
    (plane, rows, w): (usize, core::ops::Range<usize>, usize),
    sources: (impl Fn(usize) -> S, impl Fn(usize) -> S),
    mut f: impl FnMut(&[U], (S, bool), &[S], &mut [T]) -> Result<(), Error>,
) -> Result<(), Error> {
    let out_plane = rows.len() * w;
    let mut table = [S::default(); COLUMN_BLOCK];
    let mut first = 0;
    while first < w {
        let last = w.min(first + COLUMN_BLOCK);
        for (t, ox) in table.iter_mut().zip(first..last) {
            *t = sources.0(ox);
        }
        let cols = table.get(..last - first).ok_or(Error::LAYOUT)?;
        for p in 0..src.len() / plane.max(1) {
            let i = src.get(p * plane..(p + 1) * plane).ok_or(Error::LAYOUT)?;
            for (r, oy) in rows.clone().enumerate() {
                let at = p * out_plane + r * w;
                let out = dst.get_mut(at + first..at + last).ok_or(Error::LAYOUT)?;
                f(i, (sources.1(oy), r == 0), cols, out)?;
            }
        }
        first = last;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::exec::tests::Threads;
    use crate::exec::{Executor, Serial};
    use std::vec;
    use std::vec::Vec;

    /// The definition, one output at a time: both axes' sources from `source`, the four
    /// neighbours weighted in one fixed order.
    fn naive(x: &[f32], (c, h, w): (usize, usize, usize), (ho, wo): (usize, usize)) -> Vec<f32> {
        let mut out = Vec::new();
        for p in x.chunks_exact(h * w).take(c) {
            for oy in 0..ho {
                let (y0, y1, wy) = source(oy, h, ho);
                for ox in 0..wo {
                    let (x0, x1, wx) = source(ox, w, wo);
                    let v = |y: usize, x: usize| p[y * w + x];
                    out.push(
                        v(y0, x0) * (1.0 - wx) * (1.0 - wy)
                            + v(y0, x1) * wx * (1.0 - wy)
                            + v(y1, x0) * (1.0 - wx) * wy
                            + v(y1, x1) * wx * wy,
                    );
                }
            }
        }
        out
    }

    /// Up and down, odd sides, a single row or column, outputs wider than a column block,
    /// bands of rows, on one, two and three workers: the definition's values bit for bit.
    #[test]
    fn matches_the_definition_for_every_size_band_and_worker_count() {
        let cases = [
            ((3, 5, 7), (9, 13)),
            ((2, 24, 80), (48, 160)),
            ((1, 1, 1), (4, 3)),
            ((4, 9, 150), (5, 70)),
            ((2, 7, 33), (7, 2 * COLUMN_BLOCK + 5)),
            ((9, 48, 160), (24, 80)),
            ((40, 24, 30), (48, 60)),
        ];
        for ((c, h, w), (ho, wo)) in cases {
            let x: Vec<f32> = (0..c * h * w)
                .map(|i| ((i * 7919 % 29) as f32 - 14.0) * 0.37)
                .collect();
            let want = naive(&x, (c, h, w), (ho, wo));
            for rows in [0..ho, ho / 3..ho, 0..ho.div_ceil(2)] {
                for exec in [&Serial as &dyn Executor, &Threads(2), &Threads(3)] {
                    let n = rows.len();
                    let mut buf = vec![0.0f32; c * (h * w + n * wo) + 64];
                    let mut arena = Arena::new(&mut buf, 4).with_executor(exec);
                    let m = arena.put::<f32>((c, h, w), &x);
                    let out = bilinear_rows(&mut arena, m, ho, wo, rows.clone()).unwrap();
                    let got = arena.get(out).unwrap();
                    let want: Vec<f32> = want
                        .chunks_exact(ho * wo)
                        .flat_map(|p| &p[rows.start * wo..rows.end * wo])
                        .copied()
                        .collect();
                    assert_eq!(got.len(), want.len());
                    for (i, (g, v)) in got.iter().zip(&want).enumerate() {
                        assert_eq!(
                            g.to_bits(),
                            v.to_bits(),
                            "{c}x{h}x{w} -> {ho}x{wo} rows {rows:?}, {} workers, element {i}",
                            exec.workers()
                        );
                    }
                }
            }
        }
    }
}
