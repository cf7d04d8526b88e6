//! Convex upsampling in integers (twin of `net/upsample.rs`): per low-resolution pixel and
//! sub-pixel, the softmax over the 9 int8 logits from the exp table, the weighted sum of
//! f·F over the zero-padded 3×3 neighbourhood in i64, and −div_round(num, den): positive
//! disparity, Q16.16, at full resolution.

use crate::Error;
use crate::arena::{Arena, Map, view};
use crate::int8::ops::div_round;
use crate::int8::ops::table::ExpTable;

/// D [1, f·h, f·w] from the field F [1, h, w] and the logits [9·f², h, w] (channel k·f² + s:
/// neighbour k, row-major over the 3×3 neighbourhood, of sub-pixel s = i·f + j), saturated to
/// i32.
pub fn disparity(
    arena: &mut Arena,
    flow: Map<i32>,
    mask: Map<i8>,
    f: usize,
    exp: &ExpTable,
) -> Result<Map<i32>, Error> {
    let (h, w) = (flow.h, flow.w);
    if mask.c != 9 * f * f || !mask.same_size(&flow) || flow.c != 1 {
        return Err(Error::Layout);
    }
    let out = arena.alloc::<i32>(1, f * h, f * w)?;
    if arena.planning() {
        return Ok(out);
    }
    let (lo, dst) = arena.io(out)?;
    let (flow, mask) = (view(lo, flow)?, view(lo, mask)?);
    let plane = h * w;
    let scale = f as i64;
    for y in 0..h {
        for x in 0..w {
            let p = y * w + x;
            let mut nb = [0i64; 9];
            for (k, v) in nb.iter_mut().enumerate() {
                let (yy, xx) = ((y + k / 3).wrapping_sub(1), (x + k % 3).wrapping_sub(1));
                if yy < h && xx < w {
                    *v = scale * i64::from(flow.get(yy * w + xx).copied().unwrap_or(0));
                }
            }
            for s in 0..f * f {
                let mut logits = [0i8; 9];
                for (k, l) in logits.iter_mut().enumerate() {
                    *l = mask
                        .get((k * f * f + s) * plane + p)
                        .copied()
                        .ok_or(Error::Layout)?;
                }
                let mx = logits.iter().copied().max().unwrap_or(0);
                let (mut num, mut den) = (0i64, 0i64);
                for (&l, &v) in logits.iter().zip(&nb) {
                    let e = exp.get((i16::from(mx) - i16::from(l)) as u8);
                    num += e * v;
                    den += e;
                }
                let (i, j) = (s / f, s % f);
                let at = (y * f + i) * f * w + x * f + j;
                let d = div_round(num, den).saturating_neg();
                *dst.get_mut(at).ok_or(Error::Layout)? =
                    d.clamp(i32::MIN.into(), i32::MAX.into()) as i32;
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::int8::ALIGN;
    use crate::int8::ops::table::EXP_ENTRIES;
    use crate::int8::ops::testing::Rng;
    use std::vec::Vec;

    #[test]
    fn matches_the_definition_at_borders_ties_and_extremes() {
        let mut rng = Rng::new(61);
        for case in 0..150 {
            let f = [1, 2, 4, 8][rng.below(4) as usize];
            let (h, w) = (rng.range(1, 4) as usize, rng.range(1, 5) as usize);
            let s = rng.range(1, 400) as f64 / 1000.0;
            let e: [i32; EXP_ENTRIES] =
                core::array::from_fn(|i| (65536.0 * (-(i as f64) * s).exp()).round() as i32);
            let exp = ExpTable::new(e).unwrap();
            let field: Vec<i32> = (0..h * w)
                .map(|_| match rng.below(5) {
                    0 => i32::MIN,
                    1 => i32::MAX,
                    _ => rng.range(-(64 << 16), 64 << 16) as i32,
                })
                .collect();
            let logits: Vec<i8> = (0..9 * f * f * h * w)
                .map(|_| match rng.below(3) {
                    0 => [-128, 127, 5][rng.below(3) as usize],
                    _ => rng.u64() as i8,
                })
                .collect();
            let mut buf = std::vec![0.0f32; 16384];
            let mut arena = Arena::new(&mut buf, ALIGN);
            let fl = arena.put::<i32>((1, h, w), &field);
            let m = arena.put::<i8>((9 * f * f, h, w), &logits);
            let out = disparity(&mut arena, fl, m, f, &exp).unwrap();
            let got = arena.get(out).unwrap();
            for y in 0..h {
                for x in 0..w {
                    for i in 0..f {
                        for j in 0..f {
                            let sub = i * f + j;
                            let xs: Vec<i64> = (0..9)
                                .map(|k| logits[((k * f * f + sub) * h + y) * w + x] as i64)
                                .collect();
                            let mx = *xs.iter().max().unwrap();
                            let (mut num, mut den) = (0i128, 0i128);
                            for k in 0..9 {
                                let (yy, xx) =
                                    (y as i64 + k as i64 / 3 - 1, x as i64 + k as i64 % 3 - 1);
                                let fk =
                                    if yy >= 0 && xx >= 0 && (yy as usize) < h && (xx as usize) < w
                                    {
                                        field[yy as usize * w + xx as usize] as i128
                                    } else {
                                        0
                                    };
                                let ek = e[(mx - xs[k]) as usize] as i128;
                                num += ek * f as i128 * fk;
                                den += ek;
                            }
                            // div_round, then the sign and i32 saturation.
                            let q = (2 * num.abs() + den) / (2 * den) * num.signum();
                            let want = (-q).clamp(i32::MIN as i128, i32::MAX as i128) as i32;
                            let at = (y * f + i) * f * w + x * f + j;
                            assert_eq!(got[at], want, "case {case} f {f} ({y},{x}) sub {sub}");
                        }
                    }
                }
            }
        }
    }
}
