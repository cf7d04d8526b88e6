//! Element-wise operators of the scheme: the Add (residual join, FFA fusion), the requant
//! point (a wide map to int8), in-place maps and zips, and the segmentation arg-max.

use super::{Requant, zero_point};
use crate::Error;
use crate::arena::{Arena, Map, view};
use crate::exec::in_parts;
use crate::file::Tensor;
use crate::int8::ops::Int;
use crate::name::Name;

fn bad(t: &Tensor) -> Error {
    Error::QuantParam {
        name: Name::from(t.name),
    }
}

/// An Add's integers `A.add` = (z_x, m_x, t_x, z_y, m_y, t_y, m_o, t_o, z_o).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AddParams {
    zx: i32,
    x: Requant,
    zy: i32,
    y: Requant,
    o: Requant,
    zo: i32,
}

impl AddParams {
    /// From an I32 [9] tensor; `QuantParam` for a value outside the scheme.
    pub fn read(t: &Tensor) -> Result<Self, Error> {
        let mut v = [0i32; 9];
        for (i, v) in v.iter_mut().enumerate() {
            *v = t.i32_at(i)?;
        }
        let [zx, mx, tx, zy, my, ty, mo, to, zo] = v;
        let z = |z| zero_point(z).ok_or_else(|| bad(t));
        let q = |m, s| Requant::new(m, s).ok_or_else(|| bad(t));
        Ok(Self {
            zx: z(zx)?,
            x: q(mx, tx)?,
            zy: z(zy)?,
            y: q(my, ty)?,
            o: q(mo, to)?,
            zo: z(zo)?,
        })
    }

    /// The output zero point (the lower clamp of a residual join's ReLU).
    pub fn zero(&self) -> i32 {
        self.zo
    }

    /// `clamp(requant(x' + y', m_o, t_o) + z_o, lo, 127)` with
    /// x' = requant((x − z_x) << 20, m_x, t_x), y' likewise.
    pub fn apply(&self, x: i8, y: i8, lo: i32) -> i8 {
        self.join(
            rescaled(self.x, self.zx, x),
            rescaled(self.y, self.zy, y),
            lo,
        )
    }

    /// The output of the rescaled inputs x', y'.
    fn join(&self, xs: i64, ys: i64, lo: i32) -> i8 {
        let o = self.o.apply_wide(xs.saturating_add(ys));
        // max/min, not clamp: clamp panics for lo > 127.
        o.saturating_add(self.zo.into()).max(lo.into()).min(127) as i8
    }
}

/// requant((v − z) << 20, q): an input of the Add in the sum's scale.
fn rescaled(q: Requant, z: i32, v: i8) -> i64 {
    q.apply((i32::from(v) - z) << 20)
}

/// [`rescaled`] of every int8 code, indexed by `v as u8` (the two requants per element cost
/// more than the sum's).
fn rescale_table(q: Requant, z: i32) -> [i64; 256] {
    core::array::from_fn(|i| rescaled(q, z, i as u8 as i8))
}

/// x ⊕ y written over `x` (`into_x`) or `y`; with `relu` the output is clamped at z_o.
pub fn add(
    arena: &mut Arena,
    p: &AddParams,
    x: Map<i8>,
    y: Map<i8>,
    into_x: bool,
    relu: bool,
) -> Result<Map<i8>, Error> {
    if x.len() != y.len() {
        return Err(Error::LAYOUT);
    }
    let lo = if relu { p.zo } else { -128 };
    if arena.planning() {
        return Ok(if into_x { x } else { y });
    }
    let (dst, other) = match into_x {
        true => (x, y),
        false => (y, x),
    };
    let exec = arena.executor();
    let (d, s) = arena.pair(dst, other)?;
    let (tx, ty) = (rescale_table(p.x, p.zx), rescale_table(p.y, p.zy));
    let (td, ts) = if into_x { (&tx, &ty) } else { (&ty, &tx) };
    in_parts(exec, (d, s), (1, 1), &|_, d, s| {
        for (d, &s) in d.iter_mut().zip(s) {
            let at = |t: &[i64; 256], v: i8| t.get(usize::from(v as u8)).copied().unwrap_or(0);
            let (dv, sv) = (at(td, *d), at(ts, s));
            let (xs, ys) = if into_x { (dv, sv) } else { (sv, dv) };
            *d = p.join(xs, ys, lo);
        }
        Ok(())
    })?;
    Ok(dst)
}

/// A requant point `R`: `sat8(requant(v, m, t) + zero)`, one (m, t) per level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    rq: Requant,
    zero: i32,
}

impl Point {
    /// Level `level` of `R.requant` [n, 2] with `R.zero` [1].
    pub fn read(requant: &Tensor, zero: &Tensor, level: usize) -> Result<Self, Error> {
        let (m, t) = (requant.i32_at(2 * level)?, requant.i32_at(2 * level + 1)?);
        Ok(Self {
            rq: Requant::new(m, t).ok_or_else(|| bad(requant))?,
            zero: zero_point(zero.i32_at(0)?).ok_or_else(|| bad(zero))?,
        })
    }

