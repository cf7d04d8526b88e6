//! The int8 path's one SIMD kernel: the conv's row sums ([`rows_portable`]) with AVX2 on
//! x86-64 CPUs that have it, found at run time by the f32 kernel's probe
//! ([`crate::ops::simd::avx2_fma`]). Integer sums are exact and wrap alike in both, so the two
//! agree bit for bit; the tests compare them on random rows, weights and sizes.
//!
//! Per tile of 8 output columns the block's (≤ 8) accumulators stay in registers across every
//! row pair and tap: the pair's bytes at one tap are interleaved and widened to i16
//! (`punpcklbw`, `pmovsxbw`), and one `pmaddwd` per output channel adds x_a·w_a + x_b·w_b
//! (|x·w| ≤ 2^14, so the i32 sum is exact).
#![allow(unsafe_code)]

#[cfg(test)]
use super::conv::rows_portable;
use super::conv::{Kern, Rows};

/// [`rows_portable`]'s sums with SIMD; returns false, touching nothing, where the CPU lacks
/// the instructions or the call is not one the kernel takes (stride > 2, n > 8, rows or
/// buffers shorter than the tiles read).
pub fn rows(acc: &mut [i32], rows: &Rows, w: &[i32], g: &Kern) -> bool {
    #[cfg(target_arch = "x86_64")]
    if crate::ops::simd::avx2_fma() {
        return x86::rows(acc, rows, w, g);
    }
    let _ = (acc, rows, w, g);
    false
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{Kern, Rows};
    use crate::int8::ops::conv::TILE;
    use core::arch::x86_64::*;

    pub fn rows(acc: &mut [i32], rows: &Rows, w: &[i32], g: &Kern) -> bool {
        let Kern {
            n,
            k,
            stride,
            wo,
            rw,
        } = *g;
        let tiles = wo.div_ceil(TILE);
        // A tile loads 16 bytes at s·x + kx of each row (stride 1 uses the first 8, stride 2
        // the even ones), so row reads end before s·8·tiles + k + 7.
        let span = (stride * TILE * tiles).checked_add(k + 7);
        let acc_end = (n.wrapping_sub(1))
            .checked_mul(rw)
            .map(|v| v + tiles * TILE);
        let w_len = (rows.offs.len() / 2).checked_mul(k * n);
        let (Some(span), Some(acc_end), Some(w_len)) = (span, acc_end, w_len) else {
            return false;
        };
        if !(1..=8).contains(&n)
            || k == 0
            || !(1..=2).contains(&stride)
            || tiles == 0
            || tiles * TILE > rw
            || acc.len() < acc_end
            || w.len() < w_len
            || span > rows.len
            || rows.offs.iter().any(|&o| {
                (o as usize)
                    .checked_add(span)
                    .is_none_or(|end| end > rows.bytes.len())
            })
        {
            return false;
        }
        let (a, b, offs) = (
            acc.as_mut_ptr(),
            rows.bytes.as_ptr(),
            rows.offs.as_chunks().0,
        );
        macro_rules! run {
            ($($n:literal)*) => {
                match (n, stride) {
                    $(
                        // SAFETY: AVX2 is present (the caller probed it); the checks above
                        // keep every access inside `acc` and `rows.bytes`.
                        ($n, 1) => unsafe { kernel::<$n, 1>(a, rw, tiles, b, offs, w.as_chunks().0, k) },
                        ($n, _) => unsafe { kernel::<$n, 2>(a, rw, tiles, b, offs, w.as_chunks().0, k) },
                    )*
                    _ => return false,
                }
            };
        }
        run!(1 2 3 4 5 6 7 8);
        true
    }

    /// The tiles' sums. The loads and stores are `lddqu` and `maskstore` and the pointer steps
    /// wrapping: none of them carries a debug-build check, so the dev profile (which the
    /// parity tests run) keeps the release loop.
    ///
    /// # Safety
    /// AVX2 must be present; `acc` holds `(N − 1)·rw + 8·tiles` i32; for every row offset o,
    /// bytes o … o + S·8·tiles + k + 7 lie in `bytes`.
    #[target_feature(enable = "avx2")]
    unsafe fn kernel<const N: usize, const S: usize>(
        acc: *mut i32,
        rw: usize,
        tiles: usize,
        bytes: *const i8,
        offs: &[[u32; 2]],
        w: &[[i32; N]],
        k: usize,
    ) {
        let even = _mm_setr_epi8(0, 2, 4, 6, 8, 10, 12, 14, -1, -1, -1, -1, -1, -1, -1, -1);
        let all = _mm256_set1_epi32(-1);
        for t in 0..tiles {
            let x = t * TILE;
            let at = |j: usize| acc.wrapping_add(j.wrapping_mul(rw).wrapping_add(x));
            let mut sum = [_mm256_setzero_si256(); N];
            for (j, s) in sum.iter_mut().enumerate() {
                // SAFETY: j·rw + x + 8 ≤ (N − 1)·rw + 8·tiles.
                *s = unsafe { _mm256_lddqu_si256(at(j).cast()) };
            }
            let mut taps = w.iter();
            for &[a, b] in offs {
                let ra = bytes.wrapping_add((a as usize).wrapping_add(S.wrapping_mul(x)));
                let rb = bytes.wrapping_add((b as usize).wrapping_add(S.wrapping_mul(x)));
                for kx in 0..k {
                    let Some(wv) = taps.next() else {
                        break;
                    };
                    // SAFETY: S·x + kx + 16 ≤ S·8·tiles + k + 7 bytes past the row's offset.
                    let (va, vb) = unsafe {
                        (
                            _mm_lddqu_si128(ra.wrapping_add(kx).cast()),
                            _mm_lddqu_si128(rb.wrapping_add(kx).cast()),
                        )
                    };
                    let (va, vb) = if S == 1 {
                        (va, vb)
                    } else {
                        (_mm_shuffle_epi8(va, even), _mm_shuffle_epi8(vb, even))
                    };
                    // (a_x, b_x) pairs as i16 for the 8 columns of the tile.
                    let p = _mm256_cvtepi8_epi16(_mm_unpacklo_epi8(va, vb));
                    for (s, &wj) in sum.iter_mut().zip(wv) {
                        *s = _mm256_add_epi32(*s, _mm256_madd_epi16(p, _mm256_set1_epi32(wj)));
                    }
                }
            }
            for (j, s) in sum.iter().enumerate() {
                // SAFETY: as for the loads.
                unsafe { _mm256_maskstore_epi32(at(j), all, *s) };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::int8::ops::conv::{TILE, pair_word};
    use crate::int8::ops::testing::Rng;
    use std::vec::Vec;

    /// One random call: `nrows` padded rows of a `w`-wide input (fill on both sides), a row
    /// table with repeats and the fill row, weights at the i8 edges; both kernels from the same
    /// accumulators, compared on the outputs.
    fn case(rng: &mut Rng, fill: i8, (k, s, n, w): (usize, usize, usize, usize)) -> bool {
        let pad = k / 2;
        if w + 2 * pad < k {
            return true;
        }
        let wo = (w + 2 * pad - k) / s + 1;
        let rw = wo.div_ceil(TILE) * TILE + TILE * rng.below(2) as usize;
        let len = s * rw + k + 7;
        let nrows = rng.range(1, 9) as usize;
        let mut bytes = std::vec![fill; (nrows + 1) * len];
        for r in 0..nrows {
            for x in 0..w {
                bytes[r * len + pad + x] = rng.i8_edgy(fill.into());
            }
        }
        let pairs = rng.range(1, 6) as usize;
        let offs: Vec<u32> = (0..2 * pairs)
            .map(|_| (rng.below(nrows as u64 + 1) as usize * len) as u32)
            .collect();
        let edgy = |rng: &mut Rng| match rng.below(6) {
            0 => -128,
            1 => 127,
            2 => -127,
            3 => 0,
            _ => rng.u64() as i8,
        };
        let wt: Vec<i32> = (0..pairs * k * n)
            .map(|_| pair_word(edgy(rng), edgy(rng)))
            .collect();
        let start: Vec<i32> = (0..n * rw).map(|_| rng.u64() as i32).collect();
        let rows = Rows {
            bytes: &bytes,
            offs: &offs,
            len,
        };
        let g = Kern {
            n,
            k,
            stride: s,
            wo,
            rw,
        };
        let mut fast = start.clone();
        if !super::rows(&mut fast, &rows, &wt, &g) {
            assert_eq!(
                fast, start,
                "a refused call must leave the accumulators alone"
            );
            return false;
        }
        let mut twin = start.clone();
        rows_portable(&mut twin, &rows, &wt, &g);
        for j in 0..n {
            let at = j * rw;
            assert_eq!(
                fast[at..at + wo],
                twin[at..at + wo],
                "fill {fill} k {k} s {s} n {n} w {w} channel {j}"
            );
        }
        true
    }

    #[test]
    fn matches_the_portable_twin_on_random_rows_fills_and_sizes() {
        let mut rng = Rng::new(11);
        let mut used = 0;
        for fill in -128..=127i8 {
            for _ in 0..4 {
                let (k, s) =
                    [(1, 1), (3, 1), (3, 2), (7, 2), (7, 1), (1, 2)][rng.below(6) as usize];
                let n = rng.range(1, 8) as usize;
                let w = rng.range(1, 41) as usize;
                used += usize::from(case(&mut rng, fill, (k, s, n, w)));
            }
        }
        if crate::ops::simd::avx2_fma() {
            assert!(used > 900, "the SIMD kernel took {used} calls");
        }
    }

    #[test]
    fn refuses_what_it_does_not_take() {
        let bytes = [0i8; 64];
        let rows = Rows {
            bytes: &bytes,
            offs: &[0, 0],
            len: 24,
        };
        let mut acc = [1i32; 32];
        let w = [pair_word(1, 1); 27];
        // (n, k, stride, wo, rw): stride 3, nine channels, a row shorter than the tiles read.
        for g in [(1, 1, 3, 8, 8), (9, 1, 1, 1, 1), (1, 3, 1, 24, 24)] {
            let (n, k, stride, wo, rw) = g;
            let g = Kern {
                n,
                k,
                stride,
                wo,
                rw,
            };
            assert!(!super::rows(&mut acc, &rows, &w, &g), "{g:?}");
            assert_eq!(acc, [1; 32]);
        }
    }
}
