//! 2-D convolution with PyTorch's padding rule (k/2 zeros on every side), as the trainer's
//! `Conv` computes it. The inputs are a list of maps read as one channel-concatenated input, so
//! the GRU's `[h, x]` and the decoder's dense skips are never copied together.

use crate::Error;
use crate::arena::{Arena, Map, copy_slice, view};
use crate::file::Tensor;

/// Output side of a k×k convolution with padding k/2 and `stride` over `n` pixels.
pub const fn out_side(n: usize, k: usize, stride: usize) -> usize {
    (n + 2 * (k / 2) - k) / stride + 1
}

/// `weight` [cout, cin, k, k] over the concatenation of `inputs` (equal sizes, Σc = cin), plus
/// `bias` [cout]. Weights and accumulators of a block of output channels live above the output.
pub fn conv2d(
    arena: &mut Arena,
    inputs: &[Map<f32>],
    weight: &Tensor,
    bias: Option<&Tensor>,
    stride: usize,
) -> Result<Map<f32>, Error> {
    let [cout, cin, kh, kw] = weight.shape.dims;
    let first = inputs.first().ok_or(Error::LAYOUT)?;
    let (h, w) = (first.h, first.w);
    let given: usize = inputs.iter().map(|m| m.c).sum();
    if kh != kw
        || kh == 0
        || stride == 0
        || given != cin
        || inputs.iter().any(|m| !m.same_size(first))
    {
        return Err(Error::LAYOUT);
    }
    let k = kh;
    if h + 2 * (k / 2) < k || w + 2 * (k / 2) < k {
        return Err(Error::LAYOUT);
    }
    let (ho, wo) = (out_side(h, k, stride), out_side(w, k, stride));
    let out = arena.alloc::<f32>(cout, ho, wo)?;
    let block = BLOCK.min(cout);
    let wlen = cin * k * k;
    // Weights of `block` output channels and one accumulator row per channel.
    let tmp = arena.alloc::<f32>(1, block, wlen + wo)?;
    if arena.planning() {
        arena.release(tmp.off);
        return Ok(out);
    }
    let (lo, dst, tmp_buf) = arena.io2(out, tmp)?;
    let (weights, acc) = tmp_buf
        .split_at_mut_checked(block * wlen)
        .ok_or(Error::LAYOUT)?;
    let g = Geometry { w, wo, k, stride };
    for o0 in (0..cout).step_by(block.max(1)) {
        let n = block.min(cout - o0);
        weight.read(o0 * wlen, weights.get_mut(..n * wlen).ok_or(Error::LAYOUT)?)?;
        let mut b = [0.0f32; BLOCK];
        if let Some(bias) = bias {
            bias.read(o0, b.get_mut(..n).ok_or(Error::LAYOUT)?)?;
        }
        for oy in 0..ho {
            for (j, &b) in b.iter().take(n).enumerate() {
                acc.get_mut(j * wo..(j + 1) * wo)
                    .ok_or(Error::LAYOUT)?
                    .fill(b);
            }
            let mut ci = 0;
            for m in inputs {
                for plane in view(lo, *m)?.chunks_exact(m.plane().max(1)) {
                    for ky in 0..k {
                        let Some(iy) = (oy * stride + ky).checked_sub(k / 2).filter(|&y| y < h)
                        else {
                            continue;
                        };
                        let row = plane.get(iy * w..(iy + 1) * w).ok_or(Error::LAYOUT)?;
                        for (j, a) in acc.chunks_exact_mut(wo.max(1)).take(n).enumerate() {
                            let at = j * wlen + (ci * k + ky) * k;
                            let taps = weights.get(at..at + k).ok_or(Error::LAYOUT)?;
                            accumulate_row(a, row, taps, &g);
                        }
                    }
                    ci += 1;
                }
            }
            for (j, a) in acc.chunks_exact(wo.max(1)).take(n).enumerate() {
                let at = ((o0 + j) * ho + oy) * wo;
                copy_slice(dst.get_mut(at..at + wo).ok_or(Error::LAYOUT)?, a)?;
            }
        }
    }
    arena.release(tmp.off);
    Ok(out)
}

/// Output channels computed together: each input row is read once per block while it is in
/// L1, and the block's accumulator rows stay there too (the planes of a 1248×384 input do not).
const BLOCK: usize = 8;

/// Sizes of one input row → output row pass.
struct Geometry {
    w: usize,
    wo: usize,
    k: usize,
    stride: usize,
}

/// out[ox] += Σ_kx taps[kx] · row[ox·s + kx − p] over the columns whose tap falls inside the
/// row (the zero padding contributes nothing). Per output value the sum runs over input
/// channels, then kernel rows, then kernel columns, in that order. Inlined into conv2d's
/// loops, as the optimiser did on its own before conv2d's checks grew it: as calls, it and
/// `accumulate_row_3x1` cost the f32 forward 36 % more instructions.
#[inline(always)]
fn accumulate_row(out: &mut [f32], row: &[f32], taps: &[f32], g: &Geometry) {
    if let ([w0, w1, w2], 1, true) = (taps, g.stride, g.w >= 2 && out.len() == g.w) {
        return accumulate_row_3x1(out, row, [*w0, *w1, *w2]);
    }
    let (p, stride) = (g.k / 2, g.stride.max(1));
    for (kx, &wv) in taps.iter().enumerate() {
        // Output columns whose input column ox·s + kx − p lies in [0, w).
        let x_lo = (p.saturating_sub(kx)).div_ceil(stride);
        let x_hi = ((g.w + p).saturating_sub(kx)).div_ceil(stride).min(g.wo);
        if x_lo >= x_hi {
            continue;
        }
        let start = x_lo * stride + kx - p;
        let (Some(dst), Some(src)) = (out.get_mut(x_lo..x_hi), row.get(start..)) else {
            continue;
        };
        if stride == 1 {
            for (o, &i) in dst.iter_mut().zip(src) {
                *o += wv * i;
            }
        } else {
            // Every stride-th input, as `step_by` would give them, but in a loop LLVM keeps in
            // registers (its `step_by` loop reloads the stride and bounds from the stack each
            // step, which made the strided convs' speed depend on stack addresses).
            // Not a `zip`: its constructor divides by the chunk size (a panic path).
            let mut inputs = src.chunks(stride);
            for o in dst.iter_mut() {
                let Some(&i) = inputs.next().and_then(|c| c.first()) else {
                    break;
                };
                *o += wv * i;
            }
        }
    }
}

