//! The int8 path's SIMD kernel: the conv's row sums ([`rows_portable`]) with AVX2 on
//! x86-64 CPUs that have it, found at run time by the f32 kernel's probe
//! ([`crate::ops::simd::present`]), and with NEON on every aarch64 target (ARMv8.0 `smlal`
//! on row pairs, ARMv8.2 `sdot` on row quads where the CPU has dotprod: [`dotprod`]).
//! Integer sums are exact and wrap alike in all of them, so they agree bit for bit; the tests
//! compare them on random rows, weights and sizes.
//!
//! Per tile of 8 output columns the block's (≤ 8) accumulators stay in registers across every
//! row pair and tap: the pair's bytes at one tap are interleaved and widened to i16
//! (`punpcklbw`, `pmovsxbw`), and one `pmaddwd` per output channel adds x_a·w_a + x_b·w_b
//! (|x·w| ≤ 2^14, so the i32 sum is exact).
#![allow(unsafe_code)]

#[cfg(test)]
use super::conv::rows_portable;
use super::conv::{Kern, Rows, TILE};
use crate::ops::conv::MAX_K;
// The f32 kernel's probe (AVX2 + FMA on x86-64, NEON on aarch64) serves this kernel too.
use crate::ops::simd::present;

/// Whether the CPU has ARMv8.2's dot product (`sdot`), and so the conv packs four rows a
/// word: where the build enables `dotprod` (an ECU image for a Cortex-A55/A76), always; on
/// aarch64 Linux without it, the CPU's ID register says (read once; the kernel answers EL0's
/// `mrs` of it, as it has since Linux 4.11); elsewhere never.
pub fn dotprod() -> bool {
    #[cfg(all(target_arch = "aarch64", target_feature = "dotprod"))]
    let found = true;
    #[cfg(all(
        target_arch = "aarch64",
        not(target_feature = "dotprod"),
        target_os = "linux"
    ))]
    let found = neon::dotprod_probed();
    #[cfg(not(all(
        target_arch = "aarch64",
        any(target_feature = "dotprod", target_os = "linux")
    )))]
    let found = false;
    found
}

/// [`rows_portable`]'s sums with SIMD for R rows a word; returns false, touching nothing,
/// where the CPU lacks the instructions or the call is not one the kernel takes (n > 8, more
/// than `MAX_K` taps, rows or buffers shorter than the tiles read, R = 4 without dotprod,
/// R other than 2 on x86).
pub fn rows<const R: usize>(acc: &mut [i32], rows: &Rows, w: &[i32], g: &Kern) -> bool {
    let present = present() && (R == 2 || (R == 4 && dotprod()));
    let tiles = g.wo.div_ceil(TILE);
    let Some(taps) = accepts::<R>(acc, rows, w, g).filter(|_| present) else {
        return false;
    };
    let Some(taps) = taps.get(..g.win.k) else {
        return false;
    };
    let (a, b) = (acc.as_mut_ptr(), rows.bytes.as_ptr());
    macro_rules! run {
        ($module:ident :: $kernel:ident, $r:literal, $($n:literal)*) => {
            match g.n {
                $(
                    // SAFETY: the CPU has the kernel's instructions (above); `accepts` keeps
                    // every access inside `acc` and `rows.bytes`.
                    $n => unsafe {
                        $module::$kernel::<$n>(a, g.rw, tiles, b, rows.offs.as_chunks::<$r>().0, w.as_chunks().0, taps)
                    },
                )*
                _ => return false,
            }
        };
    }
    match R {
        #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
        2 => run!(arch::kernel, 2, 1 2 3 4 5 6 7 8),
        #[cfg(target_arch = "aarch64")]
        4 => run!(neon::kernel_dot, 4, 1 2 3 4 5 6 7 8),
        _ => return false,
    }
    let _ = (a, b, tiles);
    present
}

