//! The one SIMD kernel of the f32 path: the convolution's fused 3-tap row (most of the
//! network's MACs) with AVX2 + FMA on x86-64 CPUs that have them, found at run time. Its
//! portable twin is `conv::accumulate_row_3x1`; the tests compare the two. FMA rounds once per
//! multiply-add where the twin rounds twice, so the two differ in the last bits only (within
//! decision 18's tolerances, which the parity tests check on whichever path the machine takes).
#![allow(unsafe_code)]

/// out[x] += w0·row[x−1] + w1·row[x] + w2·row[x+1] for x in 1..n−1 (n = out.len() ≤
/// row.len()); returns false, touching nothing, where the CPU lacks the instructions.
/// Inlined into conv2d's loops with `ops::conv::accumulate_row_3x1`.
#[inline(always)]
pub fn row_3x1_interior(out: &mut [f32], row: &[f32], w: [f32; 3]) -> bool {
    #[cfg(target_arch = "x86_64")]
    if x86::available() && out.len() <= row.len() {
        // SAFETY: the CPU has AVX2 and FMA (checked above), and the kernel reads and writes
        // only inside both slices (it checks n ≤ row.len() and stays below n − 1).
        unsafe { x86::row_3x1(out, row, w) };
        return true;
    }
    let _ = (out, row, w);
    false
}

/// Whether the CPU has AVX2 and FMA (probed once, here): the int8 kernels ask the same probe.
pub fn avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    let found = x86::available();
    #[cfg(not(target_arch = "x86_64"))]
    let found = false;
    found
}

#[cfg(target_arch = "x86_64")]
mod x86 {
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

    /// # Safety
    /// AVX2 and FMA must be present; `out.len() <= row.len()`.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn row_3x1(out: &mut [f32], row: &[f32], [w0, w1, w2]: [f32; 3]) {
        let n = out.len();
        if n < 3 || row.len() < n {
            return;
        }
        let (v0, v1, v2) = (_mm256_set1_ps(w0), _mm256_set1_ps(w1), _mm256_set1_ps(w2));
        let (o, r) = (out.as_mut_ptr(), row.as_ptr());
        let mut x = 1;
        // Lanes x..x+8 read row[x−1 .. x+9] ⊂ row[0..n] and write out[x..x+8] ⊂ out[1..n−1].
        while x + 8 < n {
            // SAFETY: x ≥ 1 and x + 8 < n ≤ row.len(), so every access is in bounds.
            unsafe {
                let mut acc = _mm256_loadu_ps(o.add(x));
                acc = _mm256_fmadd_ps(v0, _mm256_loadu_ps(r.add(x - 1)), acc);
                acc = _mm256_fmadd_ps(v1, _mm256_loadu_ps(r.add(x)), acc);
                acc = _mm256_fmadd_ps(v2, _mm256_loadu_ps(r.add(x + 1)), acc);
                _mm256_storeu_ps(o.add(x), acc);
            }
            x += 8;
        }
        // The last 1–7 outputs with masked loads and stores (masked-off lanes are not
        // touched), so narrow GRU rows do not fall back to scalar code.
        let rem = (n - 1 - x) as i32;
        if rem > 0 {
            let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
            let mask = _mm256_cmpgt_epi32(_mm256_set1_epi32(rem), lanes);
            // SAFETY: enabled lanes read row[x − 1 .. n] and write out[x .. n − 1].
            unsafe {
                let mut acc = _mm256_maskload_ps(o.add(x), mask);
                acc = _mm256_fmadd_ps(v0, _mm256_maskload_ps(r.add(x - 1), mask), acc);
                acc = _mm256_fmadd_ps(v1, _mm256_maskload_ps(r.add(x), mask), acc);
                acc = _mm256_fmadd_ps(v2, _mm256_maskload_ps(r.add(x + 1), mask), acc);
                _mm256_maskstore_ps(o.add(x), mask, acc);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_portable_twin_on_every_length() {
        let w = [0.37f32, -1.25, 0.8125];
        for n in 2..40 {
            let row: [f32; 40] = core::array::from_fn(|i| ((i * 37 % 23) as f32 - 11.0) * 0.173);
            let start: [f32; 40] = core::array::from_fn(|i| (i % 5) as f32 * 0.5 - 1.0);
            let mut fast = start;
            let used = row_3x1_interior(&mut fast[..n], &row[..n], w);
            let mut twin = start;
            for x in 1..n - 1 {
                twin[x] = twin[x] + w[0] * row[x - 1] + w[1] * row[x] + w[2] * row[x + 1];
            }
            if !used {
                assert_eq!(fast, start, "an unsupported CPU must leave the row alone");
                continue;
            }
            assert_eq!(
                (fast[0], fast[n - 1]),
                (start[0], start[n - 1]),
                "edges are the caller's"
            );
            for x in 0..n {
                assert!(
                    (fast[x] - twin[x]).abs() <= 1e-5 * (1.0 + twin[x].abs()),
                    "n {n} x {x}"
                );
            }
        }
    }
}