    pub const fn new(rq: Requant, zero: i32) -> Self {
        Self { rq, zero }
    }

    pub fn zero(&self) -> i32 {
        self.zero
    }

    pub fn apply(&self, v: i32) -> i8 {
        i8::sat(self.rq.apply(v).saturating_add(self.zero.into()))
    }

    pub fn apply_wide(&self, v: i64) -> i8 {
        i8::sat(self.rq.apply_wide(v).saturating_add(self.zero.into()))
    }
}

/// The point applied to every element of `v` (i16 or i32), as a new int8 map.
pub fn point<T: Int>(arena: &mut Arena, p: &Point, v: Map<T>) -> Result<Map<i8>, Error> {
    let out = arena.alloc::<i8>(v.c, v.h, v.w)?;
    if arena.planning() {
        return Ok(out);
    }
    let (lo, dst) = arena.io(out)?;
    for (d, &s) in dst.iter_mut().zip(view(lo, v)?) {
        *d = p.apply(Into::<i64>::into(s) as i32);
    }
    Ok(out)
}

/// The GRU's Q0.15 product `rshr(a·b, 15)` (r·h).
pub fn q15_mul(a: i16, b: i16) -> i16 {
    i16::sat(super::rshr(i64::from(a) * i64::from(b), 15))
}

/// The GRU's new state `sat16(h + rshr(z·(q − h), 15))`.
pub fn gru_blend(h: i16, z: i16, q: i16) -> i16 {
    let (h, d) = (i64::from(h), i64::from(q) - i64::from(h));
    i16::sat(h + super::rshr(i64::from(z) * d, 15))
}

/// A gate's pre-activation `sat16(conv + context)` (both Q3.12).
pub fn sat_add16(a: i16, b: i16) -> i16 {
    a.saturating_add(b)
}

