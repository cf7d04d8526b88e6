//! The correlation pyramid and its lookup in integers (the f32 one is `ops/corr.rs`): level 0 is
//! Σ_d f1·f2 (i32) of the symmetric matching features, level k the sums of column pairs of
//! level k − 1; the lookup interpolates at the Q16.16 field in i64 and requantises each level
//! with its own (m, t) of point `stereo.corr` (1/√D, 2^−k and the feature scales are in it).
//!
//! The pyramid is stored as one volume of prefix sums along x2 (wrapping i32): P[j] =
//! Σ_{i<j} c0[i], so level k column j = c_k[j] = P[(j+1)·2^k] − P[j·2^k], the sum of its 2^k
//! level-0 columns. Modulo 2^32 that is exactly the pairwise sums of the scheme, so the
//! integers are the same, and the levels above 0 take no memory.

use crate::Error;
use crate::arena::{Arena, Map, view};
use crate::arith;
use crate::config::{CorrConfig, MAX_CORR_LEVELS};
use crate::exec::in_parts;
use crate::int8::ops::eltwise::Point;

/// The prefix-sum volume: h·w rows (one per left pixel) of w + 1 columns.
pub struct Pyramid {
    volume: Map<i32>,
    /// Width of level k, 0 where the level is not built.
    widths: [usize; MAX_CORR_LEVELS],
    cfg: CorrConfig,
    h: usize,
    w: usize,
}

/// Level 0 = Σ_d f1(d, y, x1)·f2(d, y, x2) (wrapping i32) as prefix sums; level k (while the
/// previous width is at least 2, at most `cfg.levels`) has width ⌊w / 2^k⌋.
pub fn pyramid(
    arena: &mut Arena,
    fmap1: Map<i8>,
    fmap2: Map<i8>,
    cfg: &CorrConfig,
) -> Result<Pyramid, Error> {
    let (d, h, w) = (fmap1.c, fmap1.h, fmap1.w);
    if fmap2 != fmap1.at(fmap2.off) {
        return Err(Error::LAYOUT);
    }
    let mut widths = [0; MAX_CORR_LEVELS];
    for (k, width) in widths.iter_mut().enumerate().take(cfg.levels) {
        if k == 0 || w >> (k - 1) >= 2 {
            *width = w >> k;
        }
    }
    let cols = w + 1;
    let volume = arena.alloc::<i32>(1, h * w, cols)?;
    if !arena.planning() {
        let exec = arena.executor();
        let (lo, out) = arena.io(volume)?;
        let (f1, f2) = (view(lo, fmap1)?, view(lo, fmap2)?);
        // The feature rows y shared between the workers (rows y·w … of the volume).
        in_parts(exec, (out, &[(); 0]), (w * cols, 0), &|first, out, _| {
            out.fill(0);
            for (y, rows) in (first..).zip(out.chunks_exact_mut((w * cols).max(1))) {
                for c in 0..d {
                    let at = (c * h + y) * w;
                    let row2 = f2.get(at..at + w).ok_or(Error::LAYOUT)?;
                    let row1 = f1.get(at..at + w).ok_or(Error::LAYOUT)?;
                    for (x1, &a) in row1.iter().enumerate() {
                        let at = x1 * cols + 1;
                        let dst = rows.get_mut(at..at + w).ok_or(Error::LAYOUT)?;
                        let a = i32::from(a);
                        for (o, &b) in dst.iter_mut().zip(row2) {
                            *o = o.wrapping_add(a * i32::from(b));
                        }
                    }
                }
            }
            for row in out.chunks_exact_mut(cols.max(1)) {
                let mut sum = 0i32;
                for v in row.iter_mut() {
                    sum = sum.wrapping_add(*v);
                    *v = sum;
                }
            }
            Ok(())
        })?;
    }
    Ok(Pyramid {
        volume,
        widths,
        cfg: *cfg,
        h,
        w,
    })
}

impl Pyramid {
    /// Levels of the lookup (`cfg.levels`, built or not).
    pub fn levels(&self) -> usize {
        self.cfg.levels
    }
}

impl arith::Pyramid for Pyramid {
    fn shift_down(&mut self, by: usize) {
        self.volume.off -= by;
    }
}