/// The 3-wide, stride-1 case (most of the network's convolutions) with the three taps fused
/// into one pass: one store per output instead of three. The sum per output runs in the same
/// order as the generic loop (kx = 0, 1, 2), so the result is bit-identical. Inlined for the
/// reason `accumulate_row` is.
#[inline(always)]
fn accumulate_row_3x1(out: &mut [f32], row: &[f32], [w0, w1, w2]: [f32; 3]) {
    let n = out.len();
    let (Some(first), Some(&r0), Some(&r1)) = (out.first_mut(), row.first(), row.get(1)) else {
        return;
    };
    *first += w1 * r0;
    *first += w2 * r1;
    if crate::ops::simd::row_3x1_interior(out, row, [w0, w1, w2]) {
        // the interior done with FMA (one rounding per tap instead of two)
    } else if let (Some(inner), Some(a), Some(b), Some(c)) = (
        out.get_mut(1..n - 1),
        row.get(..n - 2),
        row.get(1..n - 1),
        row.get(2..n),
    ) {
        for (((o, &a), &b), &c) in inner.iter_mut().zip(a).zip(b).zip(c) {
            *o = *o + w0 * a + w1 * b + w2 * c;
        }
    }
    if let (Some(last), Some(&a), Some(&b)) = (out.last_mut(), row.get(n - 2), row.get(n - 1)) {
        *last += w0 * a;
        *last += w1 * b;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::Shape;
    use crate::file::DType;

    /// An f32 tensor over `bytes` (little-endian `values`).
    pub(crate) fn tensor<'a>(bytes: &'a mut [u8], values: &[f32], dims: &[usize]) -> Tensor<'a> {
        for (b, v) in bytes.chunks_exact_mut(4).zip(values) {
            b.copy_from_slice(&v.to_le_bytes());
        }
        Tensor {
            name: "t",
            dtype: DType::F32,
            shape: Shape::new(dims),
            data: bytes,
        }
    }

    /// The definition, one output value at a time.
    fn naive(
        x: &[f32],
        [c, h, w]: [usize; 3],
        wt: &[f32],
        cout: usize,
        k: usize,
        s: usize,
    ) -> [f32; 64] {
        let (ho, wo) = (out_side(h, k, s), out_side(w, k, s));
        let p = k as i64 / 2;
        let mut out = [0.0; 64];
        for o in 0..cout {
            for oy in 0..ho {
                for ox in 0..wo {
                    let mut acc = 0.0;
                    for ci in 0..c {
                        for ky in 0..k {
                            for kx in 0..k {
                                let iy = (oy * s + ky) as i64 - p;
                                let ix = (ox * s + kx) as i64 - p;
                                if iy >= 0 && ix >= 0 && (iy as usize) < h && (ix as usize) < w {
                                    acc += wt[((o * c + ci) * k + ky) * k + kx]
                                        * x[(ci * h + iy as usize) * w + ix as usize];
                                }
                            }
                        }
                    }
                    out[(o * ho + oy) * wo + ox] = acc;
                }
            }
        }
        out
    }

    #[test]
    fn matches_the_definition_for_split_inputs_strides_and_kernels() {
        let x: [f32; 2 * 5 * 4] = core::array::from_fn(|i| ((i * 7 % 11) as f32 - 5.0) * 0.25);
        for (k, s) in [(1, 1), (3, 1), (3, 2), (7, 2), (1, 2)] {
            let cout = 2;
            let wt: [f32; 2 * 2 * 49] = core::array::from_fn(|i| ((i * 5 % 13) as f32 - 6.0) * 0.1);
            let wt = &wt[..cout * 2 * k * k];
            let mut bytes = [0u8; 4 * 2 * 2 * 49];
            let weight = tensor(&mut bytes[..wt.len() * 4], wt, &[cout, 2, k, k]);
            let mut buf = [0.0f32; 256];
            let mut arena = Arena::new(&mut buf, 4);
            // The two input channels as two separate maps (the concatenation path).
            let a = arena.put::<f32>((1, 5, 4), &x[..20]);
            let b = arena.put::<f32>((1, 5, 4), &x[20..]);
            let out = conv2d(&mut arena, &[a, b], &weight, None, s).unwrap();
            let want = naive(&x, [2, 5, 4], wt, cout, k, s);
            assert_eq!((out.h, out.w), (out_side(5, k, s), out_side(4, k, s)));
            for (i, (g, w)) in arena.get(out).unwrap().iter().zip(want).enumerate() {
                assert!((g - w).abs() < 1e-5, "k {k} s {s} element {i}: {g} vs {w}");
            }
        }
    }
}
