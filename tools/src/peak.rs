//! The machine's own multiply-accumulate peaks on one thread, measured by tight loops of the
//! instructions the core's kernels are built on, so that `s3m bench` shows each engine's
//! GMAC/s as a fraction of what this CPU can do (not of a datasheet figure).
//!
//! Each loop keeps 12 independent accumulator chains in registers (more than the latency ×
//! throughput of any of these units), so it runs at the unit's throughput:
//! - f32: `vfmadd231ps` (8 MACs), what the f32 conv kernel issues;
//! - int8: `vpmaddubsw` + `vpmaddwd` + `vpaddd` (32 u8×i8 MACs per three instructions, the
//!   fastest int8 multiply-add without VNNI, but saturating in i16), and `vpmaddwd` +
//!   `vpaddd` (16 exact i16 MACs, what the int8 conv kernel issues). The int8 peak is the
//!   larger.

use std::hint::black_box;
use std::time::Instant;

/// GMAC/s on one thread; `None` where this CPU has no kernel measured here.
#[derive(Clone, Copy, Debug, Default)]
pub struct Peak {
    pub f32: Option<f64>,
    pub int8: Option<f64>,
    /// `vpmaddwd` alone (exact i16 products).
    pub int8_exact: Option<f64>,
}

/// Iterations of each loop: about 0.1 s on a 3 GHz core.
const ITERS: u64 = 20_000_000;

pub fn measure() -> Peak {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        let rate = |macs_per_iter: u64, f: unsafe fn(u64) -> i64| {
            let start = Instant::now();
            // SAFETY: AVX2 and FMA are present (detected above).
            black_box(unsafe { f(black_box(ITERS)) });
            (macs_per_iter * ITERS) as f64 / start.elapsed().as_secs_f64() / 1e9
        };
        return Peak {
            f32: Some(rate(12 * 8, x86::fma)),
            int8: Some(rate(12 * 32, x86::maddubs)),
            int8_exact: Some(rate(12 * 16, x86::madd)),
        };
    }
    Peak::default()
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod x86 {
    use core::arch::x86_64::*;
    use std::hint::black_box;

    /// Twelve vfmadd231ps chains, `n` rounds.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn fma(n: u64) -> i64 {
        let (a, b) = (
            _mm256_set1_ps(black_box(1.0001)),
            _mm256_set1_ps(black_box(0.9999)),
        );
        let mut acc = [_mm256_setzero_ps(); 12];
        for _ in 0..n {
            for s in &mut acc {
                *s = _mm256_fmadd_ps(a, b, *s);
            }
        }
        let sum = acc
            .iter()
            .fold(_mm256_setzero_ps(), |t, &s| _mm256_add_ps(t, s));
        _mm256_cvtss_f32(sum) as i64
    }

    /// Twelve vpmaddubsw → vpmaddwd(1) → vpaddd chains; each multiplies its own
    /// accumulator's bytes, so no product is loop-invariant (the values wrap, harmlessly).
    #[target_feature(enable = "avx2")]
    pub unsafe fn maddubs(n: u64) -> i64 {
        let (b, one) = (_mm256_set1_epi8(black_box(-2)), _mm256_set1_epi16(1));
        let mut acc = [_mm256_set1_epi32(black_box(3)); 12];
        for _ in 0..n {
            for s in &mut acc {
                let p = _mm256_madd_epi16(_mm256_maddubs_epi16(*s, b), one);
                *s = _mm256_add_epi32(*s, p);
            }
        }
        lane0(&acc)
    }

    /// Twelve vpmaddwd → vpaddd chains, as above.
    #[target_feature(enable = "avx2")]
    pub unsafe fn madd(n: u64) -> i64 {
        let b = _mm256_set1_epi16(black_box(-2));
        let mut acc = [_mm256_set1_epi32(black_box(3)); 12];
        for _ in 0..n {
            for s in &mut acc {
                *s = _mm256_add_epi32(*s, _mm256_madd_epi16(*s, b));
            }
        }
        lane0(&acc)
    }

    #[target_feature(enable = "avx2")]
    fn lane0(acc: &[__m256i; 12]) -> i64 {
        let sum = acc
            .iter()
            .fold(_mm256_setzero_si256(), |t, &s| _mm256_add_epi32(t, s));
        i64::from(_mm256_cvtsi256_si32(sum))
    }
}
