//! Element-wise operations, in place on the scratch buffer.

use crate::Error;
use crate::arena::{Arena, Map};

/// Applies `f` to every element of `x`.
pub fn map(arena: &mut Arena, x: Map, f: impl Fn(f32) -> f32) -> Result<(), Error> {
    if !arena.planning() {
        arena.get_mut(x)?.iter_mut().for_each(|v| *v = f(*v));
    }
    Ok(())
}

pub fn relu(v: f32) -> f32 {
    v.max(0.0)
}

/// burn-flex's form: exp of a non-positive argument only, so neither side overflows.
pub fn sigmoid(v: f32) -> f32 {
    if v >= 0.0 {
        1.0 / (1.0 + libm::expf(-v))
    } else {
        let e = libm::expf(v);
        e / (1.0 + e)
    }
}

pub fn tanh(v: f32) -> f32 {
    libm::tanhf(v)
}

/// dst ← f(dst, src) element-wise; equal lengths.
pub fn zip(
    arena: &mut Arena,
    dst: Map,
    src: Map,
    f: impl Fn(f32, f32) -> f32,
) -> Result<(), Error> {
    if dst.len() != src.len() {
        return Err(Error::Layout);
    }
    if !arena.planning() {
        let (d, s) = arena.pair(dst, src)?;
        d.iter_mut().zip(s).for_each(|(d, &s)| *d = f(*d, s));
    }
    Ok(())
}
