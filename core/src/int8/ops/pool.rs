//! Pooling in integers: ResNet's 3×3/2 max pool (int8, same scale), the GRU's 3×3/2 window
//! sums (i16 state → i32; padding counts as 0, the 1/9 is in the next multiplier).

use crate::Error;
use crate::arena::{Arena, Map};
use crate::ops::pool::pool3x3s2;

/// Max over the inside cells (padding never wins).
pub fn max_pool_3x3s2(arena: &mut Arena, x: Map<i8>) -> Result<Map<i8>, Error> {
    pool3x3s2(arena, x, i8::MIN, i8::max, |m| m)
}

/// Sums of the inside cells (the padding's cells are 0).
pub fn sum_pool_3x3s2(arena: &mut Arena, x: Map<i16>) -> Result<Map<i32>, Error> {
    pool3x3s2(arena, x, 0i32, |s, v| s + i32::from(v), |s| s)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::int8::ALIGN;
    use crate::int8::ops::testing::Rng;
    use std::vec::Vec;

    /// Window (oy, ox) of a plane, read by the definition: cells 2o − 1 + d, d ∈ 0..3, that
    /// lie inside the plane.
    fn window<T: Copy>(p: &[T], h: usize, w: usize, oy: usize, ox: usize) -> Vec<T> {
        let mut v = Vec::new();
        for dy in 0..3i64 {
            for dx in 0..3i64 {
                let (y, x) = (2 * oy as i64 - 1 + dy, 2 * ox as i64 - 1 + dx);
                if y >= 0 && x >= 0 && (y as usize) < h && (x as usize) < w {
                    v.push(p[y as usize * w + x as usize]);
                }
            }
        }
        v
    }

    #[test]
    fn pools_match_the_definition_on_odd_and_even_sides() {
        let mut rng = Rng::new(21);
        for _ in 0..200 {
            let (c, h, w) = rng.dims([1, 3], [1, 9], [1, 9]);
            let x8: Vec<i8> = (0..c * h * w).map(|_| rng.i8_edgy(-128)).collect();
            let x16: Vec<i16> = (0..c * h * w).map(|_| rng.i16_edgy()).collect();
            let mut buf = std::vec![0.0f32; 1024];
            let mut arena = Arena::new(&mut buf, ALIGN);
            let a = arena.put::<i8>((c, h, w), &x8);
            let b = arena.put::<i16>((c, h, w), &x16);
            let mx = max_pool_3x3s2(&mut arena, a).unwrap();
            let sm = sum_pool_3x3s2(&mut arena, b).unwrap();
            let (ho, wo) = ((h - 1) / 2 + 1, (w - 1) / 2 + 1);
            assert_eq!((mx.h, mx.w, sm.h, sm.w), (ho, wo, ho, wo));
            let (mx, sm) = (arena.get(mx).unwrap(), arena.get(sm).unwrap());
            for ch in 0..c {
                let (p8, p16) = (&x8[ch * h * w..][..h * w], &x16[ch * h * w..][..h * w]);
                for oy in 0..ho {
                    for ox in 0..wo {
                        let at = (ch * ho + oy) * wo + ox;
                        let m = *window(p8, h, w, oy, ox).iter().max().unwrap();
                        let s: i32 = window(p16, h, w, oy, ox).iter().map(|&v| v as i32).sum();
                        assert_eq!((mx[at], sm[at]), (m, s));
                    }
                }
            }
        }
    }
}
