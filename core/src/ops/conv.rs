//! 2-D convolution with PyTorch's padding rule (k/2 zeros on every side), as the trainer's
//! `Conv` computes it. The inputs are a list of maps read as one channel-concatenated input, so
//! the GRU's `[h, x]` and the decoder's dense skips are never copied together.

use crate::Error;
use crate::arena::{Arena, Map, copy_slice, split, take_front, total_of};
use crate::exec::{MAX_WORKERS, for_each, groups_of, share};
use crate::file::Tensor;
use crate::ops::window::Window;

/// Output side of a k×k convolution with padding k/2 and `stride` over `n` pixels.
pub const fn out_side(n: usize, k: usize, stride: usize) -> usize {
    (n + 2 * (k / 2) - k) / stride + 1
}

/// `weight` [cout, cin, k, k] over the concatenation of `inputs` (equal sizes, Σc = cin), plus
/// `bias` [cout]. Per output value the sum is a chain of fused multiply-adds from the bias,
/// over input channels, then kernel rows, then kernel columns (the padding adds fused zeros),
/// so the SIMD kernel and its portable twin agree bit for bit. A block of output channels
/// is computed at a time; its packed weights, accumulator rows, row table and the window of
/// padded input rows live above the output.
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
    let group = GROUP.min(cout).max(1);
    let rw = wo.div_ceil(TILE) * TILE;
    let win = Window::new((k, stride), (cin, h, w), rw, 0)?;
    let nrows = win.rows()?;
    let wlen = nrows * k;
    // Output channels per pass over the input: whole groups whose packed weights fit
    // PASS_WEIGHTS (at least one group), so the window is filled once per pass.
    let pass = (PASS_WEIGHTS / wlen.max(1) / group.max(1)).max(1) * group;
    let pass = pass.min(cout.div_ceil(group.max(1)) * group);
    let (exec, workers) = arena.executor();
    // Per worker: accumulators, row table, window, one group's weights as read.
    let per_worker = [group * rw, nrows, win.ring_len()?, group * wlen];
    let sizes = [
        pass.min(cout) * wlen,
        pass.min(cout),
        workers * total_of(&per_worker)?,
    ];
    let tmp = arena.alloc::<f32>(1, 1, total_of(&sizes)?)?;
    arena.count_macs(&[cout, wlen, ho, wo]);
    if arena.planning() {
        arena.release(tmp.off);
        return Ok(out);
    }
    let (lo, dst, tmp_buf) = arena.io2(out, tmp)?;
    let [packed, biases, work] = split(tmp_buf, sizes)?;
    let plane = ho * wo;
    for p0 in (0..cout.div_ceil(pass.max(1))).map(|i| i * pass) {
        let np = pass.min(cout - p0);
        let biases = biases.get_mut(..np).ok_or(Error::LAYOUT)?;
        match bias {
            Some(bias) => bias.read(p0, biases)?,
            None => biases.fill(0.0),
        }
        // The pass's channels shared out evenly between the workers, each with its output
        // channels and their packed weights.
        let used = workers.min(np);
        let mut parts = heapless::Vec::<Part, MAX_WORKERS>::new();
        let mut out_rest = dst
            .get_mut(p0 * plane..(p0 + np) * plane)
            .ok_or(Error::LAYOUT)?;
        let mut packed_rest = packed.get_mut(..np * wlen).ok_or(Error::LAYOUT)?;
        let chunks = work.chunks_exact_mut(total_of(&per_worker)?.max(1));
        for (i, mem) in chunks.take(used).enumerate() {
            let [acc, offs, ring, raw] = split(mem, per_worker)?;
            win.init(ring, 0.0)?;
            let chans = share(np, i, used);
            let channels = chans.len();
            let part = Part {
                acc,
                offs: bytemuck::cast_slice_mut(offs),
                ring,
                raw,
                packed: take_front(&mut packed_rest, channels * wlen)?,
                dst: take_front(&mut out_rest, channels * plane)?,
                chans,
            };
            parts.push(part).map_err(|_| Error::LAYOUT)?;
        }
        let biases = &*biases;
        for_each(exec, &mut parts, &|part: &mut Part| {
            let first = part.chans.start;
            for call in groups_of(part.chans.clone(), group) {
                let (g0, n) = (call.start, call.len());
                let at = (g0 - first) * wlen;
                let packed = part
                    .packed
                    .get_mut(at..at + n * wlen)
                    .ok_or(Error::LAYOUT)?;
                let raw = part.raw.get_mut(..n * wlen).ok_or(Error::LAYOUT)?;
                weight.read((p0 + g0) * wlen, raw)?;
                // [j][r·k + kx] → [r·k + kx][j]: the kernel broadcasts one tap's n weights
                // together.
                for (t, p) in packed.chunks_exact_mut(n.max(1)).take(wlen).enumerate() {
                    for (j, p) in p.iter_mut().enumerate() {
                        *p = raw.get(j * wlen + t).copied().ok_or(Error::LAYOUT)?;
                    }
                }
            }
            for oy in 0..ho {
                win.advance(part.ring, part.offs, lo, inputs, oy, oy == 0, 0.0)?;
                let rows = Rows {
                    data: part.ring,
                    offs: part.offs,
                };
                for call in groups_of(part.chans.clone(), group) {
                    let (g0, n) = (call.start, call.len());
                    let at = (g0 - first) * wlen;
                    let w = part.packed.get(at..at + n * wlen).ok_or(Error::LAYOUT)?;
                    let mut b = [0.0f32; GROUP];
                    let gb = biases.get(g0..g0 + n).ok_or(Error::LAYOUT)?;
                    copy_slice(b.get_mut(..n).ok_or(Error::LAYOUT)?, gb)?;
                    let g = Kern { n, rw, win };
                    if !crate::ops::simd::conv_rows(part.acc, &rows, w, &b, &g) {
                        rows_portable(part.acc, &rows, w, &b, &g);
                    }
                    for (j, a) in part.acc.chunks_exact(rw.max(1)).take(n).enumerate() {
                        let at = (g0 - first + j) * plane + oy * wo;
                        let a = a.get(..wo).ok_or(Error::LAYOUT)?;
                        copy_slice(part.dst.get_mut(at..at + wo).ok_or(Error::LAYOUT)?, a)?;
                    }
                }
            }
            Ok(())
        })?;
    }
    arena.release(tmp.off);
    Ok(out)
}

