//! The int8 path's kernels and the scheme's primitives (docs/int8-scheme.md, "Primitives"):
//! every rounding step is one of [`rshr`], [`Requant`] and [`div_round`], each exact on its
//! whole input range (wide products in i128), so no file and no input can overflow them.
//! Portable Rust, plus one AVX2 kernel ([`simd`]: the conv's rows) with its portable twin;
//! the tests compare every kernel with a scalar loop written from the scheme's formulas.

pub mod conv;
pub mod corr;
pub mod eltwise;
pub mod io;
pub mod pool;
pub mod requant;
pub mod resize;
pub mod simd;
pub mod table;
pub mod upsample;

#[cfg(test)]
pub(crate) mod testing;

use crate::arena::Elem;

/// An integer element type of the scheme's maps (i8, i16, i32).
pub trait Int: Elem + Into<i64> {
    /// The element's range, for saturating casts from i64.
    const LO: i64;
    const HI: i64;
    /// `v` clamped to the type (sat8 / sat16 / sat32).
    fn sat(v: i64) -> Self;
}

macro_rules! int {
    ($t:ty) => {
        impl Int for $t {
            const LO: i64 = <$t>::MIN as i64;
            const HI: i64 = <$t>::MAX as i64;
            fn sat(v: i64) -> Self {
                v.clamp(Self::LO, Self::HI) as $t
            }
        }
    };
}
int!(i8);
int!(i16);
int!(i32);

/// `(x + 2^(t−1)) >> t` (arithmetic shift: round half up), 1 ≤ t ≤ 62, computed as
/// `(x >> t) + bit t−1 of x`, which never overflows.
pub const fn rshr(x: i64, t: u32) -> i64 {
    let t = shift(t);
    (x >> t) + ((x >> (t - 1)) & 1)
}

/// [`rshr`] on i128 (the wide products of [`Requant::apply_wide`]).
const fn rshr128(x: i128, t: u32) -> i128 {
    let t = shift(t);
    (x >> t) + ((x >> (t - 1)) & 1)
}

/// A shift clamped to 1..=62, the range [`rshr`] is defined on.
const fn shift(t: u32) -> u32 {
    if t == 0 {
        1
    } else if t > 62 {
        62
    } else {
        t
    }
}

/// A multiplier M = m·2^−t of the scheme: m ∈ [2^30, 2^31), 1 ≤ t ≤ 62 (only valid pairs
/// can be made, so applying one never fails).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Requant {
    m: i64,
    t: u32,
}

impl Requant {
    /// The pair `(m, t)` as stored, or `None` outside the scheme's range.
    pub const fn new(m: i32, t: i32) -> Option<Self> {
        if m >= 1 << 30 && t >= 1 && t <= 62 {
            Some(Self {
                m: m as i64,
                t: t as u32,
            })
        } else {
            None
        }
    }

    /// The pair (m, t).
    pub const fn parts(self) -> (i64, u32) {
        (self.m, self.t)
    }

    /// `rshr(acc · m, t)` of an i32 accumulator (|acc · m| < 2^62: exact in i64).
    pub const fn apply(self, acc: i32) -> i64 {
        rshr(acc as i64 * self.m, self.t)
    }

    /// `rshr(v · m, t)` of a wide value (the lookup's interpolation, the add's sum): the
    /// product in i128, the result saturated to i64 (every caller saturates further). A
    /// product that fits i64 (every one a calibrated network makes) is shifted there: the
    /// same value, without the i128 multiply.
    pub const fn apply_wide(self, v: i64) -> i64 {
        match v.checked_mul(self.m) {
            Some(p) => rshr(p, self.t),
            None => sat64(rshr128(v as i128 * self.m as i128, self.t)),
        }
    }
}

/// `v` saturated to i64.
const fn sat64(v: i128) -> i64 {
    if v > i64::MAX as i128 {
        i64::MAX
    } else if v < i64::MIN as i128 {
        i64::MIN
    } else {
        v as i64
    }
}

/// `sign(n) · ((2|n| + d) / (2d))` for d > 0 (half away from zero); d ≤ 0 gives 0.
pub const fn div_round(n: i64, d: i64) -> i64 {
    if d <= 0 {
        return 0;
    }
    let (a, d) = ((n as i128).abs(), d as i128);
    let q = (2 * a + d) / (2 * d);
    let q = if n < 0 { -q } else { q };
    // |q| ≤ |n| + 1: only n = i64::MIN, d = 1 leaves i64 (by one, then −2^63 is exact).
    sat64(q)
}

