//! The scratch buffer as a stack of feature maps. The forward pass allocates every map here,
//! in one caller-provided `&mut [f32]`. The same code runs once in *planning* mode (no buffer,
//! no arithmetic, same allocations), which is how `Model::scratch_bytes` is exact by
//! construction and how loading checks every tensor the network will read.

use crate::Error;

/// A [C, H, W] feature map at `off` in the scratch buffer (one image; the core runs batch 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Map {
    pub off: usize,
    pub c: usize,
    pub h: usize,
    pub w: usize,
}

impl Map {
    pub const fn plane(&self) -> usize {
        self.h * self.w
    }

    pub const fn len(&self) -> usize {
        self.c * self.h * self.w
    }

    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub const fn end(&self) -> usize {
        self.off + self.len()
    }

    /// Channels `first..first + n` as a map of their own (they are contiguous).
    pub fn channels(&self, first: usize, n: usize) -> Result<Map, Error> {
        if first + n > self.c {
            return Err(Error::Layout);
        }
        Ok(Map {
            off: self.off + first * self.plane(),
            c: n,
            ..*self
        })
    }

    /// Whether `self` has the same spatial size as `other`.
    pub fn same_size(&self, other: &Map) -> bool {
        self.h == other.h && self.w == other.w
    }
}

/// The element slice of `m` inside `buf` (which starts at offset 0).
pub fn view(buf: &[f32], m: Map) -> Result<&[f32], Error> {
    buf.get(m.off..m.end()).ok_or(Error::Layout)
}

/// The inputs below an output, the output, and a second output above it.
pub type Io2<'b> = (&'b [f32], &'b mut [f32], &'b mut [f32]);

/// A stack allocator over the scratch buffer.
pub struct Arena<'s> {
    buf: &'s mut [f32],
    top: usize,
    high: usize,
    planning: bool,
}