/// One worker's share of a pass: its scratch, its output channels (`chans` of the pass)
/// and their packed weights.
struct Part<'a> {
    acc: &'a mut [f32],
    offs: &'a mut [u32],
    ring: &'a mut [f32],
    raw: &'a mut [f32],
    packed: &'a mut [f32],
    dst: &'a mut [f32],
    chans: core::ops::Range<usize>,
}

/// Packed weights of one pass (f32 elements, 256 KiB): at least one group, else as many as
/// fit. Each pass reads the input once; each group's weights stay in L1/L2 across the tiles.
pub const PASS_WEIGHTS: usize = 1 << 16;

/// Output channels per kernel call: with two vectors of pixels each, their accumulators take
/// 12 of the 16 AVX2 registers.
pub const GROUP: usize = 6;

/// Output columns per kernel tile (two 8-lane vectors): accumulator rows are padded to it.
pub const TILE: usize = 16;

/// The widest kernel the SIMD kernel takes (the network's widest is the 7×7 stem); wider ones
/// run the portable kernel.
pub const MAX_K: usize = 11;

/// The padded rows of one output row (see [`Window`]): row r at `offs[r]` of `data`.
pub struct Rows<'a> {
    pub data: &'a [f32],
    pub offs: &'a [u32],
}

/// Sizes of one kernel call: `n` accumulator rows of `rw` (a multiple of [`TILE`]) over the
/// rows of `win`.
#[derive(Clone, Copy, Debug)]
pub struct Kern {
    pub n: usize,
    pub rw: usize,
    pub win: Window,
}

