//! The scheme's Conv (docs/int8-scheme.md, "Operators"): acc[o] = bias[o] + Σ x·w over the
//! channel concatenation of the inputs, where the padding reads the fill `zero[0]`, in i32;
//! then (m, t) per output channel and the caller's output rule (int8 with zero point and
//! optional ReLU, Q3.12 or Q16.16).
//!
//! The fill is folded once per output channel: base[o] = bias[o] + fill·Σw[o], after which
//! each tap inside the map adds (x − fill)·w. That is the same integer as the definition
//! (each padded tap contributes fill·w, each inside tap x·w); sums wrap modulo 2^32, so the
//! result is the definition's whenever the exporter's no-overflow proof holds, and defined
//! (never a panic) when a file breaks it.

use super::Requant;
use crate::Error;
use crate::file::Tensor;
use crate::int8::arena::{Elem, QArena, QMap, view};
use crate::name::Name;
use crate::ops::conv::out_side;

/// One conv layer's integers: weights [cout, cin, k, k], I32 bias [cout] and requant
/// [cout, 2], the padding fill (the input's zero point).
pub struct ConvParams<'t> {
    pub weight: &'t [i8],
    pub bias: Tensor<'t>,
    pub requant: Tensor<'t>,
    pub cout: usize,
    pub cin: usize,
    pub k: usize,
    pub fill: i32,
}

impl ConvParams<'_> {
    /// Output channel `o`'s (m, t).
    pub fn requant(&self, o: usize) -> Result<Requant, Error> {
        let (m, t) = (self.requant.i32_at(2 * o)?, self.requant.i32_at(2 * o + 1)?);
        Requant::new(m, t).ok_or(Error::QuantParam {
            name: Name::from(self.requant.name),
        })
    }

    /// bias[o] + fill·Σw[o] (wrapping).
    fn base(&self, o: usize) -> Result<i32, Error> {
        let n = self.cin * self.k * self.k;
        let w = self.weight.get(o * n..(o + 1) * n).ok_or(Error::Layout)?;
        let sum = w.iter().fold(0i32, |s, &w| s.wrapping_add(i32::from(w)));
        Ok(self
            .bias
            .i32_at(o)?
            .wrapping_add(self.fill.wrapping_mul(sum)))
    }
}

/// Output channels computed together (each input row is read once per block).
const BLOCK: usize = 8;

/// `p` over the concatenation of `inputs` (equal sizes, Σc = cin) with `stride`; each
/// output value is `out(requant(acc, m[o], t[o]))`. Accumulator rows live above the output.
pub fn conv<T: Elem>(
    arena: &mut QArena,
    inputs: &[QMap<i8>],
    p: &ConvParams,
    stride: usize,
    out: impl Fn(i64) -> T,
) -> Result<QMap<T>, Error> {
    let first = inputs.first().ok_or(Error::Layout)?;
    let (h, w, k) = (first.h, first.w, p.k);
    let given: usize = inputs.iter().map(|m| m.c).sum();
    if k == 0
        || stride == 0
        || given != p.cin
        || p.weight.len() != p.cout * p.cin * k * k
        || inputs.iter().any(|m| !m.same_size(first))
        || h + 2 * (k / 2) < k
        || w + 2 * (k / 2) < k
    {
        return Err(Error::Layout);
    }
    let (ho, wo) = (out_side(h, k, stride), out_side(w, k, stride));
    let dst_map = arena.alloc::<T>(p.cout, ho, wo)?;
    let block = BLOCK.min(p.cout).max(1);
    let tmp = arena.alloc::<i32>(1, block, wo)?;
    if arena.planning() {
        arena.release(tmp.off);
        return Ok(dst_map);
    }
    let (lo, dst, acc) = arena.io2(dst_map, tmp)?;
    let g = Geometry {
        w,
        wo,
        k,
        stride,
        fill: p.fill,
    };
    let wlen = p.cin * k * k;
    for o0 in (0..p.cout).step_by(block) {
        let n = block.min(p.cout - o0);
        let mut base = [0i32; BLOCK];
        let mut rq = [None; BLOCK];
        for j in 0..n {
            base[j] = p.base(o0 + j)?;
            rq[j] = Some(p.requant(o0 + j)?);
        }
        for oy in 0..ho {
            for (a, &b) in acc.chunks_exact_mut(wo).zip(&base).take(n) {
                a.fill(b);
            }
            let mut ci = 0;
            for m in inputs {
                for plane in view(lo, *m)?.chunks_exact(m.plane().max(1)) {
                    for ky in 0..k {
                        let Some(iy) = (oy * stride + ky).checked_sub(k / 2).filter(|&y| y < h)
                        else {
                            continue;
                        };
                        let row = plane.get(iy * w..(iy + 1) * w).ok_or(Error::Layout)?;
                        for (j, a) in acc.chunks_exact_mut(wo).take(n).enumerate() {
                            let at = (o0 + j) * wlen + (ci * k + ky) * k;
                            let taps = p.weight.get(at..at + k).ok_or(Error::Layout)?;
                            accumulate_row(a, row, taps, &g);
                        }
                    }
                    ci += 1;
                }
            }
            for (j, a) in acc.chunks_exact(wo).take(n).enumerate() {
                let Some(q) = rq[j] else {
                    return Err(Error::Layout);
                };
                let at = ((o0 + j) * ho + oy) * wo;
                let row = dst.get_mut(at..at + wo).ok_or(Error::Layout)?;
                for (d, &a) in row.iter_mut().zip(a) {
                    *d = out(q.apply(a));
                }
            }
        }
    }
    arena.release(tmp.off);
    Ok(dst_map)
}

