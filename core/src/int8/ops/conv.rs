//! The scheme's Conv (docs/int8-scheme.md, "Operators"): acc[o] = bias[o] + Σ x·w over the
//! channel concatenation of the inputs, where the padding reads the fill `zero[0]`, in i32;
//! then (m, t) per output channel and the layer's output rule ([`Output`]: int8 with zero
//! point and optional ReLU, Q3.12 or Q16.16), by [`super::requant`].
//!
//! Each input row is copied once per pass of output channels into the window of padded rows
//! ([`crate::ops::window`]: the fill on both sides, as the definition reads it), so the kernel
//! sums x·w over every tap with no edge cases; sums wrap modulo 2^32, so the result is the
//! definition's whenever the exporter's no-overflow proof holds, and defined (never a panic)
//! when a file breaks it. A pass's blocks of output channels are shared between the
//! executor's workers ([`crate::exec`]).
//!
//! The kernel ([`rows_portable`], and its SIMD twins in [`super::simd`]) takes the rows in
//! groups of [`rows_per_word`] and keeps a block's accumulators across all of them: AVX2
//! multiplies a pair's bytes with one `pmaddwd` (|x·w| ≤ 2^14, so the pair's sum is exact in
//! i32), NEON with `smlal`, or four rows at once with `sdot` where the CPU has dotprod.

use super::Requant;
use super::requant::{self, Output};
use crate::Error;
use crate::arena::{Arena, Map, split, take_front, total_of};
use crate::exec::{MAX_WORKERS, for_each, groups_of, share};
use crate::file::Tensor;
use crate::int8::ops::Int;
use crate::name::Name;
use crate::ops::conv::out_side;
use crate::ops::window::Window;

/// One conv layer's integers: weights [cout, cin, k, k], I32 bias [cout] and requant
/// [cout, 2], the padding fill (the input's zero point).
pub struct ConvParams<'t> {
    pub weight: &'t [i8],
    pub bias: Tensor<'t>,
    pub requant: Tensor<'t>,
    pub cout: usize,
    pub cin: usize,
    pub k: usize,
    pub fill: i32,
}

impl ConvParams<'_> {
    /// Output channel `o`'s (m, t).
    pub fn requant(&self, o: usize) -> Result<Requant, Error> {
        let (m, t) = (self.requant.i32_at(2 * o)?, self.requant.i32_at(2 * o + 1)?);
        Requant::new(m, t).ok_or(Error::QuantParam {
            name: Name::from(self.requant.name),
        })
    }
}

/// Output channels computed together (each input row is read once per block, and the
/// block's accumulators stay in registers across all input rows).
pub const BLOCK: usize = 8;

/// Output columns per kernel tile: accumulator rows are padded to a multiple of it.
pub const TILE: usize = 8;

/// The padded input rows of one kernel call (see [`Window`]): group `i` of R rows is the rows
/// at byte offsets `offs[R·i]` … `offs[R·i + R − 1]` of `bytes`.
pub struct Rows<'a> {
    pub bytes: &'a [i8],
    pub offs: &'a [u32],
}

/// Sizes of one kernel call: `n` accumulator rows of `rw` (a multiple of [`TILE`]) i32 each,
/// of which the first `wo` are outputs, over the rows of `win`.
#[derive(Clone, Copy, Debug)]
pub struct Kern {
    pub n: usize,
    pub wo: usize,
    pub rw: usize,
    pub win: Window,
}

/// Rows whose weights share one i32 word of the packed weights, and that the kernels take
/// together: two (as i16 halves, the operand layout of `pmaddwd` and of the 16-bit `smlal`),
/// or four (as bytes, the operand layout of `sdot`) where the CPU has dotprod
/// ([`super::simd::dotprod`]: given by the build, or found at run time on aarch64 Linux).
/// Both layouts give the same integers; the scratch is planned for either.
pub fn rows_per_word() -> usize {
    if super::simd::dotprod() { 4 } else { 2 }
}

/// The R weights of one tap as one word: row i's weight in half (R = 2) or byte (R = 4) i.
pub fn weight_word<const R: usize>(w: [i8; R]) -> i32 {
    let bits = 32 / R.max(1) as u32;
    w.iter().enumerate().fold(0u32, |word, (i, &v)| {
        let v = (v as i32 as u32) & (u32::MAX >> (32 - bits));
        word | (v << (bits * i as u32))
    }) as i32
}

