//! The exporter-made tables: σ and tanh (I16 [513] over the Q3.12 range, interpolated
//! linearly, Q0.15 out) and the convex upsampling's exp table (I32 [256]).

use super::rshr;
use crate::Error;
use crate::file::Tensor;
use crate::name::Name;

/// Entries of a σ/tanh table: 512 steps of 128 Q3.12 units and the end point.
pub const ENTRIES: usize = 513;
/// Entries of the exp table (logit differences 0..=255).
pub const EXP_ENTRIES: usize = 256;

/// Copies `src` into `dst` as far as both go; how many values were copied.
fn fill<T>(dst: &mut [T], src: impl Iterator<Item = T>) -> usize {
    let mut n = 0;
    for (d, s) in dst.iter_mut().zip(src) {
        *d = s;
        n += 1;
    }
    n
}

/// A σ or tanh table, copied out of the file once per use.
pub struct Table([i16; ENTRIES]);

impl Table {
    pub fn read(t: &Tensor) -> Result<Self, Error> {
        let mut v = [0i16; ENTRIES];
        match fill(&mut v, t.i16s()?) {
            ENTRIES => Ok(Self(v)),
            _ => Err(Error::LAYOUT),
        }
    }

    pub const fn new(entries: [i16; ENTRIES]) -> Self {
        Self(entries)
    }

    /// g(x) for a Q3.12 `x`: u = x + 32768, j = u >> 7, f = u & 127,
    /// T[j] + rshr((T[j+1] − T[j])·f, 7); Q0.15.
    pub fn apply(&self, x: i16) -> i16 {
        let u = (i32::from(x) + 32768) as usize;
        let (j, f) = (u >> 7, (u & 127) as i64);
        let (Some(&a), Some(&b)) = (self.0.get(j), self.0.get(j + 1)) else {
            return self.0[ENTRIES - 1];
        };
        let (a, b) = (i64::from(a), i64::from(b));
        (a + rshr((b - a) * f, 7)).clamp(i16::MIN.into(), i16::MAX.into()) as i16
    }
}

/// E[i] = round(2^16·exp(−i·s_mask)); E[0] = 2^16 and every entry in [0, 2^16], so the
/// softmax's denominator is positive and its sums stay far inside i64.
pub struct ExpTable([i32; EXP_ENTRIES]);

impl ExpTable {
    pub fn read(t: &Tensor) -> Result<Self, Error> {
        let mut v = [0i32; EXP_ENTRIES];
        let n = fill(&mut v, t.i32s()?);
        Self::new(v)
            .filter(|_| n == EXP_ENTRIES)
            .ok_or(Error::QuantParam {
                name: Name::from(t.name),
            })
    }

    pub fn new(entries: [i32; EXP_ENTRIES]) -> Option<Self> {
        let ok = entries.first() == Some(&(1 << 16))
            && entries.iter().all(|e| (0..=1 << 16).contains(e));
        ok.then_some(Self(entries))
    }

    /// E[d] for d = max − x_k ∈ [0, 255].
    pub fn get(&self, d: u8) -> i64 {
        // Always present (256 entries): the optimiser drops the check.
        self.0.get(usize::from(d)).map_or(0, |&e| i64::from(e))
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::int8::ops::testing::Rng;

    /// A table as the exporter makes it: T[j] = sat16(round(2^15·g((128j − 32768)/2^12))).
    pub(crate) fn make(g: fn(f64) -> f64) -> Table {
        let mut t = [0i16; ENTRIES];
        for (j, v) in t.iter_mut().enumerate() {
            let x = (128.0 * j as f64 - 32768.0) / 4096.0;
            *v = (32768.0 * g(x)).round_ties_even().clamp(-32768.0, 32767.0) as i16;
        }
        Table::new(t)
    }

    pub(crate) fn sigmoid(x: f64) -> f64 {
        1.0 / (1.0 + (-x).exp())
    }

    #[test]
    fn interpolates_between_entries_on_the_whole_q3_12_range() {
        let mut rng = Rng::new(41);
        for g in [sigmoid as fn(f64) -> f64, f64::tanh] {
            let t = make(g);
            for x in (i16::MIN..=i16::MAX)
                .step_by(7)
                .chain([i16::MIN, -1, 0, 1, i16::MAX])
            {
                let u = x as i64 + 32768;
                let (j, f) = ((u / 128) as usize, u % 128);
                let (a, b) = (t.0[j] as i64, t.0[j + 1] as i64);
                // rshr by the definition: (v + 64) >> 7 with floor shift.
                let want = a + ((b - a) * f + 64).div_euclid(128);
                assert_eq!(t.apply(x) as i64, want, "{x}");
                // Within a few LSB of the real function (the table's step is 1/32).
                let real = 32768.0 * g(x as f64 / 4096.0);
                assert!((t.apply(x) as f64 - real).abs() < 24.0, "{x}");
            }
            // Entry points are exact.
            for j in 0..512 {
                let x = (128 * j as i64 - 32768) as i16;
                assert_eq!(t.apply(x), t.0[j]);
            }
        }
        // Arbitrary tables (steep, alternating, saturated) never leave i16.
        for _ in 0..50 {
            let t = Table::new(core::array::from_fn(|_| rng.i16_edgy()));
            for _ in 0..500 {
                let x = rng.i16_edgy();
                let u = x as i64 + 32768;
                let (a, b) = (
                    t.0[(u / 128) as usize] as i64,
                    t.0[(u / 128) as usize + 1] as i64,
                );
                assert_eq!(
                    t.apply(x) as i64,
                    a + ((b - a) * (u % 128) + 64).div_euclid(128)
                );
            }
        }
    }

    #[test]
    fn the_exp_table_is_checked() {
        let e: [i32; EXP_ENTRIES] =
            core::array::from_fn(|i| (65536.0 * (-(i as f64) * 0.05).exp()).round() as i32);
        assert!(ExpTable::new(e).is_some());
        let mut bad = e;
        bad[0] = 65535;
        assert!(ExpTable::new(bad).is_none());
        let mut bad = e;
        bad[9] = -1;
        assert!(ExpTable::new(bad).is_none());
        let mut bad = e;
        bad[9] = 65537;
        assert!(ExpTable::new(bad).is_none());
    }
}
