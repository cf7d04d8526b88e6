//! The convolutions' sliding window of padded input rows (f32 and int8 alike): for output row
//! `oy`, the k·cin input rows it reads, each copied once into a ring with the padding fill on
//! both sides, so the kernels sum over every tap with no edge cases.
//!
//! A padded row of stride s is stored as s phases of `plen` elements: phase p holds padded
//! columns p, p + s, p + 2s, … (padded column q is input column q − k/2, or the fill outside
//! the row). Tap kx of output column x then reads phase kx mod s at x + kx / s: contiguous for
//! every stride, so SIMD kernels load it as it stands.

use crate::Error;
use crate::arena::{Elem, Map, copy_slice, total_of, view};

/// One conv layer's window geometry.
#[derive(Clone, Copy, Debug)]
pub struct Window {
    pub k: usize,
    pub stride: usize,
    /// Input rows and columns.
    pub h: usize,
    pub w: usize,
    pub cin: usize,
    /// Elements of one phase: every column a tile of `rw` outputs reads (rw + (k − 1)/s),
    /// plus `slack` for kernels that load past their last column.
    pub plen: usize,
}

impl Window {
    /// The window of a k×k conv at `stride` over `cin` h×w planes, for output rows padded to
    /// `rw` columns.
    pub fn new(
        (k, stride): (usize, usize),
        (cin, h, w): (usize, usize, usize),
        rw: usize,
        slack: usize,
    ) -> Result<Self, Error> {
        if k == 0 || stride == 0 {
            return Err(Error::LAYOUT);
        }
        let plen = total_of(&[rw, (k - 1) / stride, slack])?;
        Ok(Self {
            k,
            stride,
            h,
            w,
            cin,
            plen,
        })
    }

    /// Elements of one padded row (all its phases).
    pub fn row_len(&self) -> Result<usize, Error> {
        self.stride.checked_mul(self.plen).ok_or(Error::LAYOUT)
    }

    /// Rows of the window: r = ci·k + ky.
    pub fn rows(&self) -> Result<usize, Error> {
        self.k.checked_mul(self.cin).ok_or(Error::LAYOUT)
    }

    /// Elements of the ring: every row of the window and one row of fill (what rows above
    /// and below the input read).
    pub fn ring_len(&self) -> Result<usize, Error> {
        (self.rows()? + 1)
            .checked_mul(self.row_len()?)
            .ok_or(Error::LAYOUT)
    }

    /// The offset of the fill row in the ring.
    pub fn fill_offset(&self) -> Result<u32, Error> {
        let at = self
            .rows()?
            .checked_mul(self.row_len()?)
            .ok_or(Error::LAYOUT)?;
        u32::try_from(at).map_err(|_| Error::LAYOUT)
    }

    /// Where tap kx starts inside a padded row.
    pub fn tap(&self, kx: usize) -> usize {
        let s = self.stride.max(1);
        (kx % s) * self.plen + kx / s
    }

    /// Writes the fill row of `ring` (once per layer).
    pub fn init<T: Elem>(&self, ring: &mut [T], fill: T) -> Result<(), Error> {
        let at = self
            .rows()?
            .checked_mul(self.row_len()?)
            .ok_or(Error::LAYOUT)?;
        ring.get_mut(at..).ok_or(Error::LAYOUT)?.fill(fill);
        Ok(())
    }

    /// Points `offs` (one element offset into `ring` per row r = ci·k + ky) at output row
    /// `oy`'s padded input rows, copying in those the window of row `oy − 1` did not hold
    /// (all of them when `fresh`: the previous row was not this ring's). Rows above or below
    /// the input point at the fill row.
    #[allow(clippy::too_many_arguments)]
    pub fn advance<T: Elem>(
        &self,
        ring: &mut [T],
        offs: &mut [u32],
        lo: &[u8],
        inputs: &[Map<T>],
        oy: usize,
        fresh: bool,
        fill: T,
    ) -> Result<(), Error> {
        let (k, len) = (self.k, self.row_len()?);
        let pad = k / 2;
        let fill_off = self.fill_offset()?;
        for ky in 0..k {
            let iy = (oy * self.stride + ky)
                .checked_sub(pad)
                .filter(|&y| y < self.h);
            // Rows iy − k … are out of the window, so slot iy mod k is free; the row is
            // already there unless it was outside the previous output row's window.
            let slot = iy.map(|y| y % k.max(1));
            if let (Some(iy), Some(slot), true) = (iy, slot, fresh || ky + self.stride >= k) {
                let mut ci = 0;
                for m in inputs {
                    for plane in view(lo, *m)?.chunks_exact(m.plane().max(1)) {
                        let at = (slot * self.cin + ci) * len;
                        let row = ring.get_mut(at..at + len).ok_or(Error::LAYOUT)?;
                        let src = plane
                            .get(iy * self.w..(iy + 1) * self.w)
                            .ok_or(Error::LAYOUT)?;
                        self.pad_row(row, src, fill)?;
                        ci += 1;
                    }
                }
            }
            for ci in 0..self.cin {
                let off = match slot {
                    Some(slot) => {
                        u32::try_from((slot * self.cin + ci) * len).map_err(|_| Error::LAYOUT)?
                    }
                    None => fill_off,
                };
                *offs.get_mut(ci * k + ky).ok_or(Error::LAYOUT)? = off;
            }
        }
        Ok(())
    }

    /// `src` as a padded row in phases (see the module's docs).
    fn pad_row<T: Elem>(&self, row: &mut [T], src: &[T], fill: T) -> Result<(), Error> {
        let pad = self.k / 2;
        if self.stride == 1 {
            let (left, right) = row.split_at_mut_checked(pad).ok_or(Error::LAYOUT)?;
            let (mid, right) = right.split_at_mut_checked(src.len()).ok_or(Error::LAYOUT)?;
            left.fill(fill);
            copy_slice(mid, src)?;
            right.fill(fill);
            return Ok(());
        }
        for (p, phase) in row.chunks_exact_mut(self.plen.max(1)).enumerate() {
            for (i, v) in phase.iter_mut().enumerate() {
                let col = (i * self.stride + p).checked_sub(pad);
                *v = col.and_then(|c| src.get(c)).copied().unwrap_or(fill);
            }
        }
        Ok(())
    }
}
