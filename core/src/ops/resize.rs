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
        // Not a `zip` of the two chunk iterators: its constructor, not always inlined,
        // divides by their chunk sizes and so keeps a panic path.
        let mut planes = dst.chunks_exact_mut((n * w).max(1));
        for i in src.chunks_exact(x.plane().max(1)) {
            let Some(o) = planes.next() else { break };
            for (r, oy) in rows.clone().enumerate() {
                let (y0, y1, wy) = source(oy, x.h, h);
                let row = |y: usize| i.get(y * x.w..(y + 1) * x.w).ok_or(Error::LAYOUT);
                let (row0, row1) = (row(y0)?, row(y1)?);
                let out = o.get_mut(r * w..(r + 1) * w).ok_or(Error::LAYOUT)?;
                for (ox, o) in out.iter_mut().enumerate() {
                    let (x0, x1, wx) = source(ox, x.w, w);
                    let at = |row: &[f32], x: usize| row.get(x).copied().ok_or(Error::LAYOUT);
                    let (a, b) = (at(row0, x0)?, at(row0, x1)?);
                    let (c, d) = (at(row1, x0)?, at(row1, x1)?);
                    *o = a * (1.0 - wx) * (1.0 - wy)
                        + b * wx * (1.0 - wy)
                        + c * (1.0 - wx) * wy
                        + d * wx * wy;
                }
            }
        }
        Ok(())
    })?;
    Ok(out)
}
