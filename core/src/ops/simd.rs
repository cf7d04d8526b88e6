//! The SIMD kernel of the f32 path: the convolution's register-blocked microkernel (most
//! of the network's MACs) with AVX2 + FMA on x86-64 CPUs that have them, found at run time,
//! and with NEON `fmla` on every aarch64 target (chosen at compile time).
//! Its portable twin is [`rows_portable`]: both compute every output as the same chain of
//! fused multiply-adds, so they agree bit for bit; the tests compare the two.
//!
//! Per tile of 16 output columns the group's (≤ 6) channels' 12 accumulators stay in
//! registers across every row and tap; each tap loads 16 inputs (two vectors) once and
//! broadcasts each channel's weight once.
#![allow(unsafe_code)]

#[cfg(test)]
use crate::ops::conv::rows_portable;
use crate::ops::conv::{GROUP, Kern, MAX_K, Rows, TILE};

/// [`rows_portable`]'s sums with SIMD; returns false, touching nothing, where the CPU lacks
/// the instructions or the call is not one the kernel takes (more than [`GROUP`] channels or
/// [`MAX_K`] taps, rows or buffers shorter than the tiles read).
///
/// [`GROUP`]: crate::ops::conv::GROUP
/// [`MAX_K`]: crate::ops::conv::MAX_K
pub fn conv_rows(acc: &mut [f32], rows: &Rows, w: &[f32], bias: &[f32; 6], g: &Kern) -> bool {
    let present = present();
    let Some(taps) = accepts(acc, rows, w, g).filter(|_| present) else {
        return false;
    };
    let Some(taps) = taps.get(..g.win.k) else {
        return false;
    };
    let (a, d, rw) = (acc.as_mut_ptr(), rows.data.as_ptr(), g.rw);
    macro_rules! run {
        ($($n:literal)*) => {
            match g.n {
                $(
                    // SAFETY: the CPU has the kernel's instructions (above); `accepts` keeps
                    // every access inside `acc` and `rows.data`.
                    $n => unsafe { arch::kernel::<$n>(a, rw, d, rows.offs, taps, w.as_chunks().0, bias) },
                )*
                _ => return false,
            }
        };
    }
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    run!(1 2 3 4 5 6);
    present
}

/// The taps' offsets where the kernels take the call: 1 ..= [`GROUP`] channels, 1 ..=
/// [`MAX_K`] taps, rows padded to whole tiles, and every tile's reads inside `acc`,
/// `rows.data` and `w`.
///
/// [`GROUP`]: crate::ops::conv::GROUP
/// [`MAX_K`]: crate::ops::conv::MAX_K
fn accepts(acc: &[f32], rows: &Rows, w: &[f32], g: &Kern) -> Option<[usize; MAX_K]> {
    let Kern { n, rw, win } = *g;
    let k = win.k;
    let len = win.row_len().ok()?;
    // Tile x reads phase elements x .. x + 16 of tap kx's phase, at most rw + (k − 1)/s
    // ≤ plen into it, so each row's reads end inside its len = s·plen elements.
    let fits = (1..=GROUP).contains(&n)
        && (1..=MAX_K).contains(&k)
        && rw != 0
        && rw % TILE == 0
        && rw + k.saturating_sub(1) / win.stride.max(1) <= win.plen
        && acc.len() >= n.checked_mul(rw)?
        && w.len() >= rows.offs.len().checked_mul(k * n)?
        && rows.offs.iter().all(|&o| {
            (o as usize)
                .checked_add(len)
                .is_some_and(|end| end <= rows.data.len())
        });
    fits.then(|| core::array::from_fn(|kx| win.tap(kx)))
}

/// Whether this CPU runs the SIMD kernels, f32 and int8 alike: AVX2 + FMA on x86-64 (probed
/// once, at run time); NEON, which every aarch64 target s3m builds for has
/// (aarch64-unknown-none included).
pub fn present() -> bool {
    #[cfg(target_arch = "x86_64")]
    let found = x86::available();
    #[cfg(target_arch = "aarch64")]
    let found = true;
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
    let found = false;
    found
}