/// Sizes of one input row → output row pass.
struct Geometry {
    w: usize,
    wo: usize,
    k: usize,
    stride: usize,
    fill: i32,
}

/// acc[ox] += Σ_kx (row[ox·s + kx − p] − fill) · taps[kx] over the taps inside the row.
fn accumulate_row(acc: &mut [i32], row: &[i8], taps: &[i8], g: &Geometry) {
    let p = g.k / 2;
    for (kx, &wv) in taps.iter().enumerate() {
        let wv = i32::from(wv);
        if wv == 0 {
            continue;
        }
        let x_lo = (p.saturating_sub(kx)).div_ceil(g.stride);
        let x_hi = ((g.w + p).saturating_sub(kx)).div_ceil(g.stride).min(g.wo);
        if x_lo >= x_hi {
            continue;
        }
        let start = x_lo * g.stride + kx - p;
        let (Some(dst), Some(src)) = (acc.get_mut(x_lo..x_hi), row.get(start..)) else {
            continue;
        };
        // |x − fill| ≤ 255 and |w| ≤ 127, so the product fits i16 exactly (32385): 16-bit
        // multiplies vectorise on every x86-64 and aarch64, 32-bit ones need SSE4.1.
        let (fill, wv) = (g.fill as i16, wv as i16);
        let term = |x: i8| i32::from((i16::from(x).wrapping_sub(fill)).wrapping_mul(wv));
        if g.stride == 1 {
            for (a, &x) in dst.iter_mut().zip(src) {
                *a = a.wrapping_add(term(x));
            }
        } else {
            for (a, &x) in dst.iter_mut().zip(src.iter().step_by(g.stride)) {
                *a = a.wrapping_add(term(x));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::Shape;
    use crate::file::DType;
    use crate::int8::ops::testing::Rng;
    use std::vec::Vec;

    /// An I32 tensor over `bytes`.
    pub(crate) fn i32_tensor<'a>(bytes: &'a [u8], dims: &[usize]) -> Tensor<'a> {
        Tensor {
            name: "t",
            dtype: DType::I32,
            shape: Shape::new(dims),
            data: bytes,
        }
    }

    pub(crate) fn le(values: &[i32]) -> Vec<u8> {
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    /// The scheme's definition, one output value at a time: the padded input reads `fill`,
    /// the sum in i64, requant as an exact i128 rounding, then the int8 rule.
    #[allow(clippy::too_many_arguments)]
    fn naive(
        x: &[i8],
        [c, h, w]: [usize; 3],
        wt: &[i8],
        bias: &[i32],
        mt: &[i32],
        (cout, k, s, fill): (usize, usize, usize, i32),
        (z_out, lo): (i32, i32),
    ) -> Vec<i8> {
        let (ho, wo) = (out_side(h, k, s), out_side(w, k, s));
        let p = (k / 2) as i64;
        let mut out = Vec::new();
        for o in 0..cout {
            for oy in 0..ho {
                for ox in 0..wo {
                    let mut acc = bias[o] as i64;
                    for ci in 0..c {
                        for ky in 0..k {
                            for kx in 0..k {
                                let iy = (oy * s + ky) as i64 - p;
                                let ix = (ox * s + kx) as i64 - p;
                                let inside = iy >= 0 && ix >= 0 && iy < h as i64 && ix < w as i64;
                                let v = if inside {
                                    x[(ci * h + iy as usize) * w + ix as usize] as i64
                                } else {
                                    fill as i64
                                };
                                acc += v * wt[((o * c + ci) * k + ky) * k + kx] as i64;
                            }
                        }
                    }
                    let (m, t) = (mt[2 * o] as i128, mt[2 * o + 1] as u32);
                    let r = ((acc as i128 * m + (1i128 << (t - 1))) >> t) as i64;
                    out.push((r + z_out as i64).clamp(lo as i64, 127) as i8);
                }
            }
        }
        out
    }

    #[test]
    fn matches_the_definition_on_random_shapes_fills_and_kernels() {
        let mut rng = Rng::new(7);
        for case in 0..300 {
            let (k, s) = [(1, 1), (3, 1), (3, 2), (7, 2), (7, 1), (1, 2)][case % 6];
            let h = rng.range(1, 9) as usize;
            let w = rng.range(1, 11) as usize;
            if h + 2 * (k / 2) < k || w + 2 * (k / 2) < k {
                continue;
            }
            let parts: Vec<usize> = (0..rng.range(1, 3))
                .map(|_| rng.range(1, 3) as usize)
                .collect();
            let c: usize = parts.iter().sum();
            let cout = rng.range(1, 11) as usize;
            let fill = [-128, 127, 0, rng.range(-128, 127)][rng.below(4) as usize] as i32;
            let x: Vec<i8> = (0..c * h * w).map(|_| rng.i8_edgy(fill)).collect();
            let wt: Vec<i8> = (0..cout * c * k * k)
                .map(|_| match rng.below(6) {
                    0 => -127,
                    1 => 127,
                    2 => 0,
                    _ => rng.range(-127, 127) as i8,
                })
                .collect();
            let bias: Vec<i32> = (0..cout)
                .map(|_| rng.range(-100_000, 100_000) as i32)
                .collect();
            // Shifts from "almost everything saturates" to "fine steps".
            let mt: Vec<i32> = (0..cout)
                .flat_map(|_| {
                    [
                        rng.range(1 << 30, (1 << 31) - 1) as i32,
                        rng.range(20, 44) as i32,
                    ]
                })
                .collect();
            let z_out = [-128, 127, 0, rng.range(-128, 127)][rng.below(4) as usize] as i32;
            let relu = rng.below(2) == 0;
            let lo = if relu { z_out } else { -128 };

            let mut buf = std::vec![0.0f32; 4096];
            let mut arena = QArena::new(&mut buf);
            let mut maps = Vec::new();
            let mut at = 0;
            for &pc in &parts {
                let m = arena.alloc::<i8>(pc, h, w).unwrap();
                arena
                    .get_mut(m)
                    .unwrap()
                    .copy_from_slice(&x[at..at + pc * h * w]);
                at += pc * h * w;
                maps.push(m);
            }
            let (b, r) = (le(&bias), le(&mt));
            let params = ConvParams {
                weight: &wt,
                bias: i32_tensor(&b, &[cout]),
                requant: i32_tensor(&r, &[cout, 2]),
                cout,
                cin: c,
                k,
                fill,
            };
            let mark = arena.mark();
            let out = conv(&mut arena, &maps, &params, s, |v| {
                v.saturating_add(z_out.into()).clamp(lo.into(), 127) as i8
            })
            .unwrap();
            assert_eq!(arena.high_water(), {
                let mut plan = QArena::planner();
                for &pc in &parts {
                    plan.alloc::<i8>(pc, h, w).unwrap();
                }
                conv(&mut plan, &maps, &params, s, |_| 0i8).unwrap();
                plan.high_water()
            });
            assert_eq!(out.off, mark);
            let want = naive(
                &x,
                [c, h, w],
                &wt,
                &bias,
                &mt,
                (cout, k, s, fill),
                (z_out, lo),
            );
            assert_eq!(
                arena.get(out).unwrap(),
                &want[..],
                "case {case} k {k} s {s} {h}x{w}"
            );
        }
    }

    #[test]
    fn refuses_a_bad_multiplier_and_a_shape_mismatch() {
        let mut buf = [0.0f32; 64];
        let mut arena = QArena::new(&mut buf);
        let x = arena.filled::<i8>(2, 2, 2, 3).unwrap();
        let (b, r) = (le(&[0]), le(&[(1 << 30) - 1, 8]));
        let wt = [1i8; 2];
        let mut p = ConvParams {
            weight: &wt,
            bias: i32_tensor(&b, &[1]),
            requant: i32_tensor(&r, &[1, 2]),
            cout: 1,
            cin: 2,
            k: 1,
            fill: 0,
        };
        let e = conv(&mut arena, &[x], &p, 1, |v| v as i32);
        assert_eq!(
            e,
            Err(Error::QuantParam {
                name: Name::from("t")
            })
        );
        p.cin = 3;
        assert_eq!(
            conv(&mut arena, &[x], &p, 1, |v| v as i32),
            Err(Error::Layout)
        );
    }
}
