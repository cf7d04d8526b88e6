//! A conv's output stage: every i32 accumulator of a row through its channel's multiplier and
//! the layer's output rule ([`Output`]), with AVX2 on x86-64 (found at run time by the
//! kernels' probe) and NEON on aarch64; [`row_portable`] is the twin. Both compute the exact
//! integers of the definition, so they agree bit for bit; the tests compare them on random
//! accumulators, multipliers and rules.
//!
//! The scalar stage cost about a tenth of an int8 frame on the host (an i64 multiply, a
//! rounding shift and two clamps per output, with branches); vectors do 8 (AVX2) or 4 (NEON)
//! outputs in about 20 instructions.
#![allow(unsafe_code)]

use super::{Int, Requant};
use crate::ops::simd::present;

/// A conv's output rule: `clamp(requant(acc) + zero, lo, hi)`, with `hi` and the lowest `lo`
/// the bounds of the output type: int8 with its zero point (and the ReLU's clamp at it), or a
/// fixed-point state (zero 0) saturated to i16 or i32.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Output {
    zero: i32,
    lo: i32,
    hi: i32,
}

impl Output {
    /// Values of type T with zero point `zero`; `relu` clamps at the zero point.
    pub fn of<T: Int>(zero: i32, relu: bool) -> Self {
        let (min, max) = (T::LO.max(i32::MIN.into()), T::HI.min(i32::MAX.into()));
        let lo = if relu { i64::from(zero).max(min) } else { min };
        Self {
            zero,
            lo: lo as i32,
            hi: max as i32,
        }
    }

    /// The rule on a requantised value (max, then min: never a panic, even for lo > hi).
    pub fn apply(&self, v: i64) -> i32 {
        v.saturating_add(self.zero.into())
            .max(self.lo.into())
            .min(self.hi.into()) as i32
    }
}

/// Every accumulator of `row` replaced by `out.apply(q.apply(acc))`: SIMD where the CPU has
/// it (whole vectors; the tail, if any, by the twin), else the twin.
pub fn row(row: &mut [i32], q: Requant, out: Output, simd: bool) {
    let done = if simd && present() {
        arch_row(row, q, out)
    } else {
        0
    };
    row_portable(row.get_mut(done..).unwrap_or_default(), q, out);
}

/// The definition, one accumulator at a time.
pub fn row_portable(row: &mut [i32], q: Requant, out: Output) {
    for a in row {
        *a = out.apply(q.apply(*a));
    }
}

/// The vectors' share of `row` (a multiple of their width), done; 0 on other targets.
fn arch_row(row: &mut [i32], q: Requant, out: Output) -> usize {
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    {
        let n = row.len() - row.len() % arch::LANES;
        // SAFETY: the caller checked the CPU has the instructions (`present`); the kernel
        // reads and writes row[..n] only.
        unsafe { arch::row(row.as_mut_ptr(), n, q.parts(), out) };
        n
    }
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
    {
        let _ = (row, q, out);
        0
    }
}

#[cfg(target_arch = "x86_64")]
use x86 as arch;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::Output;
    use core::arch::x86_64::*;

    pub const LANES: usize = 8;

    /// Eight accumulators at a time. AVX2 has no 64-bit arithmetic shift, so the product
    /// x = acc·m (|x| < 2^62) is offset by 2^62 + 2^(t−1) into an unsigned value shifted
    /// logically: (x + 2^62 + 2^(t−1)) >> t = rshr(x, t) + 2^(62−t), exactly (2^t divides
    /// 2^62); the clamp bounds carry the same offset, which is taken off afterwards.
    ///
    /// # Safety
    /// AVX2 must be present; `row` holds `n` i32, n a multiple of 8.
    #[target_feature(enable = "avx2")]
    pub unsafe fn row(row: *mut i32, n: usize, (m, t): (i64, u32), out: Output) {
        let c = 1i64 << (62 - t);
        let m = _mm256_set1_epi64x(m);
        let bias = _mm256_set1_epi64x((1i64 << 62) + (1i64 << (t - 1)));
        let count = _mm_cvtsi32_si128(t as i32);
        let (zero, lo, hi) = (i64::from(out.zero), i64::from(out.lo), i64::from(out.hi));
        let (low, high) = (
            _mm256_set1_epi64x(lo - zero + c),
            _mm256_set1_epi64x(hi - zero + c),
        );
        let back = _mm256_set1_epi64x(c - zero);
        // One 64-bit lane's product through the rule, the result in its low half.
        let lane = |a: __m256i| {
            let u = _mm256_srl_epi64(_mm256_add_epi64(_mm256_mul_epi32(a, m), bias), count);
            let u = _mm256_blendv_epi8(u, low, _mm256_cmpgt_epi64(low, u));
            let u = _mm256_blendv_epi8(u, high, _mm256_cmpgt_epi64(u, high));
            _mm256_sub_epi64(u, back)
        };
        for i in (0..n).step_by(LANES) {
            let p = row.wrapping_add(i).cast::<__m256i>();
            // SAFETY: i + 8 ≤ n.
            let a = unsafe { _mm256_loadu_si256(p) };
            let even = lane(a);
            let odd = lane(_mm256_srli_epi64(a, 32));
            let v = _mm256_blend_epi32(even, _mm256_slli_epi64(odd, 32), 0b1010_1010);
            // SAFETY: as for the load.
            unsafe { _mm256_storeu_si256(p, v) };
        }
    }
}