/// [`weight_word`]'s weights.
pub fn word_weights<const R: usize>(word: i32) -> [i8; R] {
    let bits = 32 / R.max(1) as u32;
    core::array::from_fn(|i| (word >> (bits * i as u32)) as i8)
}

/// acc[j·rw + x] += Σ_i Σ_kx Σ_r row_{i,r}[tap(kx) + x]·w_r for x < wo over groups i of R
/// rows, where (w_0, …) is `w[(i·k + kx)·n + j]` (see [`weight_word`]). Rows or weights out
/// of range are skipped (the callers never pass them).
pub fn rows_portable<const R: usize>(acc: &mut [i32], rows: &Rows, w: &[i32], g: &Kern) {
    let (n, k) = (g.n, g.win.k);
    let Ok(len) = g.win.row_len() else {
        return;
    };
    if n == 0 || k == 0 || g.rw == 0 {
        return;
    }
    // x·w fits i16 exactly (|x·w| ≤ 2^14): 16-bit multiplies vectorise everywhere (NEON's
    // smull, SSE2's pmullw); a pair's sum needs the i32. The sums cannot overflow; wrapping
    // adds only keep the debug build's overflow checks out of the loop.
    let t = |x: i8, w: i8| i32::from(i16::from(x).wrapping_mul(i16::from(w)));
    let row = |off: u32| {
        let off = off as usize;
        rows.bytes.get(off..off.checked_add(len)?)
    };
    for (group, wi) in rows
        .offs
        .as_chunks::<R>()
        .0
        .iter()
        .zip(w.chunks_exact((k * n).max(1)))
    {
        let group = group.map(row);
        if group.iter().any(Option::is_none) {
            continue;
        }
        for (j, out) in acc.chunks_exact_mut(g.rw.max(1)).take(n).enumerate() {
            let Some(out) = out.get_mut(..g.wo) else {
                continue;
            };
            for kx in 0..k {
                let v = wi.get(kx * n + j).copied().unwrap_or(0);
                let tap = g.win.tap(kx);
                for (row, wv) in group.iter().flatten().zip(word_weights::<R>(v)) {
                    let Some(row) = row.get(tap..) else {
                        continue;
                    };
                    for (o, &x) in out.iter_mut().zip(row) {
                        *o = o.wrapping_add(t(x, wv));
                    }
                }
            }
        }
    }
}

/// `p` over the concatenation of `inputs` (equal sizes, Σc = cin) with `stride`; each
/// output value is `out.apply(requant(acc, m[o], t[o]))`, by the SIMD kernels where `simd` allows
/// and the CPU has it (x86 with AVX2, aarch64), else the portable one. The accumulator
/// rows, the packed weights, the row table and the window of padded input rows live
/// above the output.
pub fn conv<T: Int>(
    arena: &mut Arena,
    inputs: &[Map<i8>],
    p: &ConvParams,
    stride: usize,
    out: Output,
    simd: bool,
) -> Result<Map<T>, Error> {
    match rows_per_word() {
        4 => conv_in::<T, 4>(arena, inputs, p, stride, out, simd),
        _ => conv_in::<T, 2>(arena, inputs, p, stride, out, simd),
    }
}