/// acc[j·rw + x] = bias[j], then fma(row_r[tap(kx) + x], w[(r·k + kx)·n + j], ·) for every
/// row r in order and kx in order: the definition the SIMD kernel matches. Rows or weights
/// out of range are skipped (the callers never pass them).
pub fn rows_portable(acc: &mut [f32], rows: &Rows, w: &[f32], bias: &[f32], g: &Kern) {
    let (n, k) = (g.n, g.win.k);
    let len = g.win.row_len().unwrap_or(0);
    for ((j, out), &b) in acc
        .chunks_exact_mut(g.rw.max(1))
        .take(n)
        .enumerate()
        .zip(bias)
    {
        out.fill(b);
        for (r, &off) in rows.offs.iter().enumerate() {
            let off = off as usize;
            let Some(row) = rows.data.get(off..off.saturating_add(len)) else {
                continue;
            };
            for kx in 0..k {
                let tap = row.get(g.win.tap(kx)..);
                let (Some(&wv), Some(src)) = (w.get((r * k + kx) * n + j), tap) else {
                    continue;
                };
                for (o, &x) in out.iter_mut().zip(src) {
                    *o = libm::fmaf(x, wv, *o);
                }
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    extern crate std;
    use super::*;
    use crate::Shape;
    use crate::exec::tests::Threads;
    use crate::exec::{Executor, Serial};
    use crate::file::DType;
    use std::vec;
    use std::vec::Vec;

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

    /// The definition, one output value at a time: a chain of fused multiply-adds over
    /// input channels, kernel rows and kernel columns, the padding read as zeros.
    fn naive(
        x: &[f32],
        [c, h, w]: [usize; 3],
        wt: &[f32],
        bias: &[f32],
        k: usize,
        s: usize,
    ) -> Vec<f32> {
        let (ho, wo) = (out_side(h, k, s), out_side(w, k, s));
        let p = k as i64 / 2;
        let mut out = Vec::new();
        for (o, &b) in bias.iter().enumerate() {
            for oy in 0..ho {
                for ox in 0..wo {
                    let mut acc = b;
                    for ci in 0..c {
                        for ky in 0..k {
                            for kx in 0..k {
                                let iy = (oy * s + ky) as i64 - p;
                                let ix = (ox * s + kx) as i64 - p;
                                let inside =
                                    iy >= 0 && ix >= 0 && (iy as usize) < h && (ix as usize) < w;
                                let v = match inside {
                                    true => x[(ci * h + iy as usize) * w + ix as usize],
                                    false => 0.0,
                                };
                                acc = libm::fmaf(v, wt[((o * c + ci) * k + ky) * k + kx], acc);
                            }
                        }
                    }
                    out.push(acc);
                }
            }
        }
        out
    }

    /// conv2d of random values over `parts` input maps against [`naive`], bit for bit.
    fn check(parts: &[usize], (h, w): (usize, usize), cout: usize, (k, s): (usize, usize)) {
        let c: usize = parts.iter().sum();
        let value = |i: usize, m: usize| ((i * 7919 % m) as f32 - (m / 2) as f32) * 0.173;
        let x: Vec<f32> = (0..c * h * w).map(|i| value(i, 23)).collect();
        let wt: Vec<f32> = (0..cout * c * k * k).map(|i| value(i, 13) * 0.1).collect();
        let bias: Vec<f32> = (0..cout).map(|i| value(i, 5)).collect();
        let (mut wb, mut bb) = (vec![0u8; wt.len() * 4], vec![0u8; cout * 4]);
        let weight = tensor(&mut wb, &wt, &[cout, c, k, k]);
        let b = tensor(&mut bb, &bias, &[cout]);
        let want = naive(&x, [c, h, w], &wt, &bias, k, s);
        // On one worker, and split over two and over three (more workers than groups).
        for exec in [&Serial as &dyn Executor, &Threads(2), &Threads(3)] {
            let mut plan = Arena::planner(4).with_executor(exec);
            let maps: Vec<_> = parts
                .iter()
                .map(|&pc| plan.alloc::<f32>(pc, h, w).unwrap())
                .collect();
            conv2d(&mut plan, &maps, &weight, Some(&b), s).unwrap();
            let mut buf = vec![0.0f32; plan.high_water() / 4];
            let mut arena = Arena::new(&mut buf, 4).with_executor(exec);
            let mut at = 0;
            let maps: Vec<_> = parts
                .iter()
                .map(|&pc| {
                    at += pc * h * w;
                    arena.put::<f32>((pc, h, w), &x[at - pc * h * w..at])
                })
                .collect();
            let out = conv2d(&mut arena, &maps, &weight, Some(&b), s).unwrap();
            assert_eq!((out.h, out.w), (out_side(h, k, s), out_side(w, k, s)));
            let got = arena.get(out).unwrap();
            assert_eq!(got.len(), want.len());
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                let n = exec.workers();
                assert_eq!(
                    g.to_bits(),
                    w.to_bits(),
                    "k {k} s {s} {n} workers element {i}: {g} vs {w}"
                );
            }
        }
    }

    #[test]
    fn matches_the_definition_for_split_inputs_strides_and_kernels() {
        for ks in [
            (1, 1),
            (3, 1),
            (3, 2),
            (7, 2),
            (1, 2),
            (5, 3),
            (MAX_K + 2, 1),
        ] {
            // Two input maps (the concatenation path); two groups of output channels, 6 + 1.
            check(&[1, 1], (5, 4), 7, ks);
            check(&[2, 1], (3, 37), 13, ks);
        }
    }

    #[test]
    fn passes_over_the_input_when_the_weights_do_not_fit_one() {
        let cin = PASS_WEIGHTS / 9 / GROUP + 7;
        // Three passes of one group each, the last one short.
        check(&[cin], (3, 3), 2 * GROUP + 1, (3, 1));
    }
}