#[cfg(target_arch = "x86_64")]
use x86 as arch;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use crate::ops::conv::TILE;
    use core::arch::x86_64::*;
    use core::sync::atomic::{AtomicU8, Ordering};

    /// 0: not probed yet, 1: absent, 2: present.
    static AVX2_FMA: AtomicU8 = AtomicU8::new(0);

    pub fn available() -> bool {
        match AVX2_FMA.load(Ordering::Relaxed) {
            0 => {
                let found = probe();
                AVX2_FMA.store(1 + u8::from(found), Ordering::Relaxed);
                found
            }
            state => state == 2,
        }
    }

    /// CPUID says AVX, FMA and AVX2, and the OS saves the YMM registers (XCR0 bits 1–2).
    fn probe() -> bool {
        #[allow(unused_unsafe)]
        // SAFETY: CPUID exists on every x86-64 CPU.
        let (l1, l7) = unsafe { (__cpuid(1), __cpuid_count(7, 0)) };
        let (fma, osxsave, avx) = (1 << 12, 1 << 27, 1 << 28);
        if l1.ecx & (fma | osxsave | avx) != fma | osxsave | avx || l7.ebx & (1 << 5) == 0 {
            return false;
        }
        // SAFETY: OSXSAVE is set, so XGETBV is enabled.
        let xcr0 = unsafe { xcr0() };
        xcr0 & 6 == 6
    }

    #[target_feature(enable = "xsave")]
    unsafe fn xcr0() -> u64 {
        // SAFETY: the caller checked OSXSAVE.
        unsafe { _xgetbv(0) }
    }

    /// The tiles' sums.
    ///
    /// # Safety
    /// AVX2 and FMA must be present; `acc` holds N·rw f32 (rw a multiple of 16); for every
    /// row offset o and tap t, elements o + t … o + t + rw lie in `data`.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn kernel<const N: usize>(
        acc: *mut f32,
        rw: usize,
        data: *const f32,
        offs: &[u32],
        taps: &[usize],
        w: &[[f32; N]],
        bias: &[f32; 6],
    ) {
        for x in (0..rw).step_by(TILE) {
            let mut sum = [[_mm256_setzero_ps(); 2]; N];
            for (s, &b) in sum.iter_mut().zip(bias) {
                *s = [_mm256_set1_ps(b); 2];
            }
            let mut wk = w.iter();
            for &off in offs {
                let row = data.wrapping_add((off as usize).wrapping_add(x));
                for &t in taps {
                    let Some(wv) = wk.next() else {
                        break;
                    };
                    let p = row.wrapping_add(t);
                    // SAFETY: x + 16 ≤ rw, so p .. p + 16 lies in the row (see above).
                    let (lo, hi) =
                        unsafe { (_mm256_loadu_ps(p), _mm256_loadu_ps(p.wrapping_add(8))) };
                    for (s, &wj) in sum.iter_mut().zip(wv) {
                        let v = _mm256_set1_ps(wj);
                        s[0] = _mm256_fmadd_ps(lo, v, s[0]);
                        s[1] = _mm256_fmadd_ps(hi, v, s[1]);
                    }
                }
            }
            for (j, s) in sum.iter().enumerate() {
                let at = acc.wrapping_add(j.wrapping_mul(rw).wrapping_add(x));
                // SAFETY: j·rw + x + 16 ≤ N·rw.
                unsafe {
                    _mm256_storeu_ps(at, s[0]);
                    _mm256_storeu_ps(at.wrapping_add(8), s[1]);
                }
            }
        }
    }
}

#[cfg(target_arch = "aarch64")]
use neon as arch;

#[cfg(target_arch = "aarch64")]
mod neon {
    use crate::ops::conv::TILE;
    use crate::ops::neon::{lanes_then, load_f32x4_then, store_f32x4};
    use core::arch::aarch64::*;