/// [`conv`] with the weights packed R rows a word.
fn conv_in<T: Int, const R: usize>(
    arena: &mut Arena,
    inputs: &[Map<i8>],
    p: &ConvParams,
    stride: usize,
    out: Output,
    simd: bool,
) -> Result<Map<T>, Error> {
    let first = inputs.first().ok_or(Error::LAYOUT)?;
    let (h, w, k, cin) = (first.h, first.w, p.k, p.cin);
    let given: usize = inputs.iter().map(|m| m.c).sum();
    if k == 0
        || stride == 0
        || given != cin
        || p.weight.len() != p.cout * cin * k * k
        || inputs.iter().any(|m| !m.same_size(first))
        || h + 2 * (k / 2) < k
        || w + 2 * (k / 2) < k
    {
        return Err(Error::LAYOUT);
    }
    let fill = i8::try_from(p.fill).map_err(|_| Error::LAYOUT)?;
    let (ho, wo) = (out_side(h, k, stride), out_side(w, k, stride));
    let dst_map = arena.alloc::<T>(p.cout, ho, wo)?;
    let block = BLOCK.min(p.cout).max(1);
    let rw = wo.div_ceil(TILE) * TILE;
    // 8 elements of slack: the SIMD kernel loads 16 bytes for a tile's 8 columns.
    let win = Window::new((k, stride), (cin, h, w), rw, TILE)?;
    let nrows = win.rows()?;
    let groups = nrows.div_ceil(R);
    // The scratch is planned for either layout (2 or 4 rows a word), so that a host plans
    // the scratch of an ECU image built with dotprod: the words of 2-row groups (the more),
    // the row table of 4-row groups (the longer).
    let channel_words = mul(nrows.div_ceil(2), k)?;
    let block_words = mul(channel_words, block)?;
    let table = 4 * nrows.div_ceil(4);
    // Output channels per pass over the input: whole blocks whose packed weights fit
    // PASS_WEIGHTS words (at least one block), so the window is filled once per pass.
    let pass = (PASS_WEIGHTS / block_words.max(1)).max(1) * block;
    let pass = pass.min(p.cout.div_ceil(block.max(1)) * block);
    let (exec, workers) = arena.executor();
    // i32 words per worker: accumulators, the row table (u32), the ring of bytes.
    let ring_bytes = win.ring_len()?;
    let per_worker = [mul(block, rw)?, table, ring_bytes.div_ceil(4)];
    let worker_len = total_of(&per_worker)?;
    let packed_len = mul(pass, channel_words)?;
    let total = mul(workers, worker_len)?
        .checked_add(packed_len)
        .ok_or(Error::LAYOUT)?;
    let tmp = arena.alloc::<i32>(1, 1, total)?;
    arena.count_macs(&[p.cout, nrows, k, ho, wo]);
    if arena.planning() {
        arena.release(tmp.off);
        return Ok(dst_map);
    }
    let (lo, dst, tmp_buf) = arena.io2(dst_map, tmp)?;
    let [wbuf, work] = split(tmp_buf, [packed_len, workers * worker_len])?;
    let plane = ho * wo;
    for p0 in (0..p.cout.div_ceil(pass.max(1))).map(|i| i * pass) {
        let np = pass.min(p.cout - p0);
        // The pass's channels shared out evenly between the workers, each with its output
        // channels and their packed weights.
        let used = workers.min(np);
        let mut parts = heapless::Vec::<Part<T>, MAX_WORKERS>::new();
        let mut out_rest = dst
            .get_mut(p0 * plane..(p0 + np) * plane)
            .ok_or(Error::LAYOUT)?;
        let mut words_rest = &mut wbuf[..];
        let chunks = work.chunks_exact_mut(worker_len.max(1));
        for (i, mem) in chunks.take(used).enumerate() {
            let [acc, offs, ring] = split(mem, per_worker)?;
            let offs: &mut [u32] = bytemuck::cast_slice_mut(offs);
            let ring: &mut [i8] = bytemuck::cast_slice_mut(ring);
            let ring = ring.get_mut(..ring_bytes).ok_or(Error::LAYOUT)?;
            win.init(ring, fill)?;
            // A last group short of rows is filled up with the fill row (at weight 0).
            let fill_row = win.fill_offset()?;
            offs.get_mut(nrows..).ok_or(Error::LAYOUT)?.fill(fill_row);
            let chans = share(np, i, used);
            let part = Part {
                acc,
                offs,
                ring,
                words: take_front(&mut words_rest, chans.len() * channel_words)?,
                dst: take_front(&mut out_rest, chans.len() * plane)?,
                chans,
            };
            parts.push(part).map_err(|_| Error::LAYOUT)?;
        }
        for_each(exec, &mut parts, &|part: &mut Part<T>| {
            let first = part.chans.start;
            for call in groups_of(part.chans.clone(), block) {
                let at = (call.start - first) * channel_words;
                let n = call.len();
                let words = part.words.get_mut(at..at + groups * k * n);
                pack::<R>(words.ok_or(Error::LAYOUT)?, p, p0 + call.start, n)?;
            }
            for oy in 0..ho {
                win.advance(part.ring, part.offs, lo, inputs, oy, oy == 0, fill)?;
                for call in groups_of(part.chans.clone(), block) {
                    let (b0, n) = (call.start, call.len());
                    let o0 = p0 + b0;
                    let g = Kern { n, wo, rw, win };
                    for (a, o) in part.acc.chunks_exact_mut(rw.max(1)).zip(o0..o0 + n) {
                        a.fill(p.bias.i32_at(o)?);
                    }
                    let offs = part.offs.get(..R * groups).ok_or(Error::LAYOUT)?;
                    let rows = Rows {
                        bytes: part.ring,
                        offs,
                    };
                    let at = (b0 - first) * channel_words;
                    let words = part
                        .words
                        .get(at..at + groups * k * n)
                        .ok_or(Error::LAYOUT)?;
                    if !(simd && super::simd::rows::<R>(part.acc, &rows, words, &g)) {
                        rows_portable::<R>(part.acc, &rows, words, &g);
                    }
                    for (j, a) in part.acc.chunks_exact_mut(rw.max(1)).take(n).enumerate() {
                        let a = a.get_mut(..wo).ok_or(Error::LAYOUT)?;
                        requant::row(a, p.requant(o0 + j)?, out, simd);
                        let at = (b0 - first + j) * plane + oy * wo;
                        let row = part.dst.get_mut(at..at + wo).ok_or(Error::LAYOUT)?;
                        // In the type's range already: the clamp only tells the compiler.
                        for (d, &a) in row.iter_mut().zip(&*a) {
                            *d = T::sat(a.into());
                        }
                    }
                }
            }
            Ok(())
        })?;
    }
    arena.release(tmp.off);
    Ok(dst_map)
}

