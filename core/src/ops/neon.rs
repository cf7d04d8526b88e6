//! The NEON kernels' loads and stores, as `ld1`/`st1` of their element size. The intrinsics
//! (`vld1q_f32`, `vst1q_s32`, …) are unaligned reads and writes to LLVM, which under
//! +strict-align (`aarch64-unknown-none` as Rust ships it: code that runs with the MMU off)
//! become byte loads, shifts, ors and a trip through the stack: in the int8 and f32 conv
//! kernels that cost more instructions than the multiply-adds. `ld1`/`st1` need only their
//! element's alignment, which every pointer of that type has; on aarch64 Linux, and in s3m's
//! ECU image (its memory mapped Normal, built without +strict-align), they are as fast as the
//! plain loads.
#![allow(unsafe_code)]

use core::arch::aarch64::{float32x4_t, int8x8_t, int32x4_t, vdupq_n_f32, vsetq_lane_f32};

macro_rules! load_then {
    ($(#[$doc:meta])* $name:ident, $elem:ty, $vector:ty, $arrangement:literal) => {
        $(#[$doc])*
        /// Then `*p` moved on by `step` elements (`ld1` post-indexed: no separate add for a
        /// kernel that walks a row).
        ///
        /// # Safety
        /// The vector's bytes at `*p` are readable and `*p` is aligned to its element.
        #[inline]
        #[target_feature(enable = "neon")]
        pub unsafe fn $name(p: &mut *const $elem, step: usize) -> $vector {
            let v: $vector;
            // SAFETY: the caller's contract; reads the vector's bytes at *p and moves the
            // pointer.
            unsafe {
                core::arch::asm!(
                    concat!("ld1 {{{v:v}.", $arrangement, "}}, [{p}], {step}"),
                    v = out(vreg) v,
                    p = inout(reg) *p,
                    step = in(reg) step.wrapping_mul(size_of::<$elem>()),
                    options(pure, readonly, nostack, preserves_flags),
                );
            }
            v
        }
    };
}

load_then!(
    /// 8 bytes at `*p`.
    load_i8x8_then, i8, int8x8_t, "8b"
);
load_then!(
    /// 4 f32 at `*p`.
    load_f32x4_then, f32, float32x4_t, "4s"
);

/// A tap's N weights at `*p` (N ≤ 8) in two vectors, weight j at lane j % 4 of vector j / 4
/// (the kernels multiply by lanes): whole groups of four by one load each, the rest a lane at
/// a time, so nothing beyond the N is read; `*p` moved past them. The int8 kernels' weight
/// words go through it as bits (loads and lane moves only, no arithmetic).
///
/// # Safety
/// The N f32 at `*p` are readable and `*p` is aligned to f32.
#[inline]
#[target_feature(enable = "neon")]
pub unsafe fn lanes_then<const N: usize>(p: &mut *const f32) -> [float32x4_t; 2] {
    let mut v = [vdupq_n_f32(0.0); 2];
    for v in v.iter_mut().take(N / 4) {
        // SAFETY: 4 of the N (the caller's contract).
        *v = unsafe { load_f32x4_then(p, 4) };
    }
    for j in N / 4 * 4..N {
        // SAFETY: the j-th of the N, taken one at a time.
        let weight = unsafe { p.read() };
        *p = p.wrapping_add(1);
        if let Some(v) = v.get_mut(j / 4) {
            *v = match j % 4 {
                0 => vsetq_lane_f32::<0>(weight, *v),
                1 => vsetq_lane_f32::<1>(weight, *v),
                2 => vsetq_lane_f32::<2>(weight, *v),
                _ => vsetq_lane_f32::<3>(weight, *v),
            };
        }
    }
    v
}

macro_rules! load {
    ($(#[$doc:meta])* $name:ident, $elem:ty, $vector:ty, $arrangement:literal) => {
        $(#[$doc])*
        ///
        /// # Safety
        /// The vector's bytes at `p` are readable and `p` is aligned to its element.
        #[inline]
        #[target_feature(enable = "neon")]
        pub unsafe fn $name(p: *const $elem) -> $vector {
            let v: $vector;
            // SAFETY: the caller's contract; reads the vector's bytes at p.
            unsafe {
                core::arch::asm!(
                    concat!("ld1 {{{v:v}.", $arrangement, "}}, [{p}]"),
                    v = out(vreg) v,
                    p = in(reg) p,
                    options(pure, readonly, nostack, preserves_flags),
                );
            }
            v
        }
    };
}

macro_rules! store {
    ($(#[$doc:meta])* $name:ident, $elem:ty, $vector:ty, $arrangement:literal) => {
        $(#[$doc])*
        ///
        /// # Safety
        /// The vector's bytes at `p` are writable and `p` is aligned to its element.
        #[inline]
        #[target_feature(enable = "neon")]
        pub unsafe fn $name(p: *mut $elem, v: $vector) {
            // SAFETY: the caller's contract; writes the vector's bytes at p.
            unsafe {
                core::arch::asm!(
                    concat!("st1 {{{v:v}.", $arrangement, "}}, [{p}]"),
                    v = in(vreg) v,
                    p = in(reg) p,
                    options(nostack, preserves_flags),
                );
            }
        }
    };
}

load!(
    /// 8 bytes.
    load_i8x8, i8, int8x8_t, "8b"
);
load!(
    /// 4 i32.
    load_i32x4, i32, int32x4_t, "4s"
);
store!(
    /// 4 i32.
    store_i32x4, i32, int32x4_t, "4s"
);
store!(
    /// 4 f32.
    store_f32x4, f32, float32x4_t, "4s"
);
