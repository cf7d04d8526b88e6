//! RAFT's convex upsampling (architecture §3.5; trainer `model/upsample.rs`): each
//! full-resolution pixel is a softmax-weighted combination of the 3×3 low-resolution
//! neighbourhood of its parent, zero-padded at the border.

use crate::Error;
use crate::arena::Arena;
use crate::arena::{Map, view};

/// −(convex upsampling of f·flow): positive disparity [1, f·h, f·w] from the x-flow [1, h, w]
/// and the mask logits [9·f², h, w] (channel k·f² + i·f + j: neighbour k of sub-pixel (i, j)).
pub fn disparity(
    arena: &mut Arena,
    flow: Map<f32>,
    mask: Map<f32>,
    f: usize,
) -> Result<Map<f32>, Error> {
    let (h, w) = (flow.h, flow.w);
    if mask.c != 9 * f * f || !mask.same_size(&flow) || flow.c != 1 {
        return Err(Error::Layout);
    }
    let out = arena.alloc::<f32>(1, f * h, f * w)?;
    if arena.planning() {
        return Ok(out);
    }
    let (lo, dst) = arena.io(out)?;
    let (flow, mask) = (view(lo, flow)?, view(lo, mask)?);
    let plane = h * w;
    let scale = f as f32;
    for y in 0..h {
        for x in 0..w {
            let p = y * w + x;
            // The 3×3 neighbourhood of f·flow, row-major, zero outside.
            let mut nb = [0.0f32; 9];
            for (k, v) in nb.iter_mut().enumerate() {
                let (yy, xx) = ((y + k / 3).wrapping_sub(1), (x + k % 3).wrapping_sub(1));
                if yy < h && xx < w {
                    *v = flow[yy * w + xx] * scale;
                }
            }
            for s in 0..f * f {
                let logit = |k: usize| mask[(k * f * f + s) * plane + p];
                let max = (0..9).map(logit).fold(f32::NEG_INFINITY, f32::max);
                let mut e = [0.0f32; 9];
                let mut sum = 0.0;
                for (k, e) in e.iter_mut().enumerate() {
                    *e = libm::expf(logit(k) - max);
                    sum += *e;
                }
                let up: f32 = e.iter().zip(&nb).map(|(e, v)| e / sum * v).sum();
                let (i, j) = (s / f, s % f);
                dst[(y * f + i) * f * w + x * f + j] = -up;
            }
        }
    }
    Ok(out)
}