/// A zero point as stored (an i32 that must lie in i8).
pub fn zero_point(v: i32) -> Option<i32> {
    (-128..=127).contains(&v).then_some(v)
}

#[cfg(test)]
mod tests {
    use super::testing::Rng;
    use super::*;

    /// The scheme's formulas in i128 with plain shifts.
    fn rshr_def(x: i128, t: u32) -> i128 {
        (x + (1i128 << (t - 1))) >> t
    }

    #[test]
    fn rshr_rounds_half_up_on_the_whole_range() {
        let mut rng = Rng::new(1);
        let edges = [
            0,
            1,
            -1,
            2,
            -2,
            3,
            -3,
            i64::MAX,
            i64::MIN,
            i64::MAX - 1,
            i64::MIN + 1,
        ];
        for t in 1..=62 {
            for &x in &edges {
                assert_eq!(rshr(x, t) as i128, rshr_def(x as i128, t), "{x} {t}");
            }
            for _ in 0..200 {
                let x = rng.i64();
                assert_eq!(rshr(x, t) as i128, rshr_def(x as i128, t), "{x} {t}");
                let x = rng.range(-1 << 20, 1 << 20);
                assert_eq!(rshr(x, t) as i128, rshr_def(x as i128, t), "{x} {t}");
            }
        }
        // Half up: −2.5 → −2, 2.5 → 3, −0.5 → 0.
        assert_eq!((rshr(-5, 1), rshr(5, 1), rshr(-1, 1)), (-2, 3, 0));
    }

    #[test]
    fn requant_is_a_single_rounding_of_the_exact_product() {
        let mut rng = Rng::new(2);
        assert_eq!(Requant::new((1 << 30) - 1, 5), None);
        assert_eq!(Requant::new(1 << 30, 0), None);
        assert_eq!(Requant::new(1 << 30, 63), None);
        assert_eq!(Requant::new(i32::MIN, 5), None);
        for _ in 0..5000 {
            let m = rng.range(1 << 30, (1 << 31) - 1) as i32;
            let t = rng.range(1, 62) as u32;
            let q = Requant::new(m, t as i32).unwrap();
            let acc = match rng.below(4) {
                0 => [i32::MIN, i32::MAX, 0, -1][rng.below(4) as usize],
                _ => rng.i64() as i32,
            };
            assert_eq!(q.apply(acc) as i128, rshr_def(acc as i128 * m as i128, t));
            // Products on both sides of i64's edge, where apply_wide leaves i64 for i128.
            let edge = [i64::MAX / m as i64, i64::MIN / m as i64][rng.below(2) as usize];
            for v in [rng.i64() >> rng.below(40), edge, edge + 1, edge - 1] {
                let want =
                    rshr_def(v as i128 * m as i128, t).clamp(i64::MIN as i128, i64::MAX as i128);
                assert_eq!(q.apply_wide(v) as i128, want, "{v} {m} {t}");
            }
            assert_eq!(q.apply_wide(acc as i64), q.apply(acc));
        }
    }

    #[test]
    fn div_round_is_half_away_from_zero() {
        let mut rng = Rng::new(3);
        let cases = [
            (5, 2, 3),
            (-5, 2, -3),
            (4, 2, 2),
            (1, 3, 0),
            (2, 3, 1),
            (-2, 3, -1),
        ];
        for (n, d, q) in cases {
            assert_eq!(div_round(n, d), q, "{n}/{d}");
        }
        for _ in 0..5000 {
            let n = rng.i64() >> rng.below(63);
            let d = (rng.i64() >> rng.below(63)).unsigned_abs().max(1) as i64;
            // The definition: the nearest integer to n/d, ties away from zero, exactly.
            let (nn, dd) = (n as i128, d as i128);
            let fl = nn.div_euclid(dd);
            let rem2 = 2 * nn.rem_euclid(dd);
            let want = match rem2.cmp(&dd) {
                core::cmp::Ordering::Less => fl,
                core::cmp::Ordering::Greater => fl + 1,
                core::cmp::Ordering::Equal if nn >= 0 => fl + 1,
                core::cmp::Ordering::Equal => fl,
            };
            assert_eq!(div_round(n, d) as i128, want, "{n}/{d}");
        }
        assert_eq!((div_round(7, 0), div_round(i64::MIN, 1)), (0, i64::MIN));
    }
}