    /// The tiles' sums, as the AVX2 kernel computes them: 4 × 4 lanes of 16 columns per
    /// channel (24 of the 32 vector registers for 6 channels), `fmla` by a weight taken as a
    /// lane of the tap's weight vectors. One and three taps (the 1×1 and 3×3 convs) are
    /// unrolled, each row and the weights walked by post-indexed `ld1`.
    ///
    /// # Safety
    /// `acc` holds N·rw f32 (rw a multiple of 16); for every row offset o and tap t,
    /// elements o + t … o + t + rw lie in `data`.
    #[target_feature(enable = "neon")]
    pub unsafe fn kernel<const N: usize>(
        acc: *mut f32,
        rw: usize,
        data: *const f32,
        offs: &[u32],
        taps: &[usize],
        w: &[[f32; N]],
        bias: &[f32; 6],
    ) {
        for x in (0..rw).step_by(TILE) {
            let mut sum = [[vdupq_n_f32(0.0); 4]; N];
            for (s, &b) in sum.iter_mut().zip(bias) {
                *s = [vdupq_n_f32(b); 4];
            }
            for (&off, ws) in offs.iter().zip(w.chunks_exact(taps.len().max(1))) {
                let row = data.wrapping_add((off as usize).wrapping_add(x));
                // Taps FIRST, then each one the step after the last (in elements).
                macro_rules! walk {
                    ($first:expr $(, $to_next:expr)*) => {{
                        let mut p = row.wrapping_add($first);
                        let mut wp = ws.as_ptr().cast::<f32>();
                        $(
                            // SAFETY: x + 16 ≤ rw, so each tap's 16 inputs lie in the row (see
                            // above); the row's N weights a tap lie in `ws`.
                            unsafe { fma(&mut sum, &mut p, $to_next, lanes_then::<N>(&mut wp)) };
                        )*
                    }};
                }
                match (taps, ws) {
                    (&[a, b, c], [_, _, _]) => walk!(a, b.wrapping_sub(a), c.wrapping_sub(b), 0),
                    (&[a], [_]) => walk!(a, 0),
                    _ => {
                        for (&t, wv) in taps.iter().zip(ws) {
                            let mut p = row.wrapping_add(t);
                            // SAFETY: as in `walk`.
                            unsafe { fma(&mut sum, &mut p, 0, lanes_then::<N>(&mut wv.as_ptr())) };
                        }
                    }
                }
            }
            for (j, s) in sum.iter().enumerate() {
                let at = acc.wrapping_add(j.wrapping_mul(rw).wrapping_add(x));
                for (q, &s) in s.iter().enumerate() {
                    // SAFETY: j·rw + x + 16 ≤ N·rw.
                    unsafe { store_f32x4(at.wrapping_add(4 * q), s) };
                }
            }
        }
    }

