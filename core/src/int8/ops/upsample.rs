//! Convex upsampling's combination in integers (the walk is `net::upsample`): the softmax
//! over the 9 int8 logits from the exp table, the weighted sum of f·F over the zero-padded
//! 3×3 neighbourhood in i64, and −div_round(num, den): positive disparity, Q16.16, saturated
//! to i32.

use crate::int8::ops::div_round;
use crate::int8::ops::table::ExpTable;

/// −div_round(Σ_k E[max − l_k]·f·F_k, Σ_k E[max − l_k]).
pub fn convex(exp: &ExpTable, f: usize, nb: &[i32; 9], logits: &[i8; 9]) -> i32 {
    let scale = f as i64;
    let mx = logits.iter().copied().max().unwrap_or(0);
    let (mut num, mut den) = (0i64, 0i64);
    for (&l, &v) in logits.iter().zip(nb) {
        let e = exp.get((i16::from(mx) - i16::from(l)) as u8);
        num += e * (scale * i64::from(v));
        den += e;
    }
    let d = div_round(num, den).saturating_neg();
    d.clamp(i32::MIN.into(), i32::MAX.into()) as i32
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::arena::Arena;
    use crate::arith::Int8;
    use crate::int8::ALIGN;
    use crate::int8::ops::table::EXP_ENTRIES;
    use crate::int8::ops::testing::cases;
    use crate::net::upsample::disparity;
    use std::vec::Vec;

    #[test]
    fn matches_the_definition_at_borders_ties_and_extremes() {
        cases(61, 150, |rng, case| {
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
            let out = disparity::<Int8>(&mut arena, &exp, (fl, m), f).unwrap();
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
        });
    }
}