impl<'s> Arena<'s> {
    /// Planning mode: allocations are only counted.
    pub fn planner() -> Arena<'static> {
        Arena {
            buf: &mut [],
            top: 0,
            high: 0,
            planning: true,
        }
    }

    pub fn new(buf: &'s mut [f32]) -> Self {
        Self {
            buf,
            top: 0,
            high: 0,
            planning: false,
        }
    }

    /// In planning mode kernels return right after allocating their outputs.
    pub fn planning(&self) -> bool {
        self.planning
    }

    /// Most elements in use at any time so far.
    pub fn high_water(&self) -> usize {
        self.high
    }

    pub fn alloc(&mut self, c: usize, h: usize, w: usize) -> Result<Map, Error> {
        let len = c
            .checked_mul(h)
            .and_then(|n| n.checked_mul(w))
            .ok_or(Error::Layout)?;
        let end = self.top.checked_add(len).ok_or(Error::Layout)?;
        if !self.planning && end > self.buf.len() {
            return Err(Error::ScratchTooSmall {
                needed: end.saturating_mul(4),
                got: self.buf.len().saturating_mul(4),
            });
        }
        let m = Map {
            off: self.top,
            c,
            h,
            w,
        };
        self.top = end;
        self.high = self.high.max(end);
        Ok(m)
    }

    /// A map of the given shape filled with `value`.
    pub fn filled(&mut self, c: usize, h: usize, w: usize, value: f32) -> Result<Map, Error> {
        let m = self.alloc(c, h, w)?;
        if !self.planning {
            self.get_mut(m)?.fill(value);
        }
        Ok(m)
    }

    pub fn mark(&self) -> usize {
        self.top
    }

    /// Frees everything allocated after `mark`.
    pub fn release(&mut self, mark: usize) {
        self.top = self.top.min(mark);
    }

    /// Moves `m` (allocated after `mark`) down to `mark` and frees everything above it: a
    /// block's output outlives its temporaries.
    pub fn keep(&mut self, mark: usize, m: Map) -> Result<Map, Error> {
        if m.off < mark || m.end() > self.top {
            return Err(Error::Layout);
        }
        if !self.planning && m.off != mark {
            if m.end() > self.buf.len() {
                return Err(Error::Layout);
            }
            self.buf.copy_within(m.off..m.end(), mark);
        }
        self.top = mark + m.len();
        Ok(Map { off: mark, ..m })
    }

    /// Moves everything from `start` to the top down to `mark` (several maps that outlive
    /// what lies between); returns how far they moved.
    pub fn keep_span(&mut self, mark: usize, start: usize) -> Result<usize, Error> {
        if start < mark || start > self.top {
            return Err(Error::Layout);
        }
        if !self.planning && start != mark {
            if self.top > self.buf.len() {
                return Err(Error::Layout);
            }
            self.buf.copy_within(start..self.top, mark);
        }
        self.top -= start - mark;
        Ok(start - mark)
    }

    /// Copies `src` into `dst` (same length, any positions).
    pub fn copy(&mut self, src: Map, dst: Map) -> Result<(), Error> {
        if src.len() != dst.len() {
            return Err(Error::Layout);
        }
        if !self.planning {
            if src.end() > self.buf.len() || dst.end() > self.buf.len() {
                return Err(Error::Layout);
            }
            self.buf.copy_within(src.off..src.end(), dst.off);
        }
        Ok(())
    }

    pub fn get(&self, m: Map) -> Result<&[f32], Error> {
        view(self.buf, m)
    }

    pub fn get_mut(&mut self, m: Map) -> Result<&mut [f32], Error> {
        self.buf.get_mut(m.off..m.end()).ok_or(Error::Layout)
    }

    /// Everything below `out` (where a kernel's inputs live) and `out` itself.
    pub fn io(&mut self, out: Map) -> Result<(&[f32], &mut [f32]), Error> {
        if out.end() > self.buf.len() {
            return Err(Error::Layout);
        }
        let (lo, hi) = self.buf.split_at_mut(out.off);
        Ok((lo, hi.get_mut(..out.len()).ok_or(Error::Layout)?))
    }

    /// Like [`Arena::io`] with a second output `tmp` allocated after `out`.
    pub fn io2(&mut self, out: Map, tmp: Map) -> Result<Io2<'_>, Error> {
        if out.end() > tmp.off || tmp.end() > self.buf.len() {
            return Err(Error::Layout);
        }
        let (lo, hi) = self.buf.split_at_mut(out.off);
        let (o, t) = hi.split_at_mut(tmp.off - out.off);
        Ok((
            lo,
            o.get_mut(..out.len()).ok_or(Error::Layout)?,
            t.get_mut(..tmp.len()).ok_or(Error::Layout)?,
        ))
    }

    /// `dst` mutable and `src` readable, in either order; they must not overlap.
    pub fn pair(&mut self, dst: Map, src: Map) -> Result<(&mut [f32], &[f32]), Error> {
        if dst.end() > self.buf.len() || src.end() > self.buf.len() {
            return Err(Error::Layout);
        }
        if src.end() <= dst.off {
            let (lo, hi) = self.buf.split_at_mut(dst.off);
            Ok((
                hi.get_mut(..dst.len()).ok_or(Error::Layout)?,
                view(lo, src)?,
            ))
        } else if dst.end() <= src.off {
            let (lo, hi) = self.buf.split_at_mut(src.off);
            let s = hi.get(..src.len()).ok_or(Error::Layout)?;
            Ok((lo.get_mut(dst.off..dst.end()).ok_or(Error::Layout)?, s))
        } else {
            Err(Error::Layout)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keep_moves_a_result_below_its_temporaries() {
        let mut buf = [0.0f32; 16];
        let mut a = Arena::new(&mut buf);
        let x = a.filled(1, 1, 2, 1.0).unwrap();
        let mark = a.mark();
        let _tmp = a.filled(1, 2, 2, 5.0).unwrap();
        let y = a.filled(1, 1, 3, 7.0).unwrap();
        let y = a.keep(mark, y).unwrap();
        assert_eq!((y.off, a.mark(), a.high_water()), (2, 5, 9));
        assert_eq!(a.get(y).unwrap(), &[7.0; 3]);
        assert_eq!(a.get(x).unwrap(), &[1.0; 2]);
        assert!(matches!(
            a.alloc(1, 3, 4),
            Err(Error::ScratchTooSmall {
                needed: 68,
                got: 64
            })
        ));
    }

    #[test]
    fn the_planner_counts_what_the_run_uses() {
        let run = |a: &mut Arena| {
            let m = a.mark();
            let x = a.alloc(2, 3, 3).unwrap();
            let _ = a.alloc(1, 1, 1).unwrap();
            a.keep(m, x).unwrap();
            a.alloc(4, 1, 1).unwrap();
            a.high_water()
        };
        let planned = run(&mut Arena::planner());
        let mut buf = [0.0f32; 22];
        assert_eq!(run(&mut Arena::new(&mut buf)), planned);
        assert_eq!(planned, 22);
    }
}
