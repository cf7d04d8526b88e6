//! Bilinear resizing with aligned corners in integers (int8 decoder maps, i16 GRU states):
//! per axis the source pair and a Q15 weight from [`axis`], the value
//! `rshr(a·(2^15 − w) + b·w, 15)`, along x first, then along y. Same type and scale out.
//!
//! The values are int8 or i16, so every sum lies within ±2^30 and the arithmetic is i32's
//! (vector lanes on every target). Each source row's x pass is computed once per block of
//! columns and kept while the output rows that read it follow one another ([`XRows`]): an
//! upsampling by 2 reads each twice.

use crate::Error;
use crate::arena::{Arena, Map, view};
use crate::exec::in_parts;
use crate::int8::ops::Int;
use crate::ops::resize::{COLUMN_BLOCK, by_column_blocks};

/// Fraction bits of the interpolation weight.
pub const F: u32 = 15;

/// Output index `d` of `n_out` over `n_in` samples: (i0, i1, w) with n = d·(in − 1),
/// i0 = n / (out − 1), w = ((n % (out − 1))·2^15 + (out − 1)/2) / (out − 1),
/// i1 = min(i0 + 1, in − 1); for out = 1: (0, min(1, in − 1), 0).
pub const fn axis(d: usize, n_in: usize, n_out: usize) -> (usize, usize, i64) {
    let last = n_in.saturating_sub(1);
    if n_out <= 1 {
        let i1 = if last < 1 { last } else { 1 };
        return (0, i1, 0);
    }
    let den = n_out - 1;
    let n = d * last;
    let i0 = n / den;
    let w = (((n % den) << F) + den / 2) / den;
    let i1 = if i0 + 1 < last { i0 + 1 } else { last };
    let i0 = if i0 < last { i0 } else { last };
    (i0, i1, w as i64)
}

/// `rshr(a·(2^15 − w) + b·w, 15)` for a, b in i16's range and 0 ≤ w < 2^15: |sum| ≤ 2^30,
/// so i32 holds it exactly (wrapping ops: no overflow check to pay for, none possible).
fn lerp(a: i32, b: i32, w: i32) -> i32 {
    let v = a.wrapping_mul((1 << F) - w).wrapping_add(b.wrapping_mul(w));
    (v >> F) + ((v >> (F - 1)) & 1)
}

/// The x pass of the (at most) two source rows the current output row reads, for one block
/// of columns: each slot holds the row whose index it is keyed with.
struct XRows {
    key: [Option<usize>; 2],
    row: [[i32; COLUMN_BLOCK]; 2],
}

impl XRows {
    const fn new() -> Self {
        Self {
            key: [None; 2],
            row: [[0; COLUMN_BLOCK]; 2],
        }
    }

    /// The slot of source row `y`, computed into the slot `keep` does not hold if absent.
    fn slot<T: Int + Into<i16>>(
        &mut self,
        (plane, w_in): (&[T], usize),
        y: usize,
        keep: Option<usize>,
        cols: &[(usize, usize, i64)],
    ) -> Result<usize, Error> {
        if let Some(s) = self.key.iter().position(|&k| k == Some(y)) {
            return Ok(s);
        }
        let s = usize::from(keep.is_some() && self.key[0] == keep);
        let src = plane.get(y * w_in..(y + 1) * w_in).ok_or(Error::LAYOUT)?;
        let cell = |x: usize| {
            src.get(x)
                .map(|&v| i32::from(Into::<i16>::into(v)))
                .ok_or(Error::LAYOUT)
        };
        let dst = self.row.get_mut(s).ok_or(Error::LAYOUT)?;
        for (d, &(x0, x1, wx)) in dst.iter_mut().zip(cols) {
            *d = lerp(cell(x0)?, cell(x1)?, wx as i32);
        }
        if let Some(k) = self.key.get_mut(s) {
            *k = Some(y);
        }
        Ok(s)
    }
}

/// `x` resized to h × w.
pub fn bilinear<T: Int + Into<i16>>(
    arena: &mut Arena,
    x: Map<T>,
    h: usize,
    w: usize,
) -> Result<Map<T>, Error> {
    bilinear_rows(arena, x, h, w, 0..h)
}