/// The class of the largest logit, the lowest class among equal ones (0 for none).
pub fn argmax(logits: impl Iterator<Item = i8>) -> u8 {
    let mut best = (0u8, i8::MIN);
    for (c, v) in logits.enumerate() {
        if c == 0 || v > best.1 {
            best = (c as u8, v);
        }
    }
    best.0
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::Shape;
    use crate::file::DType;
    use crate::int8::ALIGN;
    use crate::int8::ops::testing::Rng;
    use std::vec::Vec;

    fn tensor<'a>(name: &'a str, bytes: &'a [u8], n: usize) -> Tensor<'a> {
        Tensor {
            name,
            dtype: DType::I32,
            shape: Shape::new(&[n]),
            data: bytes,
        }
    }

    fn le(v: &[i32]) -> Vec<u8> {
        v.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    /// requant as the scheme writes it, exactly.
    fn rq(v: i128, m: i32, t: i32) -> i128 {
        (v * m as i128 + (1i128 << (t - 1))) >> t
    }

    #[test]
    fn add_matches_the_definition() {
        let mut rng = Rng::new(11);
        for case in 0..400 {
            let z =
                |rng: &mut Rng| [-128, 127, 0, rng.range(-128, 127)][rng.below(4) as usize] as i32;
            let m = |rng: &mut Rng| rng.range(1 << 30, (1 << 31) - 1) as i32;
            let (zx, zy, zo) = (z(&mut rng), z(&mut rng), z(&mut rng));
            let (mx, my, mo) = (m(&mut rng), m(&mut rng), m(&mut rng));
            // Scales: s_c = 2·max → M_x, M_y ≤ 1/2 (t ≥ 32); M_o sometimes saturating.
            let (tx, ty) = (rng.range(32, 36) as i32, rng.range(32, 36) as i32);
            let to = rng.range(10, 30) as i32;
            let stored = le(&[zx, mx, tx, zy, my, ty, mo, to, zo]);
            let p = AddParams::read(&tensor("a.add", &stored, 9)).unwrap();
            let n = rng.range(1, 40) as usize;
            let xs: Vec<i8> = (0..n).map(|_| rng.i8_edgy(zx)).collect();
            let ys: Vec<i8> = (0..n).map(|_| rng.i8_edgy(zy)).collect();
            let (into_x, relu) = (case % 2 == 0, case % 3 == 0);
            let mut buf = [0.0f32; 64];
            let mut arena = Arena::new(&mut buf, ALIGN);
            let x = arena.alloc::<i8>(1, 1, n).unwrap();
            let y = arena.alloc::<i8>(1, 1, n).unwrap();
            arena.get_mut(x).unwrap().copy_from_slice(&xs);
            arena.get_mut(y).unwrap().copy_from_slice(&ys);
            let out = add(&mut arena, &p, x, y, into_x, relu).unwrap();
            assert_eq!(out, if into_x { x } else { y });
            let lo = if relu { zo } else { -128 } as i128;
            for (i, &got) in arena.get(out).unwrap().iter().enumerate() {
                let xp = rq(((xs[i] as i128) - zx as i128) << 20, mx, tx);
                let yp = rq(((ys[i] as i128) - zy as i128) << 20, my, ty);
                let want = (rq(xp + yp, mo, to) + zo as i128).clamp(lo, 127);
                assert_eq!(got as i128, want, "case {case} element {i}");
            }
        }
        let bad = le(&[0, 1 << 30, 0, 0, 1 << 30, 3, 1 << 30, 3, 0]);
        assert_eq!(
            AddParams::read(&tensor("a.add", &bad, 9)),
            Err(Error::QuantParam {
                name: Name::from("a.add")
            })
        );
        let bad = le(&[128, 1 << 30, 3, 0, 1 << 30, 3, 1 << 30, 3, 0]);
        assert!(AddParams::read(&tensor("a.add", &bad, 9)).is_err());
        assert!(AddParams::read(&tensor("a.add", &bad[..32], 8)).is_err());
    }

    #[test]
    fn points_saturate_to_int8() {
        let mut rng = Rng::new(12);
        for _ in 0..200 {
            let (m, t) = (
                rng.range(1 << 30, (1 << 31) - 1) as i32,
                rng.range(1, 40) as i32,
            );
            let z = [-128, 127, 0, rng.range(-128, 127)][rng.below(4) as usize] as i32;
            let (r, zb) = (le(&[7, 9, m, t]), le(&[z]));
            let p = Point::read(&tensor("r", &r, 4), &tensor("z", &zb, 1), 1).unwrap();
            let n = rng.range(1, 30) as usize;
            let vs: Vec<i32> = (0..n)
                .map(|_| match rng.below(5) {
                    0 => i32::MIN,
                    1 => i32::MAX,
                    _ => (rng.i64() >> rng.below(40)) as i32,
                })
                .collect();
            let mut buf = [0.0f32; 64];
            let mut arena = Arena::new(&mut buf, ALIGN);
            let v = arena.put::<i32>((1, 1, n), &vs);
            let out = point(&mut arena, &p, v).unwrap();
            for (&got, &v) in arena.get(out).unwrap().iter().zip(&vs) {
                assert_eq!(
                    got as i128,
                    (rq(v as i128, m, t) + z as i128).clamp(-128, 127)
                );
                assert_eq!(p.apply_wide(v.into()), got);
            }
        }
        // Level 0's pair (7, 9) is not a valid multiplier.
        let (r, zb) = (le(&[7, 9]), le(&[0]));
        assert!(Point::read(&tensor("r", &r, 2), &tensor("z", &zb, 1), 0).is_err());
    }

    #[test]
    fn gru_arithmetic_matches_the_definition_at_the_edges() {
        let mut rng = Rng::new(14);
        let edges = [
            i16::MIN,
            i16::MIN + 1,
            -16384,
            -1,
            0,
            1,
            16384,
            i16::MAX - 1,
            i16::MAX,
        ];
        let check = |a: i16, b: i16, c: i16| {
            let r = |v: i64| (v + (1 << 14)) >> 15;
            let sat = |v: i64| v.clamp(-32768, 32767);
            assert_eq!(q15_mul(a, b) as i64, sat(r(a as i64 * b as i64)), "{a}·{b}");
            let blend = sat(a as i64 + r(b as i64 * (c as i64 - a as i64)));
            assert_eq!(gru_blend(a, b, c) as i64, blend, "h {a} z {b} q {c}");
            assert_eq!(sat_add16(a, b) as i64, sat(a as i64 + b as i64));
        };
        for &a in &edges {
            for &b in &edges {
                for &c in &edges {
                    check(a, b, c);
                }
            }
        }
        for _ in 0..20_000 {
            check(rng.i16_edgy(), rng.i16_edgy(), rng.i16_edgy());
        }
        // −1 · −1 in Q0.15 saturates at 32767; z = 1.0 (32767) almost replaces h by q.
        assert_eq!(q15_mul(i16::MIN, i16::MIN), i16::MAX);
        assert_eq!(gru_blend(-32768, 32767, 32767), 32765);
    }

    #[test]
    fn argmax_takes_the_lowest_of_equal_maxima() {
        assert_eq!(argmax([3i8, 7, 7, -1].into_iter()), 1);
        assert_eq!(argmax([-128i8, -128].into_iter()), 0);
        assert_eq!(argmax([-128i8, -127, 127, 127].into_iter()), 2);
        assert_eq!(argmax(core::iter::empty()), 0);
        let mut rng = Rng::new(13);
        for _ in 0..500 {
            let v: Vec<i8> = (0..rng.range(1, 20))
                .map(|_| rng.range(-3, 3) as i8)
                .collect();
            let max = *v.iter().max().unwrap();
            let first = v.iter().position(|&x| x == max).unwrap();
            assert_eq!(argmax(v.iter().copied()) as usize, first);
        }
    }
}