/// One worker's share of a pass: its scratch and its output channels (`chans` of the pass).
struct Part<'a, T> {
    acc: &'a mut [i32],
    offs: &'a mut [u32],
    ring: &'a mut [i8],
    /// Its blocks' packed weights.
    words: &'a mut [i32],
    dst: &'a mut [T],
    chans: core::ops::Range<usize>,
}

/// Packed weight words of one pass (i32, 256 KiB): at least one block, else as many as fit.
pub const PASS_WEIGHTS: usize = 1 << 16;

fn mul(a: usize, b: usize) -> Result<usize, Error> {
    a.checked_mul(b).ok_or(Error::LAYOUT)
}

/// Output channels o0..o0 + n's weights in the kernel's order: row r = ci·k + ky (the
/// order of the window's row table), groups of R rows, then kx, then the channel; a short
/// last group is filled up with the fill row at weight 0.
fn pack<const R: usize>(
    wbuf: &mut [i32],
    p: &ConvParams,
    o0: usize,
    n: usize,
) -> Result<(), Error> {
    let k = p.k;
    let wlen = p.cin * k * k;
    for j in 0..n {
        let at = (o0 + j) * wlen;
        let wrow = p.weight.get(at..at + wlen).ok_or(Error::LAYOUT)?;
        // Group i's rows are the weights R·i·k … of the channel's [cin, k, k], row by row;
        // only the last group may be short (its missing rows weigh 0).
        for (chunk, rows) in wbuf
            .chunks_exact_mut((k * n).max(1))
            .zip(wrow.chunks(R * k))
        {
            for (kx, word) in chunk.iter_mut().skip(j).step_by(n.max(1)).enumerate() {
                let at = |r: usize| rows.get(r * k + kx).copied().unwrap_or(0);
                *word = weight_word::<R>(core::array::from_fn(at));
            }
        }
    }
    Ok(())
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

    /// An I32 tensor over `bytes`.
    pub(crate) fn i32_tensor<'a>(bytes: &'a [u8], dims: &[usize]) -> Tensor<'a> {
        Tensor {
            name: "t",
            dtype: DType::I32,
            shape: Shape::new(dims),
            data: bytes,
        }
    }

    pub(crate) fn le(values: &[i32]) -> Vec<u8> {
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    /// The scheme's definition, one output value at a time: the padded input reads `fill`,
    /// the sum in i64, requant as an exact i128 rounding, then the int8 rule.
    #[allow(clippy::too_many_arguments)]
    fn naive(
        x: &[i8],
        [c, h, w]: [usize; 3],
        wt: &[i8],
        bias: &[i32],
        mt: &[i32],
        (cout, k, s, fill): (usize, usize, usize, i32),
        (z_out, lo): (i32, i32),
    ) -> Vec<i8> {
        let (ho, wo) = (out_side(h, k, s), out_side(w, k, s));
        let p = (k / 2) as i64;
        let mut out = Vec::new();
        for o in 0..cout {
            for oy in 0..ho {
                for ox in 0..wo {
                    let mut acc = bias[o] as i64;
                    for ci in 0..c {
                        for ky in 0..k {
                            for kx in 0..k {
                                let iy = (oy * s + ky) as i64 - p;
                                let ix = (ox * s + kx) as i64 - p;
                                let inside = iy >= 0 && ix >= 0 && iy < h as i64 && ix < w as i64;
                                let v = if inside {
                                    x[(ci * h + iy as usize) * w + ix as usize] as i64
                                } else {
                                    fill as i64
                                };
                                acc += v * wt[((o * c + ci) * k + ky) * k + kx] as i64;
                            }
                        }
                    }
                    let (m, t) = (mt[2 * o] as i128, mt[2 * o + 1] as u32);
                    let r = ((acc as i128 * m + (1i128 << (t - 1))) >> t) as i64;
                    out.push((r + z_out as i64).clamp(lo as i64, 127) as i8);
                }
            }
        }
        out
    }

    #[test]
    fn matches_the_definition_on_random_shapes_fills_and_kernels() {
        let mut rng = Rng::new(7);
        for case in 0..600 {
            let (k, s) = [
                (1, 1),
                (3, 1),
                (3, 2),
                (7, 2),
                (7, 1),
                (1, 2),
                (5, 1),
                (3, 3),
            ][case % 8];
            let h = rng.range(1, 9) as usize;
            let w = rng.range(1, [11, 40][case / 8 % 2]) as usize;
            if h + 2 * (k / 2) < k || w + 2 * (k / 2) < k {
                continue;
            }
            let parts: Vec<usize> = (0..rng.range(1, 3))
                .map(|_| rng.range(1, 3) as usize)
                .collect();
            let c: usize = parts.iter().sum();
            let cout = rng.range(1, 19) as usize;
            let fill = [-128, 127, 0, rng.range(-128, 127)][rng.below(4) as usize] as i32;
            let x: Vec<i8> = (0..c * h * w).map(|_| rng.i8_edgy(fill)).collect();
            let wt: Vec<i8> = (0..cout * c * k * k)
                .map(|_| match rng.below(6) {
                    0 => -127,
                    1 => 127,
                    2 => 0,
                    _ => rng.range(-127, 127) as i8,
                })
                .collect();
            let bias: Vec<i32> = (0..cout)
                .map(|_| rng.range(-100_000, 100_000) as i32)
                .collect();
            // Shifts from "almost everything saturates" to "fine steps".
            let mt: Vec<i32> = (0..cout)
                .flat_map(|_| {
                    [
                        rng.range(1 << 30, (1 << 31) - 1) as i32,
                        rng.range(20, 44) as i32,
                    ]
                })
                .collect();
            let z_out = [-128, 127, 0, rng.range(-128, 127)][rng.below(4) as usize] as i32;
            let relu = rng.below(2) == 0;
            let lo = if relu { z_out } else { -128 };

            let mut buf = std::vec![0.0f32; 1 << 16];
            let mut arena = Arena::new(&mut buf, ALIGN);
            let mut maps = Vec::new();
            let mut at = 0;
            for &pc in &parts {
                let m = arena.alloc::<i8>(pc, h, w).unwrap();
                arena
                    .get_mut(m)
                    .unwrap()
                    .copy_from_slice(&x[at..at + pc * h * w]);
                at += pc * h * w;
                maps.push(m);
            }
            let (b, r) = (le(&bias), le(&mt));
            let params = ConvParams {
                weight: &wt,
                bias: i32_tensor(&b, &[cout]),
                requant: i32_tensor(&r, &[cout, 2]),
                cout,
                cin: c,
                k,
                fill,
            };
            let mark = arena.mark();
            let rule = Output::of::<i8>(z_out, relu);
            // Both weight layouts, whichever this CPU's kernels take.
            let portable = conv_in::<i8, 2>(&mut arena, &maps, &params, s, rule, false).unwrap();
            let portable = arena.get(portable).unwrap().to_vec();
            arena.release(mark);
            let quads = conv_in::<i8, 4>(&mut arena, &maps, &params, s, rule, false).unwrap();
            assert_eq!(arena.get(quads).unwrap(), &portable[..], "four rows a word");
            arena.release(mark);
            let out = conv::<i8>(&mut arena, &maps, &params, s, rule, true).unwrap();
            assert_eq!(arena.high_water(), {
                let mut plan = Arena::planner(ALIGN);
                for &pc in &parts {
                    plan.alloc::<i8>(pc, h, w).unwrap();
                }
                conv::<i8>(&mut plan, &maps, &params, s, rule, true).unwrap();
                plan.high_water()
            });
            assert_eq!(out.off, mark);
            let want = naive(
                &x,
                [c, h, w],
                &wt,
                &bias,
                &mt,
                (cout, k, s, fill),
                (z_out, lo),
            );
            assert_eq!(
                arena.get(out).unwrap(),
                &want[..],
                "case {case} k {k} s {s} {h}x{w}"
            );
            assert_eq!(portable, want, "portable: case {case} k {k} s {s} {h}x{w}");
        }
    }

    #[test]
    fn passes_over_the_input_when_the_weights_do_not_fit_one() {
        let mut rng = Rng::new(3);
        // Two passes: 3 blocks of 8 channels (the packed weights of 3 fill PASS_WEIGHTS),
        // then the last 6 channels.
        let (cin, h, w, k, cout) = (600, 3, 9, 3, 30);
        let x: Vec<i8> = (0..cin * h * w).map(|_| rng.i8_edgy(0)).collect();
        let wt: Vec<i8> = (0..cout * cin * k * k)
            .map(|_| rng.range(-127, 127) as i8)
            .collect();
        let bias: Vec<i32> = (0..cout).map(|_| rng.range(-1000, 1000) as i32).collect();
        let mt: Vec<i32> = (0..cout).flat_map(|_| [1 << 30, 24]).collect();
        let (b, r) = (le(&bias), le(&mt));
        let params = ConvParams {
            weight: &wt,
            bias: i32_tensor(&b, &[cout]),
            requant: i32_tensor(&r, &[cout, 2]),
            cout,
            cin,
            k,
            fill: 5,
        };
        let mut buf = std::vec![0.0f32; 1 << 18];
        let mut arena = Arena::new(&mut buf, ALIGN);
        let m = arena.put::<i8>((cin, h, w), &x);
        let out = conv::<i8>(
            &mut arena,
            &[m],
            &params,
            1,
            Output::of::<i8>(0, false),
            true,
        );
        let out = out.unwrap();
        let want = naive(&x, [cin, h, w], &wt, &bias, &mt, (cout, k, 1, 5), (0, -128));
        assert_eq!(arena.get(out).unwrap(), &want[..]);
    }

    #[test]
    fn weight_words_hold_each_rows_weight_in_its_half_or_byte() {
        words::<2>();
        words::<4>();
    }

    fn words<const R: usize>() {
        for v in [-128i8, -127, -1, 0, 1, 5, 127] {
            let w: [i8; R] = core::array::from_fn(|i| v.wrapping_add(i as i8 * 37));
            let word = weight_word(w);
            assert_eq!(word_weights::<R>(word), w);
            let bits = 32 / R;
            let field = |i: usize| (word >> (bits * i)) & ((1i64 << bits) - 1) as i32;
            // Sign-extended to the field's width: what pmaddwd (i16 halves) and sdot (bytes) read.
            for (i, &x) in w.iter().enumerate() {
                let sign_extended = (i32::from(x) as u32 & ((1u64 << bits) - 1) as u32) as i32;
                assert_eq!(field(i), sign_extended, "{w:?} row {i}");
            }
        }
    }

    #[test]
    fn refuses_a_bad_multiplier_and_a_shape_mismatch() {
        let mut buf = [0.0f32; 64];
        let mut arena = Arena::new(&mut buf, ALIGN);
        let x = arena.filled::<i8>(2, 2, 2, 3).unwrap();
        let (b, r) = (le(&[0]), le(&[(1 << 30) - 1, 8]));
        let wt = [1i8; 2];
        let mut p = ConvParams {
            weight: &wt,
            bias: i32_tensor(&b, &[1]),
            requant: i32_tensor(&r, &[1, 2]),
            cout: 1,
            cin: 2,
            k: 1,
            fill: 0,
        };
        let e = conv::<i32>(&mut arena, &[x], &p, 1, Output::of::<i32>(0, false), true);
        assert_eq!(
            e,
            Err(Error::QuantParam {
                name: Name::from("t")
            })
        );
        p.cin = 3;
        assert_eq!(
            conv::<i32>(&mut arena, &[x], &p, 1, Output::of::<i32>(0, false), true),
            Err(Error::LAYOUT)
        );
    }
}
