//! 2-D convolution with PyTorch's padding rule (k/2 zeros on every side), as the trainer's
//! `Conv` computes it. The inputs are a list of maps read as one channel-concatenated input, so
//! the GRU's `[h, x]` and the decoder's dense skips are never copied together.

use crate::Error;
use crate::arena::{Arena, Map, view};
use crate::file::Tensor;

/// Output side of a k×k convolution with padding k/2 and `stride` over `n` pixels.
pub const fn out_side(n: usize, k: usize, stride: usize) -> usize {
    (n + 2 * (k / 2) - k) / stride + 1
}

/// `weight` [cout, cin, k, k] over the concatenation of `inputs` (equal sizes, Σc = cin), plus
/// `bias` [cout]. The output is allocated after a one-row weight buffer is taken above it.
pub fn conv2d(
    arena: &mut Arena,
    inputs: &[Map],
    weight: &Tensor,
    bias: Option<&Tensor>,
    stride: usize,
) -> Result<Map, Error> {
    let [cout, cin, kh, kw] = weight.shape.dims;
    let first = inputs.first().ok_or(Error::Layout)?;
    let (h, w) = (first.h, first.w);
    let given: usize = inputs.iter().map(|m| m.c).sum();
    if kh != kw
        || kh == 0
        || stride == 0
        || given != cin
        || inputs.iter().any(|m| !m.same_size(first))
    {
        return Err(Error::Layout);
    }
    let k = kh;
    if h + 2 * (k / 2) < k || w + 2 * (k / 2) < k {
        return Err(Error::Layout);
    }
    let (ho, wo) = (out_side(h, k, stride), out_side(w, k, stride));
    let out = arena.alloc(cout, ho, wo)?;
    let row = arena.alloc(1, cin, k * k)?;
    if arena.planning() {
        arena.release(row.off);
        return Ok(out);
    }
    let (lo, dst, wrow) = arena.io2(out, row)?;
    let geometry = Geometry {
        h,
        w,
        ho,
        wo,
        k,
        stride,
    };
    for (o, plane) in dst.chunks_exact_mut(ho * wo).enumerate() {
        weight.read(o * cin * k * k, wrow)?;
        let b = match bias {
            Some(b) => {
                let mut v = [0.0f32];
                b.read(o, &mut v)?;
                v[0]
            }
            None => 0.0,
        };
        plane.fill(b);
        let mut ci = 0;
        for m in inputs {
            let src = view(lo, *m)?;
            for input in src.chunks_exact(m.plane()) {
                let taps = wrow
                    .get(ci * k * k..(ci + 1) * k * k)
                    .ok_or(Error::Layout)?;
                accumulate(plane, input, taps, &geometry);
                ci += 1;
            }
        }
    }
    arena.release(row.off);
    Ok(out)
}

/// Sizes of one input plane → output plane pass.
struct Geometry {
    h: usize,
    w: usize,
    ho: usize,
    wo: usize,
    k: usize,
    stride: usize,
}

/// out += Σ_{ky,kx} taps[ky·k + kx] · input[oy·s + ky − p, ox·s + kx − p] over the pixels
/// whose tap falls inside the input (the zero padding contributes nothing).
fn accumulate(out: &mut [f32], input: &[f32], taps: &[f32], g: &Geometry) {
    let p = g.k / 2;
    for (t, &wv) in taps.iter().enumerate() {
        let (ky, kx) = (t / g.k, t % g.k);
        // Output columns whose input column ox·s + kx − p lies in [0, w).
        let x_lo = (p.saturating_sub(kx)).div_ceil(g.stride);
        let x_hi = ((g.w + p).saturating_sub(kx)).div_ceil(g.stride).min(g.wo);
        if x_lo >= x_hi {
            continue;
        }
        for oy in 0..g.ho {
            let iy = oy * g.stride + ky;
            if iy < p || iy - p >= g.h {
                continue;
            }
            let row_in = &input[(iy - p) * g.w..(iy - p + 1) * g.w];
            let row_out = &mut out[oy * g.wo + x_lo..oy * g.wo + x_hi];
            let start = x_lo * g.stride + kx - p;
            if g.stride == 1 {
                for (o, &i) in row_out.iter_mut().zip(&row_in[start..]) {
                    *o += wv * i;
                }
            } else {
                for (o, &i) in row_out
                    .iter_mut()
                    .zip(row_in[start..].iter().step_by(g.stride))
                {
                    *o += wv * i;
                }
            }
        }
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
            let mut arena = Arena::new(&mut buf);
            // The two input channels as two separate maps (the concatenation path).
            let a = arena.alloc(1, 5, 4).unwrap();
            arena.get_mut(a).unwrap().copy_from_slice(&x[..20]);
            let b = arena.alloc(1, 5, 4).unwrap();
            arena.get_mut(b).unwrap().copy_from_slice(&x[20..]);
            let out = conv2d(&mut arena, &[a, b], &weight, None, s).unwrap();
            let want = naive(&x, [2, 5, 4], wt, cout, k, s);
            assert_eq!((out.h, out.w), (out_side(5, k, s), out_side(4, k, s)));
            for (i, (g, w)) in arena.get(out).unwrap().iter().zip(want).enumerate() {
                assert!((g - w).abs() < 1e-5, "k {k} s {s} element {i}: {g} vs {w}");
            }
        }
    }
}
