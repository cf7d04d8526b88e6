//! RAFT-Stereo's row-wise all-pairs correlation pyramid and its lookup (architecture §2,
//! decision 8; trainer `model/corr.rs`). The core always stores the volume (`reg`): decision 8
//! makes `alt` compute the same values, so a file trained with either runs here.

use crate::Error;
use crate::arena::Arena;
use crate::arena::{Map, view};
use crate::arith;
use crate::config::{CorrConfig, MAX_CORR_LEVELS};
use crate::exec::in_parts;
use crate::ops::pool::halve_width;

/// Pyramid level k as a map of h·w rows (one per left pixel) of w_k columns.
pub struct Pyramid {
    levels: [Option<Map<f32>>; MAX_CORR_LEVELS],
    cfg: CorrConfig,
    /// Rows and columns of the 1/f feature grid.
    h: usize,
    w: usize,
}

/// Builds the pyramid from the matching features of the left and right image [D, h, w]:
/// level 0 = ⟨f1(y, x1), f2(y, x2)⟩ / √D, each further level the pairwise mean along x2,
/// while the width is at least 2 (narrower levels read as zeros).
pub fn pyramid(
    arena: &mut Arena,
    fmap1: Map<f32>,
    fmap2: Map<f32>,
    cfg: &CorrConfig,
) -> Result<Pyramid, Error> {
    let (d, h, w) = (fmap1.c, fmap1.h, fmap1.w);
    if fmap2 != fmap1.at(fmap2.off) {
        return Err(Error::LAYOUT);
    }
    let mut levels = [None; MAX_CORR_LEVELS];
    let volume = arena.alloc::<f32>(1, h * w, w)?;
    if !arena.planning() {
        // Burn multiplies the matmul's result by the f64 scale cast to f32.
        let scale = (1.0 / libm::sqrt(d as f64)) as f32;
        let exec = arena.executor();
        let (lo, out) = arena.io(volume)?;
        let (f1, f2) = (view(lo, fmap1)?, view(lo, fmap2)?);
        // Row y of every channel of both maps against the volume's rows (y, x1); the feature
        // rows y shared between the workers.
        in_parts(exec, (out, &[(); 0]), (w * w, 0), &|first, out, _| {
            out.fill(0.0);
            for (y, rows) in (first..).zip(out.chunks_exact_mut((w * w).max(1))) {
                for c in 0..d {
                    let at = (c * h + y) * w;
                    let (Some(row1), Some(row2)) = (f1.get(at..at + w), f2.get(at..at + w)) else {
                        return Err(Error::LAYOUT);
                    };
                    for (&a, dst) in row1.iter().zip(rows.chunks_exact_mut(w.max(1))) {
                        for (o, &b) in dst.iter_mut().zip(row2) {
                            *o += a * b;
                        }
                    }
                }
            }
            out.iter_mut().for_each(|v| *v *= scale);
            Ok(())
        })?;
    }
    levels[0] = Some(volume);
    let mut last = volume;
    for level in levels.iter_mut().take(cfg.levels).skip(1) {
        if last.w < 2 {
            break;
        }
        last = halve_width(arena, last)?;
        *level = Some(last);
    }
    Ok(Pyramid {
        levels,
        cfg: *cfg,
        h,
        w,
    })
}

impl arith::Pyramid for Pyramid {
    fn shift_down(&mut self, by: usize) {
        for m in self.levels.iter_mut().flatten() {
            m.off -= by;
        }
    }
}

impl Pyramid {
    /// Correlation features at right-image columns x1 + flow(y, x1): [levels·(2r+1), h, w],
    /// level-major, δ = −r..+r. Level k samples X/2^k + δ linearly from its two neighbouring
    /// columns, a column outside the level counting as zero (the per-tap zero rule).
    pub fn lookup(&self, arena: &mut Arena, flow: Map<f32>) -> Result<Map<f32>, Error> {
        let (h, w, r) = (self.h, self.w, self.cfg.radius);
        let taps = 2 * r + 1;
        let out = arena.alloc::<f32>(self.cfg.channels(), h, w)?;
        if arena.planning() {
            return Ok(out);
        }
        let (lo, dst) = arena.io(out)?;
        dst.fill(0.0);
        let flow = view(lo, flow)?;
        for (k, level) in self.levels.iter().enumerate().take(self.cfg.levels) {
            let Some(level) = level else { break };
            let volume = view(lo, *level)?;
            let wk = level.w;
            let last = wk as f32 - 1.0;
            let divisor = (1u32 << k) as f32;
            if wk == 0 || w == 0 {
                return Err(Error::LAYOUT);
            }
            let planes = dst.get_mut(k * taps * h * w..).ok_or(Error::LAYOUT)?;
            let pixels = volume.chunks_exact(wk.max(1)).zip(flow).take(h * w);
            for (p, (row, &f)) in pixels.enumerate() {
                let x = ((p % w) as f32 + f) / divisor;
                let base = libm::floorf(x);
                let frac = x - base;
                let column = |c: f32| match c >= 0.0 && c <= last {
                    true => row.get(c as usize).copied().unwrap_or(0.0),
                    false => 0.0,
                };
                for (t, plane) in planes
                    .chunks_exact_mut((h * w).max(1))
                    .take(taps)
                    .enumerate()
                {
                    let c = base + t as f32 - r as f32;
                    let v = column(c) * (1.0 - frac) + column(c + 1.0) * frac;
                    if let Some(d) = plane.get_mut(p) {
                        *d = v;
                    }
                }
            }
        }
        Ok(out)
    }
}