/// [levels·(2r+1), h, w], channel k·(2r+1) + (δ + r): X = (x << 16) + F, x_k = X >> k,
/// i0 = x_k >> 16, f = x_k & 0xFFFF, v = c_k[i0+δ]·(2^16 − f) + c_k[i0+δ+1]·f (a column outside
/// the level is 0; a level not built is all 0), then level k's point.
pub fn lookup(
    arena: &mut Arena,
    pyramid: &Pyramid,
    flow: Map<i32>,
    points: &[Option<Point>; MAX_CORR_LEVELS],
) -> Result<Map<i8>, Error> {
    let (h, w, r) = (pyramid.h, pyramid.w, pyramid.cfg.radius);
    let taps = 2 * r + 1;
    let out = arena.alloc::<i8>(pyramid.cfg.channels(), h, w)?;
    if flow.len() != h * w {
        return Err(Error::LAYOUT);
    }
    if arena.planning() {
        return Ok(out);
    }
    let (lo, dst) = arena.io(out)?;
    let (flow, volume) = (view(lo, flow)?, view(lo, pyramid.volume)?);
    let (plane, cols) = (h * w, w + 1);
    for k in 0..pyramid.cfg.levels {
        let point = points.get(k).copied().flatten().ok_or(Error::LAYOUT)?;
        let wk = pyramid.widths.get(k).copied().unwrap_or(0) as i64;
        let outk = dst
            .get_mut(k * taps * plane..(k + 1) * taps * plane)
            .ok_or(Error::LAYOUT)?;
        for (p, &f) in flow.iter().enumerate() {
            let row = volume.get(p * cols..(p + 1) * cols).ok_or(Error::LAYOUT)?;
            let prefix = |j: i64| row.get((j << k) as usize).copied().unwrap_or(0);
            let column = |j: i64| -> i64 {
                match (0..wk).contains(&j) {
                    true => i64::from(prefix(j + 1).wrapping_sub(prefix(j))),
                    false => 0,
                }
            };
            let xk = ((((p % w.max(1)) as i64) << 16) + i64::from(f)) >> k;
            let (i0, frac) = (xk >> 16, xk & 0xFFFF);
            for t in 0..taps {
                let c = i0 + t as i64 - r as i64;
                let v = column(c) * ((1 << 16) - frac) + column(c + 1) * frac;
                if let Some(o) = outk.get_mut(t * plane + p) {
                    *o = point.apply_wide(v);
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::config::CorrImpl;
    use crate::int8::ALIGN;
    use crate::int8::ops::Requant;
    use crate::int8::ops::testing::cases;
    use std::vec::Vec;

    #[test]
    fn pyramid_and_lookup_match_the_definition() {
        cases(51, 120, |rng, case| {
            let (d, h, w) = rng.dims([1, 5], [1, 3], [1, 13]);
            let levels = rng.range(1, 5) as usize;
            let r = rng.range(1, 3) as usize;
            let cfg = CorrConfig {
                levels,
                radius: r,
                implementation: CorrImpl::Reg,
            };
            let f1: Vec<i8> = (0..d * h * w).map(|_| rng.i8_edgy(0)).collect();
            let f2: Vec<i8> = (0..d * h * w).map(|_| rng.i8_edgy(0)).collect();
            // Fields: in range, past both ends, negative, fractional, and i32's extremes.
            let field: Vec<i32> = (0..h * w)
                .map(|_| match rng.below(6) {
                    0 => i32::MIN,
                    1 => i32::MAX,
                    2 => -(rng.range(0, 20 << 16) as i32),
                    3 => rng.range(0, 20 << 16) as i32,
                    _ => rng.range(-(w as i64) << 16, (w as i64) << 16) as i32,
                })
                .collect();
            let mut mt = [(0i32, 0i32); MAX_CORR_LEVELS];
            let mut points = [None; MAX_CORR_LEVELS];
            let zero = rng.range(-128, 127) as i32;
            for k in 0..levels {
                mt[k] = (
                    rng.range(1 << 30, (1 << 31) - 1) as i32,
                    rng.range(16, 34) as i32,
                );
                points[k] = Some(Point::new(Requant::new(mt[k].0, mt[k].1).unwrap(), zero));
            }
            let mut buf = std::vec![0.0f32; 4096];
            let mut arena = Arena::new(&mut buf, ALIGN);
            let a = arena.put::<i8>((d, h, w), &f1);
            let b = arena.put::<i8>((d, h, w), &f2);
            let fl = arena.put::<i32>((1, h, w), &field);
            let pyr = pyramid(&mut arena, a, b, &cfg).unwrap();
            let out = lookup(&mut arena, &pyr, fl, &points).unwrap();
            let got = arena.get(out).unwrap();

            // The definition: level k column j = Σ of level-0 columns 2^k·j .. 2^k·(j+1),
            // built while the previous width ≥ 2.
            let c0 = |y: usize, x1: usize, x2: usize| -> i64 {
                (0..d)
                    .map(|c| f1[(c * h + y) * w + x1] as i64 * f2[(c * h + y) * w + x2] as i64)
                    .sum()
            };
            let mut widths = std::vec![w];
            while widths.len() < levels && *widths.last().unwrap() >= 2 {
                widths.push(widths.last().unwrap() / 2);
            }
            for k in 0..levels {
                for y in 0..h {
                    for x in 0..w {
                        let p = y * w + x;
                        let ck = |j: i64| -> i64 {
                            if k >= widths.len() || j < 0 || j >= widths[k] as i64 {
                                return 0;
                            }
                            let j = j as usize;
                            (j << k..(j + 1) << k).map(|x2| c0(y, x, x2)).sum()
                        };
                        let xk = ((x as i64) * 65536 + field[p] as i64).div_euclid(1 << k);
                        let (i0, f) = (xk.div_euclid(65536), xk.rem_euclid(65536));
                        for t in 0..2 * r + 1 {
                            let c = i0 + t as i64 - r as i64;
                            let v =
                                ck(c) as i128 * (65536 - f) as i128 + ck(c + 1) as i128 * f as i128;
                            let (m, s) = (mt[k].0 as i128, mt[k].1 as u32);
                            let q = ((v * m + (1i128 << (s - 1))) >> s) + zero as i128;
                            let want = q.clamp(-128, 127) as i8;
                            let ch = k * (2 * r + 1) + t;
                            assert_eq!(
                                got[ch * h * w + p],
                                want,
                                "case {case} level {k} p {p} tap {t}"
                            );
                        }
                    }
                }
            }
        });
    }
}