#[cfg(target_arch = "aarch64")]
use neon as arch;

#[cfg(target_arch = "aarch64")]
mod neon {
    use super::Output;
    use crate::ops::neon::{load_i32x4, store_i32x4};
    use core::arch::aarch64::*;

    pub const LANES: usize = 4;

    /// Four accumulators at a time: `smull` to i64, `srshl` by −t (the rounding shift
    /// rshr is, computed without overflow), the zero point added and both clamps in i64,
    /// then narrowed (the values lie in [lo, hi], so `xtn` keeps them).
    ///
    /// # Safety
    /// `row` holds `n` i32, n a multiple of 4.
    #[target_feature(enable = "neon")]
    pub unsafe fn row(row: *mut i32, n: usize, (m, t): (i64, u32), out: Output) {
        let m = vdup_n_s32(m as i32);
        let shift = vdupq_n_s64(-i64::from(t));
        let zero = vdupq_n_s64(out.zero.into());
        let (lo, hi) = (vdupq_n_s64(out.lo.into()), vdupq_n_s64(out.hi.into()));
        let rule = |x: int64x2_t| {
            let v = vaddq_s64(vrshlq_s64(x, shift), zero);
            let v = vbslq_s64(vcgtq_s64(lo, v), lo, v);
            vbslq_s64(vcgtq_s64(v, hi), hi, v)
        };
        for i in (0..n).step_by(LANES) {
            let p = row.wrapping_add(i);
            // SAFETY: i + 4 ≤ n.
            let a = unsafe { load_i32x4(p) };
            let low = rule(vmull_s32(vget_low_s32(a), m));
            let high = rule(vmull_s32(vget_high_s32(a), m));
            // SAFETY: as for the load.
            unsafe { store_i32x4(p, vcombine_s32(vmovn_s64(low), vmovn_s64(high))) };
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::int8::ops::testing::Rng;
    use std::vec::Vec;

    /// The rule in i128, from the scheme's formula.
    fn definition(acc: i32, (m, t): (i32, i32), out: Output) -> i32 {
        let v = (acc as i128 * m as i128 + (1i128 << (t - 1))) >> t;
        (v + out.zero as i128).max(out.lo.into()).min(out.hi.into()) as i32
    }

    /// Random accumulators (the i32 extremes among them), multipliers, shifts from "all
    /// saturates" to "fine steps", and every kind of rule, on rows of every length (the SIMD
    /// tail included): SIMD, twin and definition agree.
    #[test]
    fn simd_and_twin_follow_the_definition() {
        let mut rng = Rng::new(21);
        for case in 0..3000 {
            let (m, t) = (
                rng.range(1 << 30, (1 << 31) - 1) as i32,
                [1, 2, 31, 32, 61, 62, rng.range(1, 62)][rng.below(7) as usize] as i32,
            );
            let q = Requant::new(m, t).unwrap();
            let zero = [-128, 127, 0, rng.range(-128, 127)][rng.below(4) as usize] as i32;
            let out = match case % 4 {
                0 => Output::of::<i8>(zero, false),
                1 => Output::of::<i8>(zero, true),
                2 => Output::of::<i16>(0, false),
                _ => Output::of::<i32>(0, false),
            };
            let n = rng.range(0, 40) as usize;
            let acc: Vec<i32> = (0..n)
                .map(|_| match rng.below(6) {
                    0 => [i32::MIN, i32::MAX, 0, -1, 1][rng.below(5) as usize],
                    1 => rng.i64() as i32,
                    _ => (rng.i64() >> rng.below(60)) as i32,
                })
                .collect();
            let want: Vec<i32> = acc.iter().map(|&a| definition(a, (m, t), out)).collect();
            let mut twin = acc.clone();
            row_portable(&mut twin, q, out);
            assert_eq!(twin, want, "twin: case {case} m {m} t {t} {out:?}");
            let mut fast = acc;
            row(&mut fast, q, out, true);
            assert_eq!(fast, want, "SIMD: case {case} m {m} t {t} {out:?}");
        }
    }

    #[test]
    fn rules_bound_to_their_type() {
        assert_eq!(
            Output::of::<i8>(5, false),
            Output {
                zero: 5,
                lo: -128,
                hi: 127
            }
        );
        assert_eq!(
            Output::of::<i8>(5, true),
            Output {
                zero: 5,
                lo: 5,
                hi: 127
            }
        );
        assert_eq!(Output::of::<i16>(0, false).apply(1 << 40), 32767);
        assert_eq!(Output::of::<i32>(0, false).apply(i64::MIN), i32::MIN);
        // A ReLU at the top code: everything is 127; a zero point above it (refused when a
        // file loads) saturates instead of panicking.
        assert_eq!(Output::of::<i8>(127, true).apply(-1000), 127);
        assert_eq!(Output::of::<i8>(200, true).apply(0), 127);
        assert_eq!(Output::of::<i8>(3, false).apply(-500), -128);
        assert_eq!(Output::of::<i8>(3, true).apply(-500), 3);
    }
}
