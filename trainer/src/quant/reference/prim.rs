//! The scheme's integer primitives as plain scalar i64 formulas (docs/int8-scheme.md,
//! "Primitives"). The reference's tensor code is tested against these; a few scalar loops of
//! the reference (lookup, tables, convex upsampling) use them directly.

/// `rshr(x, t) = (x + (1 << (t − 1))) >> t`: arithmetic shift, round half up, 1 ≤ t ≤ 62.
pub fn rshr(x: i64, t: u32) -> i64 {
    debug_assert!((1..=62).contains(&t), "rshr shift {t}");
    (x + (1i64 << (t - 1))) >> t
}

/// `requant(acc, m, t) = rshr(acc · m, t)` in i64 (single rounding). Panics if `acc · m`
/// leaves i64 (the scheme's bound was broken).
pub fn requant(acc: i64, m: i64, t: u32) -> i64 {
    let p = acc
        .checked_mul(m)
        .unwrap_or_else(|| panic!("requant: {acc}·{m} leaves i64"));
    rshr(p, t)
}

/// [`requant`] computed exactly in i128, for the lookup, whose `v · m` can exceed i64 (see
/// the module docs of `reference`). The result is the same wherever the i64 form exists.
pub fn requant_wide(acc: i64, m: i64, t: u32) -> i64 {
    let p = i128::from(acc) * i128::from(m);
    let r = (p + (1i128 << (t - 1))) >> t;
    // |acc| < 2^63 and m < 2^31, t ≥ 1: |r| < 2^93; the saturation that follows needs no more.
    r.clamp(i128::from(i64::MIN), i128::from(i64::MAX)) as i64
}

/// Whether `acc · m` fits i64 (the scheme's stated arithmetic for a requant).
pub fn fits_i64(acc: i64, m: i64) -> bool {
    acc.checked_mul(m)
        .is_some_and(|p| p.checked_add(1i64 << 61).is_some())
}

pub fn sat8(x: i64) -> i64 {
    x.clamp(-128, 127)
}

pub fn sat16(x: i64) -> i64 {
    x.clamp(-32768, 32767)
}

pub fn sat32(x: i64) -> i64 {
    x.clamp(i64::from(i32::MIN), i64::from(i32::MAX))
}

/// `div_round(n, d) = sign(n) · ((2|n| + d) / (2d))`, d > 0: half away from zero.
pub fn div_round(n: i64, d: i64) -> i64 {
    assert!(d > 0, "div_round by {d}");
    n.signum() * ((2 * n.abs() + d) / (2 * d))
}

/// Fraction bits of the bilinear weights.
pub const BILINEAR_BITS: u32 = 15;

/// One output coordinate of an align-corners resize along one axis: (i0, i1, w) with the
/// value `rshr(a[i0]·(2^15 − w) + a[i1]·w, 15)`.
pub fn bilinear_taps(input: usize, output: usize) -> Vec<(usize, usize, i64)> {
    assert!(input >= 1 && output >= 1, "resize {input} → {output}");
    (0..output)
        .map(|d| {
            if output == 1 {
                return (0, 0, 0);
            }
            let (n, den) = ((d * (input - 1)) as i64, (output - 1) as i64);
            let i0 = (n / den) as usize;
            let w = ((n % den) * (1 << BILINEAR_BITS) + den / 2) / den;
            (i0, (i0 + 1).min(input - 1), w)
        })
        .collect()
}

/// Entries of the σ and tanh tables.
pub const TABLE_LEN: usize = 513;

/// σ or tanh of a Q3.12 value through its table (Q0.15 out): u = x + 32768, j = u >> 7,
/// f = u & 127, `T[j] + rshr((T[j+1] − T[j])·f, 7)`, T[512] at j = 512.
pub fn table(t: &[i64], x: i64) -> i64 {
    assert_eq!(t.len(), TABLE_LEN, "a σ/tanh table has {TABLE_LEN} entries");
    let u = sat16(x) + 32768;
    let (j, f) = ((u >> 7) as usize, u & 127);
    if j >= TABLE_LEN - 1 {
        return t[TABLE_LEN - 1];
    }
    t[j] + rshr((t[j + 1] - t[j]) * f, 7)
}