/// The taps' offsets where the kernels take the call: 1 ..= 8 channels, 1 ..= `MAX_K` taps,
/// and every tile's reads inside `acc`, `rows.bytes` and `w`.
fn accepts<const R: usize>(
    acc: &[i32],
    rows: &Rows,
    w: &[i32],
    g: &Kern,
) -> Option<[usize; MAX_K]> {
    let Kern { n, wo, rw, win } = *g;
    let k = win.k;
    let tiles = wo.div_ceil(TILE);
    let len = win.row_len().ok()?;
    // A tile loads 16 bytes at tap(kx) + x (using 8): with x + 8 ≤ 8·tiles ≤ rw and
    // plen ≥ rw + (k − 1)/s + 8, every load ends inside its row of len = s·plen bytes.
    let fits = (1..=8).contains(&n)
        && (1..=MAX_K).contains(&k)
        && tiles != 0
        && tiles * TILE <= rw
        && rw + k.saturating_sub(1) / win.stride.max(1) + TILE <= win.plen
        && acc.len() >= n.saturating_sub(1).checked_mul(rw)? + tiles * TILE
        && rows.offs.len().is_multiple_of(R)
        && w.len() >= (rows.offs.len() / R.max(1)).checked_mul(k * n)?
        // The furthest row (a max over the table's values vectorises, one over its elements
        // tracks their addresses; a check per row cost more than a tenth of some calls).
        && rows.offs.iter().copied().max().is_none_or(|o| {
            (o as usize)
                .checked_add(len)
                .is_some_and(|end| end <= rows.bytes.len())
        });
    fits.then(|| core::array::from_fn(|kx| win.tap(kx)))
}

