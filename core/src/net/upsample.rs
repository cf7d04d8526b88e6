//! RAFT's convex upsampling (architecture §3.5; trainer `model/upsample.rs`): each
//! full-resolution pixel is a softmax-weighted combination of the 3×3 low-resolution
//! neighbourhood of its parent, zero-padded at the border. The walk over pixels and
//! sub-pixels is here; each arithmetic's [`Arith::convex`] combines one neighbourhood.

use crate::Error;
use crate::arena::{Arena, view};
use crate::arith::{Arith, Disp, Feat};
use crate::exec::in_parts;

/// −(convex upsampling of f·flow): positive disparity [1, f·h, f·w] from the x-flow [1, h, w]
/// and the mask logits [9·f², h, w] (channel k·f² + i·f + j: neighbour k, row-major over the
/// 3×3 neighbourhood, of sub-pixel (i, j)).
pub fn disparity<A: Arith>(
    arena: &mut Arena,
    up: &A::Upsampling,
    (flow, mask): (Disp<A>, Feat<A>),
    f: usize,
) -> Result<Disp<A>, Error> {
    let (h, w) = (flow.h, flow.w);
    if mask.c != 9 * f * f || !mask.same_size(&flow) || flow.c != 1 {
        return Err(Error::LAYOUT);
    }
    let out = arena.alloc::<A::Disp>(1, f * h, f * w)?;
    if arena.planning() {
        return Ok(out);
    }
    let exec = arena.executor();
    let (lo, dst) = arena.io(out)?;
    let (flow, mask) = (view(lo, flow)?, view(lo, mask)?);
    let plane = h * w;
    // Low-resolution rows shared between the workers: row y writes output rows y·f … + f.
    in_parts(exec, (dst, &[(); 0]), (f * f * w, 0), &|first, dst, _| {
        for r in 0..dst.len() / (f * f * w).max(1) {
            let y = first.wrapping_add(r);
            for x in 0..w {
                let p = y * w + x;
                // The 3×3 neighbourhood of the field, row-major, zero outside.
                let mut nb = [A::Disp::default(); 9];
                for (k, v) in nb.iter_mut().enumerate() {
                    let (yy, xx) = ((y + k / 3).wrapping_sub(1), (x + k % 3).wrapping_sub(1));
                    if yy < h && xx < w {
                        *v = flow.get(yy * w + xx).copied().ok_or(Error::LAYOUT)?;
                    }
                }
                for s in 0..f * f {
                    let mut logits = [A::Feat::default(); 9];
                    for (k, l) in logits.iter_mut().enumerate() {
                        let at = (k * f * f + s) * plane + p;
                        *l = mask.get(at).copied().ok_or(Error::LAYOUT)?;
                    }
                    let (i, j) = (s / f.max(1), s % f.max(1));
                    let at = (r * f + i) * f * w + x * f + j;
                    *dst.get_mut(at).ok_or(Error::LAYOUT)? = A::convex(up, f, &nb, &logits);
                }
            }
        }
        Ok(())
    })?;
    Ok(out)
}