/// Rows `rows` of `x` resized to h × w, as a map of `rows.len()` rows. Each output value is
/// the y-interpolation of two x-interpolated (and rounded) input rows, which is what the
/// full x pass followed by the y pass gives.
pub fn bilinear_rows<T: Int + Into<i16>>(
    arena: &mut Arena,
    x: Map<T>,
    h: usize,
    w: usize,
    rows: core::ops::Range<usize>,
) -> Result<Map<T>, Error> {
    if x.h == 0 || x.w == 0 || rows.end > h || rows.start > rows.end {
        return Err(Error::LAYOUT);
    }
    let n = rows.end - rows.start;
    let out = arena.alloc::<T>(x.c, n, w)?;
    if arena.planning() || out.is_empty() {
        return Ok(out);
    }
    let exec = arena.executor();
    let (lo, dst) = arena.io(out)?;
    let src = view(lo, x)?;
    // Channels shared between the workers, each plane resized on its own.
    in_parts(exec, (dst, src), (n * w, x.plane()), &|_, dst, src| {
        let sources = (|ox| axis(ox, x.w, w), |oy| axis(oy, x.h, h));
        let mut xrows = XRows::new();
        by_column_blocks(
            (dst, src),
            (x.plane(), rows.clone(), w),
            sources,
            |i, ((y0, y1, wy), fresh), cols, out| {
                if fresh {
                    xrows.key = [None; 2];
                }
                let s0 = xrows.slot((i, x.w), y0, None, cols)?;
                let s1 = xrows.slot((i, x.w), y1, Some(y0), cols)?;
                let [top, bottom] = [s0, s1].map(|s| xrows.row.get(s));
                let (Some(top), Some(bottom)) = (top, bottom) else {
                    return Err(Error::LAYOUT);
                };
                for ((o, &t), &b) in out.iter_mut().zip(top).zip(bottom) {
                    *o = T::sat(lerp(t, b, wy as i32).into());
                }
                Ok(())
            },
        )
    })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::int8::ALIGN;
    use crate::int8::ops::testing::Rng;
    use std::vec::Vec;

    /// The scheme's axis formula, literally.
    fn axis_def(d: usize, n_in: usize, n_out: usize) -> (usize, usize, i64) {
        if n_out == 1 {
            return (0, 1.min(n_in - 1), 0);
        }
        let n = d * (n_in - 1);
        let i0 = n / (n_out - 1);
        let w = ((n % (n_out - 1)) * 32768 + (n_out - 1) / 2) / (n_out - 1);
        (i0, (i0 + 1).min(n_in - 1), w as i64)
    }

    /// The full x pass into a plane of the element type, then the y pass.
    fn naive(x: &[i64], (h, w): (usize, usize), (ho, wo): (usize, usize)) -> Vec<i64> {
        let r = |a: i64, b: i64, wt: i64| (a * (32768 - wt) + b * wt + 16384) >> 15;
        let mut tmp = std::vec![0; h * wo];
        for y in 0..h {
            for ox in 0..wo {
                let (x0, x1, wt) = axis_def(ox, w, wo);
                tmp[y * wo + ox] = r(x[y * w + x0], x[y * w + x1], wt);
            }
        }
        let mut out = std::vec![0; ho * wo];
        for oy in 0..ho {
            let (y0, y1, wt) = axis_def(oy, h, ho);
            for ox in 0..wo {
                out[oy * wo + ox] = r(tmp[y0 * wo + ox], tmp[y1 * wo + ox], wt);
            }
        }
        out
    }

    fn check<T: Int + Into<i16>>(rng: &mut Rng, draw: impl Fn(&mut Rng) -> T) {
        for _ in 0..150 {
            let (c, h, w) = rng.dims([1, 2], [1, 7], [1, 7]);
            // A quarter of the outputs wider than one or two column blocks.
            let wide = rng.below(4) == 0;
            let block = crate::ops::resize::COLUMN_BLOCK as i64;
            let wo = match wide {
                true => rng.range(block - 1, 2 * block + 5),
                false => rng.range(1, 15),
            };
            let (ho, wo) = (rng.range(1, 15) as usize, wo as usize);
            let v: Vec<T> = (0..c * h * w).map(|_| draw(rng)).collect();
            let mut buf = std::vec![0.0f32; 8192];
            let mut arena = Arena::new(&mut buf, ALIGN);
            let x = arena.put::<T>((c, h, w), &v);
            let full = bilinear(&mut arena, x, ho, wo).unwrap();
            let a = rng.range(0, ho as i64 - 1) as usize;
            let b = rng.range(a as i64, ho as i64) as usize;
            let band = bilinear_rows(&mut arena, x, ho, wo, a..b).unwrap();
            let (full, band) = (arena.get(full).unwrap(), arena.get(band).unwrap());
            for ch in 0..c {
                let plane: Vec<i64> = v[ch * h * w..][..h * w].iter().map(|&v| v.into()).collect();
                let want = naive(&plane, (h, w), (ho, wo));
                let got: Vec<i64> = full[ch * ho * wo..][..ho * wo]
                    .iter()
                    .map(|&v| v.into())
                    .collect();
                assert_eq!(got, want, "{h}x{w} -> {ho}x{wo}");
                let got: Vec<i64> = band[ch * (b - a) * wo..][..(b - a) * wo]
                    .iter()
                    .map(|&v| v.into())
                    .collect();
                assert_eq!(got, want[a * wo..b * wo], "rows {a}..{b}");
            }
        }
    }

    #[test]
    fn matches_the_definition_for_i8_and_i16() {
        let mut rng = Rng::new(31);
        check::<i8>(&mut rng, |r| r.i8_edgy(0));
        check::<i16>(&mut rng, |r| r.i16_edgy());
    }

    #[test]
    fn axis_is_the_shared_formula() {
        for n_in in 1..20 {
            for n_out in 1..40 {
                for d in 0..n_out {
                    assert_eq!(axis(d, n_in, n_out), axis_def(d, n_in, n_out));
                }
            }
        }
        // ×2 of 3 samples: 0, 0.4, 0.8, 1.2, 1.6, 2 (in Q15, rounded).
        assert_eq!(axis(1, 3, 6), (0, 1, 13107));
        assert_eq!(axis(5, 3, 6), (2, 2, 0));
    }
}