#[cfg(target_arch = "x86_64")]
use x86 as arch;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use crate::int8::ops::conv::TILE;
    use core::arch::x86_64::*;

    /// The tiles' sums. The loads and stores are `lddqu` and `maskstore` and the pointer steps
    /// wrapping: none of them carries a debug-build check, so the dev profile (which the
    /// parity tests run) keeps the release loop.
    ///
    /// # Safety
    /// AVX2 must be present; `acc` holds `(N − 1)·rw + 8·tiles` i32; for every row offset o
    /// and tap t, bytes o + t … o + t + 8·tiles + 8 lie in `bytes`.
    #[target_feature(enable = "avx2")]
    pub unsafe fn kernel<const N: usize>(
        acc: *mut i32,
        rw: usize,
        tiles: usize,
        bytes: *const i8,
        offs: &[[u32; 2]],
        w: &[[i32; N]],
        taps: &[usize],
    ) {
        let all = _mm256_set1_epi32(-1);
        for t in 0..tiles {
            let x = t * TILE;
            let at = |j: usize| acc.wrapping_add(j.wrapping_mul(rw).wrapping_add(x));
            let mut sum = [_mm256_setzero_si256(); N];
            for (j, s) in sum.iter_mut().enumerate() {
                // SAFETY: j·rw + x + 8 ≤ (N − 1)·rw + 8·tiles.
                *s = unsafe { _mm256_lddqu_si256(at(j).cast()) };
            }
            let mut wk = w.iter();
            for &[a, b] in offs {
                let ra = bytes.wrapping_add((a as usize).wrapping_add(x));
                let rb = bytes.wrapping_add((b as usize).wrapping_add(x));
                for &tap in taps {
                    let Some(wv) = wk.next() else {
                        break;
                    };
                    // SAFETY: tap + x + 16 bytes past the row's offset lie in the row.
                    let (va, vb) = unsafe {
                        (
                            _mm_lddqu_si128(ra.wrapping_add(tap).cast()),
                            _mm_lddqu_si128(rb.wrapping_add(tap).cast()),
                        )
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

#[cfg(target_arch = "aarch64")]
use neon as arch;

#[cfg(target_arch = "aarch64")]
mod neon {
    use crate::int8::ops::conv::TILE;
    use crate::ops::neon::{lanes_then, load_i8x8, load_i8x8_then, load_i32x4, store_i32x4};
    use core::arch::aarch64::*;

    /// Row pairs (ARMv8.0: Cortex-A53/A72): see [`tiles`].
    ///
    /// # Safety
    /// As [`tiles`].
    #[target_feature(enable = "neon")]
    pub unsafe fn kernel<const N: usize>(
        acc: *mut i32,
        rw: usize,
        tiles_n: usize,
        bytes: *const i8,
        offs: &[[u32; 2]],
        w: &[[i32; N]],
        taps: &[usize],
    ) {
        // SAFETY: the caller's contract is tiles'.
        unsafe {
            tiles(acc, rw, tiles_n, bytes, offs, w, taps, |s, r, wv| {
                pair(s, r, wv)
            })
        }
    }

    /// Row quads (ARMv8.2 dotprod: Cortex-A55/A76 and later): see [`tiles`].
    ///
    /// # Safety
    /// As [`tiles`], and the CPU has dotprod.
    #[target_feature(enable = "neon,dotprod")]
    pub unsafe fn kernel_dot<const N: usize>(
        acc: *mut i32,
        rw: usize,
        tiles_n: usize,
        bytes: *const i8,
        offs: &[[u32; 4]],
        w: &[[i32; N]],
        taps: &[usize],
    ) {
        // SAFETY: the caller's contract is tiles'; this function has dotprod, which quad
        // needs.
        unsafe {
            tiles(acc, rw, tiles_n, bytes, offs, w, taps, |s, r, wv| {
                quad(s, r, wv)
            })
        }
    }

    /// The tiles' sums on NEON: per tile of 8 columns each channel's two i32x4 accumulators
    /// stay in registers across every row group and tap; `step` adds one tap of one group.
    /// One and three taps (the 1×1 and 3×3 convs, nearly all of a frame) are unrolled.
    ///
    /// # Safety
    /// `acc` holds `(N − 1)·rw + 8·tiles` i32; for every row offset o and tap t, bytes o + t
    /// … o + t + 8·tiles lie in `bytes`.
    #[inline]
    #[target_feature(enable = "neon")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn tiles<const N: usize, const R: usize>(
        acc: *mut i32,
        rw: usize,
        tiles: usize,
        bytes: *const i8,
        offs: &[[u32; R]],
        w: &[[i32; N]],
        taps: &[usize],
        step: impl Fn(&mut [[int32x4_t; 2]; N], [int8x8_t; R], [int32x4_t; 2]),
    ) {
        for t in 0..tiles {
            let x = t * TILE;
            let at = |j: usize| acc.wrapping_add(j.wrapping_mul(rw).wrapping_add(x));
            let mut sum = [[vdupq_n_s32(0); 2]; N];
            for (j, s) in sum.iter_mut().enumerate() {
                // SAFETY: j·rw + x + 8 ≤ (N − 1)·rw + 8·tiles.
                *s = unsafe { [load_i32x4(at(j)), load_i32x4(at(j).wrapping_add(4))] };
            }
            for (group, ws) in offs.iter().zip(w.chunks_exact(taps.len().max(1))) {
                let rows = group.map(|o| bytes.wrapping_add((o as usize).wrapping_add(x)));
                // Taps FIRST, then each one the step after the last: the rows and the group's
                // words walked by post-indexed loads.
                macro_rules! walk {
                    ($first:expr $(, $to_next:expr)*) => {{
                        let mut r = rows.map(|r| r.wrapping_add($first));
                        let mut wp = ws.as_ptr().cast::<i32>();
                        $(
                            // SAFETY: each tap's 8 bytes past each row's offset lie in the
                            // row; the group's N words a tap lie in `ws`.
                            let v = r.each_mut().map(|p| unsafe { load_i8x8_then(p, $to_next) });
                            step(&mut sum, v, unsafe { words::<N>(&mut wp) });
                        )*
                    }};
                }
                match (taps, ws) {
                    (&[a, b, c], [_, _, _]) => walk!(a, b.wrapping_sub(a), c.wrapping_sub(b), 0),
                    (&[a], [_]) => walk!(a, 0),
                    _ => {
                        for (&t, wv) in taps.iter().zip(ws) {
                            // SAFETY: t + x + 8 bytes past each row's offset lie in the row.
                            let v = rows.map(|r| unsafe { load_i8x8(r.wrapping_add(t)) });
                            step(&mut sum, v, unsafe { words::<N>(&mut wv.as_ptr()) });
                        }
                    }
                }
            }
            for (j, s) in sum.iter().enumerate() {
                // SAFETY: as for the loads.
                unsafe {
                    store_i32x4(at(j), s[0]);
                    store_i32x4(at(j).wrapping_add(4), s[1]);
                }
            }
        }
    }

    /// A tap's N weight words at `*p` as lanes of two vectors ([`lanes_then`]).
    ///
    /// # Safety
    /// The N words at `*p` are readable.
    #[inline]
    #[target_feature(enable = "neon")]
    unsafe fn words<const N: usize>(p: &mut *const i32) -> [int32x4_t; 2] {
        let mut f = p.cast::<f32>();
        // SAFETY: the caller's contract (the words' bits read as f32).
        let v = unsafe { lanes_then::<N>(&mut f) };
        *p = f.cast();
        v.map(|v| vreinterpretq_s32_f32(v))
    }

    /// A pair's bytes widened to i16 once (`sxtl`), then per channel four `smlal`/`smlal2`
    /// by the pair's two weights, taken as lanes of the weight vectors (16-bit products,
    /// exact; sums wrap as the portable kernel's do).
    #[inline]
    #[target_feature(enable = "neon")]
    fn pair<const N: usize>(sum: &mut [[int32x4_t; 2]; N], r: [int8x8_t; 2], w: [int32x4_t; 2]) {
        let (va, vb) = (vmovl_s8(r[0]), vmovl_s8(r[1]));
        let (la, lb) = (vget_low_s16(va), vget_low_s16(vb));
        let w = w.map(|w| vreinterpretq_s16_s32(w));
        macro_rules! channel {
            ($s:expr, $w:expr, $a:literal, $b:literal) => {{
                $s[0] = vmlal_laneq_s16::<$a>($s[0], la, $w);
                $s[1] = vmlal_high_laneq_s16::<$a>($s[1], va, $w);
                $s[0] = vmlal_laneq_s16::<$b>($s[0], lb, $w);
                $s[1] = vmlal_high_laneq_s16::<$b>($s[1], vb, $w);
            }};
        }
        for (j, s) in sum.iter_mut().enumerate() {
            let w = if j < 4 { w[0] } else { w[1] };
            // Word j's low half (row a) is lane 2·(j % 4), its high half (row b) the next.
            match j % 4 {
                0 => channel!(s, w, 0, 1),
                1 => channel!(s, w, 2, 3),
                2 => channel!(s, w, 4, 5),
                _ => channel!(s, w, 6, 7),
            }
        }
    }

    /// A quad's four rows interleaved once into (r0, r1, r2, r3) byte groups per column, then
    /// per channel two `sdot`s by its four weights (a lane of the weight vectors) for 32 MACs.
    #[inline]
    #[target_feature(enable = "neon,dotprod")]
    fn quad<const N: usize>(sum: &mut [[int32x4_t; 2]; N], r: [int8x8_t; 4], w: [int32x4_t; 2]) {
        let (ab, cd) = (vzip_s8(r[0], r[1]), vzip_s8(r[2], r[3]));
        let quads = |x: int8x8_t, y: int8x8_t| {
            let z = vzip_s16(vreinterpret_s16_s8(x), vreinterpret_s16_s8(y));
            vreinterpretq_s8_s16(vcombine_s16(z.0, z.1))
        };
        // Columns 0–3, then 4–7.
        let (lo, hi) = (quads(ab.0, cd.0), quads(ab.1, cd.1));
        for (j, s) in sum.iter_mut().enumerate() {
            let w = vreinterpretq_s8_s32(if j < 4 { w[0] } else { w[1] });
            match j % 4 {
                0 => [s[0], s[1]] = [dot::<0>(s[0], lo, w), dot::<0>(s[1], hi, w)],
                1 => [s[0], s[1]] = [dot::<1>(s[0], lo, w), dot::<1>(s[1], hi, w)],
                2 => [s[0], s[1]] = [dot::<2>(s[0], lo, w), dot::<2>(s[1], hi, w)],
                _ => [s[0], s[1]] = [dot::<3>(s[0], lo, w), dot::<3>(s[1], hi, w)],
            }
        }
    }

    /// acc += each 4-byte group of `a` dotted with word LANE of `b`, lane by lane (`sdot` by
    /// element; its intrinsic is not stable yet). Exact in i32, wrapping as the portable sums
    /// do.
    #[inline]
    #[target_feature(enable = "neon,dotprod")]
    fn dot<const LANE: usize>(mut acc: int32x4_t, a: int8x16_t, b: int8x16_t) -> int32x4_t {
        // SAFETY: this function has dotprod; registers only.
        unsafe {
            core::arch::asm!(
                "sdot {acc:v}.4s, {a:v}.16b, {b:v}.4b[{lane}]",
                acc = inout(vreg) acc,
                a = in(vreg) a,
                b = in(vreg) b,
                lane = const LANE,
                options(pure, nomem, nostack),
            );
        }
        acc
    }

    /// ID_AA64ISAR0_EL1's DP field (bits 47:44) is non-zero: probed once.
    #[cfg(all(not(target_feature = "dotprod"), target_os = "linux"))]
    pub fn dotprod_probed() -> bool {
        use core::sync::atomic::{AtomicU8, Ordering};
        /// 0: not probed yet, 1: absent, 2: present.
        static DOTPROD: AtomicU8 = AtomicU8::new(0);
        match DOTPROD.load(Ordering::Relaxed) {
            0 => {
                let isar0: u64;
                // SAFETY: reads an ID register, which Linux emulates for EL0; no memory.
                unsafe {
                    core::arch::asm!(
                        "mrs {}, ID_AA64ISAR0_EL1",
                        out(reg) isar0,
                        options(nomem, nostack, preserves_flags),
                    );
                }
                let found = (isar0 >> 44) & 0xf != 0;
                DOTPROD.store(1 + u8::from(found), Ordering::Relaxed);
                found
            }
            state => state == 2,
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::int8::ops::conv::{TILE, weight_word};
    use crate::int8::ops::testing::Rng;
    use crate::ops::conv::MAX_K;
    use crate::ops::window::Window;
    use std::vec::Vec;

    /// One random call: `nrows` rows of a window over a `w`-wide input (padded with the
    /// fill, in stride phases), a row table with repeats and the fill row, weights at the i8
    /// edges; both kernels from the same accumulators, compared on the outputs.
    fn case<const R: usize>(
        rng: &mut Rng,
        fill: i8,
        (k, s, n, w): (usize, usize, usize, usize),
    ) -> bool {
        let pad = k / 2;
        if w + 2 * pad < k {
            return true;
        }
        let wo = (w + 2 * pad - k) / s + 1;
        let rw = wo.div_ceil(TILE) * TILE + TILE * rng.below(2) as usize;
        let nrows = rng.range(1, 9) as usize;
        let win = Window::new((k, s), (nrows, 1, w), rw, TILE).unwrap();
        let len = win.row_len().unwrap();
        let mut ring = std::vec![fill; win.ring_len().unwrap()];
        let mut offs = std::vec![0u32; nrows * k];
        let plane: Vec<i8> = (0..nrows * w).map(|_| rng.i8_edgy(fill.into())).collect();
        let mut buf = std::vec![0.0f32; plane.len().div_ceil(4) + 4];
        let mut arena = crate::arena::Arena::new(&mut buf, 4);
        let m = arena.put::<i8>((nrows, 1, w), &plane);
        win.advance(&mut ring, &mut offs, arena.in_use(), &[m], 0, true, fill)
            .unwrap();
        // Groups of any rows of the window, or the fill row.
        let groups = rng.range(1, 6) as usize;
        let offs: Vec<u32> = (0..R * groups)
            .map(|_| match rng.below(nrows as u64 + 1) as usize {
                r if r < nrows => offs[r * k + rng.below(k as u64) as usize],
                _ => (nrows * k * len) as u32,
            })
            .collect();
        let edgy = |rng: &mut Rng| match rng.below(6) {
            0 => -128,
            1 => 127,
            2 => -127,
            3 => 0,
            _ => rng.u64() as i8,
        };
        let wt: Vec<i32> = (0..groups * k * n)
            .map(|_| weight_word::<R>(core::array::from_fn(|_| edgy(rng))))
            .collect();
        let start: Vec<i32> = (0..n * rw).map(|_| rng.u64() as i32).collect();
        let rows = Rows {
            bytes: &ring,
            offs: &offs,
        };
        let g = Kern { n, wo, rw, win };
        let mut fast = start.clone();
        if !super::rows::<R>(&mut fast, &rows, &wt, &g) {
            assert_eq!(
                fast, start,
                "a refused call must leave the accumulators alone"
            );
            return false;
        }
        let mut twin = start.clone();
        rows_portable::<R>(&mut twin, &rows, &wt, &g);
        for j in 0..n {
            let at = j * rw;
            assert_eq!(
                fast[at..at + wo],
                twin[at..at + wo],
                "{R} rows a word, fill {fill} k {k} s {s} n {n} w {w} channel {j}"
            );
        }
        true
    }

    #[test]
    fn matches_the_portable_twin_on_random_rows_fills_and_sizes() {
        // Pairs wherever there is SIMD; quads where the CPU has dotprod (aarch64 under QEMU's
        // `max` CPU), else refused untouched.
        twin::<2>(present());
        twin::<4>(present() && dotprod());
    }

    fn twin<const R: usize>(taken: bool) {
        let mut rng = Rng::new(11);
        let mut used = 0;
        for fill in -128..=127i8 {
            for _ in 0..4 {
                let (k, s) =
                    [(1, 1), (3, 1), (3, 2), (7, 2), (7, 1), (1, 2)][rng.below(6) as usize];
                let n = rng.range(1, 8) as usize;
                let w = rng.range(1, 41) as usize;
                used += usize::from(case::<R>(&mut rng, fill, (k, s, n, w)));
            }
        }
        match taken {
            true => assert!(used > 900, "the {R}-row kernel took {used} calls"),
            false => assert_eq!(used, 0, "a {R}-row kernel this CPU lacks took calls"),
        }
    }

    #[test]
    fn refuses_what_it_does_not_take() {
        let bytes = [0i8; 64];
        let rows = Rows {
            bytes: &bytes,
            offs: &[0; 2],
        };
        let mut acc = [1i32; 32];
        let w = [weight_word([1; 2]); 27];
        let win = |k: usize, slack| Window::new((k, 1), (1, 1, 1), 8, slack).unwrap();
        // (n, wo, rw, window): nine channels, a kernel wider than MAX_K, a row without the
        // slack the 16-byte loads need, rows past the end of the bytes.
        for (n, wo, rw, win) in [
            (9, 1, 8, win(1, TILE)),
            (1, 8, 8, win(MAX_K + 1, TILE)),
            (1, 8, 8, win(3, 0)),
            (1, 24, 24, win(3, TILE)),
        ] {
            let g = Kern { n, wo, rw, win };
            assert!(!super::rows::<2>(&mut acc, &rows, &w, &g), "{g:?}");
            assert_eq!(acc, [1; 32]);
        }
    }
}