    /// One tap: channel j's sums += the 16 inputs at `*p` × weight j (lane j % 4 of vector
    /// j / 4), a quarter of the inputs at a time (one input register live: the 24
    /// accumulators of 6 channels leave few), then `*p` moved on by `step` elements.
    ///
    /// # Safety
    /// The 16 f32 at `*p` are readable.
    #[inline]
    #[target_feature(enable = "neon")]
    unsafe fn fma<const N: usize>(
        sum: &mut [[float32x4_t; 4]; N],
        p: &mut *const f32,
        step: usize,
        w: [float32x4_t; 2],
    ) {
        for q in 0..4 {
            let to_next = if q < 3 { 4 } else { step.wrapping_sub(12) };
            // SAFETY: the caller's contract, 4 at a time.
            let v = unsafe { load_f32x4_then(p, to_next) };
            for (j, s) in sum.iter_mut().enumerate() {
                let w = if j < 4 { w[0] } else { w[1] };
                let Some(s) = s.get_mut(q) else { continue };
                *s = match j % 4 {
                    0 => vfmaq_laneq_f32::<0>(*s, v, w),
                    1 => vfmaq_laneq_f32::<1>(*s, v, w),
                    2 => vfmaq_laneq_f32::<2>(*s, v, w),
                    _ => vfmaq_laneq_f32::<3>(*s, v, w),
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::int8::ops::testing::Rng;
    use crate::ops::conv::{GROUP, MAX_K, TILE};
    use crate::ops::window::Window;
    use std::vec::Vec;

    /// Values with ties, zeros of both signs, tiny and huge magnitudes: where a mul+add
    /// chain and an fma chain part, and where a reordered sum would.
    fn value(rng: &mut Rng) -> f32 {
        match rng.below(8) {
            0 => 0.0,
            1 => -0.0,
            2 => (rng.range(-8, 8) as f32) * 0.125,
            3 => (rng.range(-1000, 1000) as f32) * 1e-7,
            4 => (rng.range(-1000, 1000) as f32) * 1e5,
            _ => (rng.range(-1 << 20, 1 << 20) as f32) / (1 << 16) as f32,
        }
    }

    /// One random call over a random ring of rows (repeats, any offsets the tiles fit);
    /// both kernels from garbage accumulators, compared bit for bit on every column.
    fn case(rng: &mut Rng, (k, s, n, wo): (usize, usize, usize, usize)) -> bool {
        let rw = wo.div_ceil(TILE) * TILE + TILE * rng.below(2) as usize;
        let win = Window::new((k, s), (1, 1, 1), rw, rng.below(3) as usize).unwrap();
        let len = win.row_len().unwrap();
        let nrows = rng.range(1, 12) as usize;
        let data: Vec<f32> = (0..nrows * len + rng.below(5) as usize)
            .map(|_| value(rng))
            .collect();
        let offs: Vec<u32> = (0..rng.range(1, 10))
            .map(|_| rng.below((data.len() - len) as u64 + 1) as u32)
            .collect();
        let w: Vec<f32> = (0..offs.len() * k * n).map(|_| value(rng)).collect();
        let bias: [f32; 6] = core::array::from_fn(|_| value(rng));
        let start: Vec<f32> = (0..n * rw)
            .map(|_| f32::from_bits(rng.u64() as u32))
            .collect();
        let rows = Rows {
            data: &data,
            offs: &offs,
        };
        let g = Kern { n, rw, win };
        let mut fast = start.clone();
        if !conv_rows(&mut fast, &rows, &w, &bias, &g) {
            assert_eq!(
                fast.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                start.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                "a refused call must leave the accumulators alone"
            );
            return false;
        }
        let mut twin = start;
        rows_portable(&mut twin, &rows, &w, &bias, &g);
        for (i, (f, t)) in fast.iter().zip(&twin).enumerate() {
            assert_eq!(
                f.to_bits(),
                t.to_bits(),
                "k {k} s {s} n {n} rw {rw} element {i}: {f} vs {t}"
            );
        }
        true
    }

    #[test]
    fn matches_the_portable_twin_bit_for_bit() {
        let mut rng = Rng::new(5);
        let mut used = 0;
        for i in 0..600 {
            let (k, s) = [
                (1, 1),
                (3, 1),
                (3, 2),
                (7, 2),
                (7, 1),
                (1, 2),
                (5, 3),
                (MAX_K, 1),
            ][i % 8];
            let n = rng.range(1, GROUP as i64) as usize;
            let wo = rng.range(1, 70) as usize;
            used += usize::from(case(&mut rng, (k, s, n, wo)));
        }
        if present() {
            assert_eq!(used, 600, "the SIMD kernel refused a call it takes");
        }
    }

    #[test]
    fn refuses_what_it_does_not_take() {
        let win = |k| Window::new((k, 1), (1, 1, 1), 16, 0).unwrap();
        let data = [1.0f32; 64];
        let rows = Rows {
            data: &data,
            offs: &[0],
        };
        let w = [1.0f32; 7 * 12];
        // Seven channels, a kernel wider than MAX_K, a row shorter than the tiles read.
        for (g, data_len) in [
            (
                Kern {
                    n: 7,
                    rw: 16,
                    win: win(3),
                },
                64,
            ),
            (
                Kern {
                    n: 1,
                    rw: 16,
                    win: win(MAX_K + 1),
                },
                64,
            ),
            (
                Kern {
                    n: 1,
                    rw: 16,
                    win: win(3),
                },
                17,
            ),
        ] {
            let rows = Rows {
                data: &data[..data_len],
                ..rows
            };
            let mut acc = [2.0f32; 7 * 16];
            assert!(!conv_rows(&mut acc, &rows, &w, &[0.0; 6], &g), "{g:?}");
            assert_eq!(acc, [2.0; 7 * 16]);
        }
    }
}
