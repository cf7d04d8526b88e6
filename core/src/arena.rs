//! The scratch buffer as a stack of typed feature maps, for both arithmetics. The forward pass
//! allocates every map here, in one caller-provided `&mut [f32]` viewed as bytes (bytemuck, no
//! unsafe). The same code runs once in *planning* mode (no buffer, no arithmetic, same
//! allocations), which is how `scratch_bytes` is exact by construction and how loading checks
//! every tensor the network will read.
//!
//! Offsets and lengths are in bytes and every allocation is rounded up to the arena's
//! granule: the f32 network's is 4 (its maps are packed, as one `[f32]` stack), the int8
//! network's 16 (`int8::ALIGN`). The buffer's start is 4-aligned and a granule is a multiple
//! of 4, so every map can be viewed as a slice of its element type.
//!
//! Kernels split maps with `chunks_exact(n.max(1))`: `chunks_exact(0)` panics, and the map of an
//! empty shape has an empty buffer, so both give no chunk.

use crate::Error;
use crate::exec::{Executor, MAX_WORKERS, Serial, in_parts};
use crate::net::TapData;
use core::marker::PhantomData;

/// An element type of the maps: f32 for the float network; i8, i16 and i32 for the integer one.
pub trait Elem: bytemuck::Pod + Default + core::fmt::Debug + Send + Sync {
    /// The observer's view of a map of this type.
    fn tap(data: &[Self]) -> TapData<'_>;
}

macro_rules! elem {
    ($t:ty, $tap:ident) => {
        impl Elem for $t {
            fn tap(data: &[Self]) -> TapData<'_> {
                TapData::$tap(data)
            }
        }
    };
}
elem!(f32, F32);
elem!(i8, I8);
elem!(i16, I16);
elem!(i32, I32);

/// A [C, H, W] map of `T` at byte offset `off` of the scratch buffer (one image; the core runs
/// batch 1).
#[derive(Debug, PartialEq, Eq)]
pub struct Map<T> {
    pub off: usize,
    pub c: usize,
    pub h: usize,
    pub w: usize,
    ty: PhantomData<T>,
}

impl<T> Clone for Map<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Map<T> {}

impl<T: Elem> Map<T> {
    pub const fn new(off: usize, c: usize, h: usize, w: usize) -> Self {
        Self {
            off,
            c,
            h,
            w,
            ty: PhantomData,
        }
    }

    pub const fn plane(&self) -> usize {
        self.h * self.w
    }

    /// Elements.
    pub const fn len(&self) -> usize {
        self.c * self.h * self.w
    }

    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes of the elements (without the allocation's rounding).
    pub const fn bytes(&self) -> usize {
        self.len() * size_of::<T>()
    }

    pub const fn end(&self) -> usize {
        self.off + self.bytes()
    }

    /// The same map moved to `off`.
    pub const fn at(&self, off: usize) -> Self {
        Self::new(off, self.c, self.h, self.w)
    }

    /// Channels `first..first + n` as a map of their own (they are contiguous).
    pub fn channels(&self, first: usize, n: usize) -> Result<Self, Error> {
        if first + n > self.c {
            return Err(Error::LAYOUT);
        }
        Ok(Self::new(
            self.off + first * self.plane() * size_of::<T>(),
            n,
            self.h,
            self.w,
        ))
    }

    pub fn same_size<U>(&self, other: &Map<U>) -> bool {
        self.h == other.h && self.w == other.w
    }
}

/// The elements of `m` inside `buf` (which starts at offset 0).
pub fn view<T: Elem>(buf: &[u8], m: Map<T>) -> Result<&[T], Error> {
    let bytes = buf.get(m.off..m.end()).ok_or(Error::LAYOUT)?;
    bytemuck::try_cast_slice(bytes).map_err(|_| Error::LAYOUT)
}

fn view_mut<T: Elem>(buf: &mut [u8], m: Map<T>) -> Result<&mut [T], Error> {
    let bytes = buf.get_mut(m.off..m.end()).ok_or(Error::LAYOUT)?;
    bytemuck::try_cast_slice_mut(bytes).map_err(|_| Error::LAYOUT)
}

/// `dst.copy_from_slice(src)` without its panic: `Error::Layout` for different lengths.
pub fn copy_slice<T: Copy>(dst: &mut [T], src: &[T]) -> Result<(), Error> {
    if dst.len() != src.len() {
        return Err(Error::LAYOUT);
    }
    dst.copy_from_slice(src);
    Ok(())
}

/// Σ `sizes` without overflow: `Error::Layout` where it would.
pub fn total_of(sizes: &[usize]) -> Result<usize, Error> {
    sizes
        .iter()
        .try_fold(0usize, |a, &b| a.checked_add(b))
        .ok_or(Error::LAYOUT)
}

/// The first Σ `sizes` elements of `buf` cut into consecutive pieces of `sizes`.
pub fn split<T, const N: usize>(
    mut buf: &mut [T],
    sizes: [usize; N],
) -> Result<[&mut [T]; N], Error> {
    let mut parts: [&mut [T]; N] = core::array::from_fn(|_| &mut [][..]);
    for (part, &size) in parts.iter_mut().zip(&sizes) {
        let (head, tail) = core::mem::take(&mut buf)
            .split_at_mut_checked(size)
            .ok_or(Error::LAYOUT)?;
        (*part, buf) = (head, tail);
    }
    Ok(parts)
}

/// The first `n` elements of `*rest`, which keeps the others.
pub fn take_front<'a, T>(rest: &mut &'a mut [T], n: usize) -> Result<&'a mut [T], Error> {
    let (head, tail) = core::mem::take(rest)
        .split_at_mut_checked(n)
        .ok_or(Error::LAYOUT)?;
    *rest = tail;
    Ok(head)
}

/// `buf.copy_within(src, dst)` without its panics: `Error::Layout` out of range. The
/// optimiser reassociates checks made beforehand and then keeps `copy_within`'s own (and its
/// panic), so a move down runs inside the window from `dst`, to the window's start (nothing
/// left to check), and a move up (no map moves up over itself) copies pieces of at most the
/// distance, top first, each to bytes above it.
fn move_bytes(buf: &mut [u8], src: core::ops::Range<usize>, dst: usize) -> Result<(), Error> {
    if src.start > src.end {
        return Err(Error::LAYOUT);
    }
    if dst <= src.start {
        let window = buf.get_mut(dst..src.end).ok_or(Error::LAYOUT)?;
        let from = window.get(src.start - dst..).ok_or(Error::LAYOUT)?.len();
        window.copy_within(window.len() - from.., 0);
        return Ok(());
    }
    let gap = dst - src.start;
    let mut end = src.end;
    while end > src.start {
        let from = end.saturating_sub(gap).max(src.start);
        let (lo, hi) = buf.split_at_mut_checked(end).ok_or(Error::LAYOUT)?;
        let to = (from + gap - end)..(gap);
        copy_slice(
            hi.get_mut(to).ok_or(Error::LAYOUT)?,
            lo.get(from..end).ok_or(Error::LAYOUT)?,
        )?;
        end = from;
    }
    Ok(())
}

/// The bytes below an output, the output, and a second output above it.
pub type Io2<'b, T, U> = (&'b [u8], &'b mut [T], &'b mut [U]);

/// A stack allocator over the scratch bytes.
pub struct Arena<'s> {
    buf: &'s mut [u8],
    top: usize,
    high: usize,
    granule: usize,
    planning: bool,
    /// Multiply-accumulates of the convolutions run (or planned) in this arena.
    macs: u64,
    /// What runs the kernels' jobs, and the worker count the scratch is planned for.
    exec: &'s dyn Executor,
    workers: usize,
}

impl<'s> Arena<'s> {
    /// Planning mode: allocations are only counted. `granule`: a multiple of 4.
    pub fn planner(granule: usize) -> Arena<'static> {
        Arena {
            buf: &mut [],
            top: 0,
            high: 0,
            granule,
            planning: true,
            macs: 0,
            exec: &Serial,
            workers: 1,
        }
    }

    /// Over the caller's f32 scratch, viewed as bytes.
    pub fn new(scratch: &'s mut [f32], granule: usize) -> Self {
        Self {
            buf: bytemuck::cast_slice_mut(scratch),
            top: 0,
            high: 0,
            granule,
            planning: false,
            macs: 0,
            exec: &Serial,
            workers: 1,
        }
    }

    /// Kernels split their work over `exec`'s workers (and a planner plans for that many).
    pub fn with_executor(mut self, exec: &'s dyn Executor) -> Self {
        self.exec = exec;
        self.workers = exec.workers().clamp(1, MAX_WORKERS);
        self
    }

    /// The executor and its worker count (1 ..= [`MAX_WORKERS`]).
    pub fn executor(&self) -> (&'s dyn Executor, usize) {
        (self.exec, self.workers)
    }

    /// Counts a convolution's multiply-accumulates (the figure `s3m bench`'s GMAC/s divide).
    pub fn count_macs(&mut self, dims: &[usize]) {
        let n = dims.iter().fold(1u64, |a, &d| a.saturating_mul(d as u64));
        self.macs = self.macs.saturating_add(n);
    }

    /// The multiply-accumulates counted so far.
    pub fn macs(&self) -> u64 {
        self.macs
    }

    /// In planning mode kernels return right after allocating their outputs.
    pub fn planning(&self) -> bool {
        self.planning
    }

    /// Most bytes in use at any time so far (a multiple of the granule).
    pub fn high_water(&self) -> usize {
        self.high
    }

    /// `n` rounded up to the granule: where an allocation after byte `n` starts.
    pub fn aligned(&self, n: usize) -> Option<usize> {
        n.checked_next_multiple_of(self.granule)
    }

    pub fn alloc<T: Elem>(&mut self, c: usize, h: usize, w: usize) -> Result<Map<T>, Error> {
        let bytes = c
            .checked_mul(h)
            .and_then(|n| n.checked_mul(w))
            .and_then(|n| n.checked_mul(size_of::<T>()))
            .and_then(|n| self.aligned(n))
            .ok_or(Error::LAYOUT)?;
        let end = self.top.checked_add(bytes).ok_or(Error::LAYOUT)?;
        if !self.planning && end > self.buf.len() {
            return Err(Error::ScratchTooSmall {
                needed: end,
                got: self.buf.len(),
            });
        }
        let m = Map::new(self.top, c, h, w);
        self.top = end;
        self.high = self.high.max(end);
        Ok(m)
    }

    /// A map of the given shape filled with `value`.
    pub fn filled<T: Elem>(&mut self, c: usize, h: usize, w: usize, v: T) -> Result<Map<T>, Error> {
        let m = self.alloc(c, h, w)?;
        if !self.planning {
            self.get_mut(m)?.fill(v);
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
    pub fn keep<T: Elem>(&mut self, mark: usize, m: Map<T>) -> Result<Map<T>, Error> {
        if m.off < mark || m.end() > self.top || !mark.is_multiple_of(self.granule) {
            return Err(Error::LAYOUT);
        }
        if !self.planning && m.off != mark {
            move_bytes(self.buf, m.off..m.end(), mark)?;
        }
        self.top = mark + self.aligned(m.bytes()).ok_or(Error::LAYOUT)?;
        Ok(m.at(mark))
    }

    /// Moves everything from `start` to the top down to `mark` (several maps that outlive
    /// what lies between); returns how far (in bytes, a multiple of the granule) they moved.
    pub fn keep_span(&mut self, mark: usize, start: usize) -> Result<usize, Error> {
        if start < mark || start > self.top || !(start - mark).is_multiple_of(self.granule) {
            return Err(Error::LAYOUT);
        }
        if !self.planning && start != mark {
            move_bytes(self.buf, start..self.top, mark)?;
        }
        self.top -= start - mark;
        Ok(start - mark)
    }

    /// Copies `src` into `dst` (same length, any positions).
    pub fn copy<T: Elem>(&mut self, src: Map<T>, dst: Map<T>) -> Result<(), Error> {
        if src.len() != dst.len() {
            return Err(Error::LAYOUT);
        }
        if !self.planning {
            move_bytes(self.buf, src.off..src.end(), dst.off)?;
        }
        Ok(())
    }

    /// Applies `f` to every element of `x`.
    pub fn map<T: Elem>(&mut self, x: Map<T>, f: impl Fn(T) -> T + Sync) -> Result<(), Error> {
        if !self.planning {
            let exec = self.executor();
            in_parts(exec, (self.get_mut(x)?, &[(); 0]), (1, 0), &|_, d, _| {
                d.iter_mut().for_each(|v| *v = f(*v));
                Ok(())
            })?;
        }
        Ok(())
    }

    /// dst ← f(dst, src) element-wise; equal lengths, no overlap.
    pub fn zip<T: Elem, U: Elem>(
        &mut self,
        dst: Map<T>,
        src: Map<U>,
        f: impl Fn(T, U) -> T + Sync,
    ) -> Result<(), Error> {
        if dst.len() != src.len() {
            return Err(Error::LAYOUT);
        }
        if !self.planning {
            let exec = self.executor();
            let (d, s) = self.pair(dst, src)?;
            in_parts(exec, (d, s), (1, 1), &|_, d, s| {
                d.iter_mut().zip(s).for_each(|(d, &s)| *d = f(*d, s));
                Ok(())
            })?;
        }
        Ok(())
    }

    /// Every byte in use (maps are read from it with [`view`]).
    pub fn in_use(&self) -> &[u8] {
        self.buf.get(..self.top).unwrap_or(&[])
    }

    pub fn get<T: Elem>(&self, m: Map<T>) -> Result<&[T], Error> {
        view(self.buf, m)
    }

    pub fn get_mut<T: Elem>(&mut self, m: Map<T>) -> Result<&mut [T], Error> {
        view_mut(self.buf, m)
    }

    /// Everything below `out` (where a kernel's inputs live, read with [`view`]) and `out`.
    pub fn io<T: Elem>(&mut self, out: Map<T>) -> Result<(&[u8], &mut [T]), Error> {
        let (lo, hi) = self
            .buf
            .split_at_mut_checked(out.off)
            .ok_or(Error::LAYOUT)?;
        Ok((lo, view_mut(hi, out.at(0))?))
    }

    /// Like [`Arena::io`] with a second output `tmp` allocated after `out`.
    pub fn io2<T: Elem, U: Elem>(
        &mut self,
        out: Map<T>,
        tmp: Map<U>,
    ) -> Result<Io2<'_, T, U>, Error> {
        if out.end() > tmp.off {
            return Err(Error::LAYOUT);
        }
        let (lo, hi) = self
            .buf
            .split_at_mut_checked(out.off)
            .ok_or(Error::LAYOUT)?;
        let (o, t) = hi
            .split_at_mut_checked(tmp.off - out.off)
            .ok_or(Error::LAYOUT)?;
        Ok((lo, view_mut(o, out.at(0))?, view_mut(t, tmp.at(0))?))
    }

    /// A new [c, h, w] map holding `data` (tests).
    #[cfg(test)]
    pub fn put<T: Elem>(&mut self, (c, h, w): (usize, usize, usize), data: &[T]) -> Map<T> {
        let m = self.alloc::<T>(c, h, w).unwrap();
        self.get_mut(m).unwrap().copy_from_slice(data);
        m
    }

    /// `dst` mutable and `src` readable, in either order; they must not overlap.
    pub fn pair<T: Elem, U: Elem>(
        &mut self,
        dst: Map<T>,
        src: Map<U>,
    ) -> Result<(&mut [T], &[U]), Error> {
        if src.end() <= dst.off {
            let (lo, hi) = self
                .buf
                .split_at_mut_checked(dst.off)
                .ok_or(Error::LAYOUT)?;
            Ok((view_mut(hi, dst.at(0))?, view(lo, src)?))
        } else if dst.end() <= src.off {
            let (lo, hi) = self
                .buf
                .split_at_mut_checked(src.off)
                .ok_or(Error::LAYOUT)?;
            Ok((view_mut(lo, dst)?, view(hi, src.at(0))?))
        } else {
            Err(Error::LAYOUT)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_bytes_as_copy_within_does_and_refuses_what_it_would_panic_on() {
        for (src, dst) in [
            (4..10, 0),
            (4..10, 2),
            (2..8, 5),
            (0..6, 3),
            (0..4, 12),
            (3..3, 7),
        ] {
            let mut want: [u8; 16] = core::array::from_fn(|i| i as u8);
            let mut got = want;
            want.copy_within(src.clone(), dst);
            move_bytes(&mut got, src, dst).unwrap();
            assert_eq!(got, want);
        }
        let mut buf = [0u8; 16];
        #[allow(clippy::reversed_empty_ranges)]
        for (src, dst) in [
            (4..17, 0),
            (10..20, 0),
            (0..8, 9),
            (6..4, 0),
            (0..4, usize::MAX),
        ] {
            assert_eq!(move_bytes(&mut buf, src, dst), Err(Error::LAYOUT));
        }
    }

    #[test]
    fn keep_moves_a_result_below_its_temporaries() {
        let mut buf = [0.0f32; 16];
        let mut a = Arena::new(&mut buf, 4);
        let x = a.filled(1, 1, 2, 1.0f32).unwrap();
        let mark = a.mark();
        let _tmp = a.filled(1, 2, 2, 5.0f32).unwrap();
        let y = a.filled(1, 1, 3, 7.0f32).unwrap();
        let y = a.keep(mark, y).unwrap();
        assert_eq!((y.off, a.mark(), a.high_water()), (8, 20, 36));
        assert_eq!(a.get(y).unwrap(), &[7.0; 3]);
        assert_eq!(a.get(x).unwrap(), &[1.0; 2]);
        assert!(matches!(
            a.alloc::<f32>(1, 3, 4),
            Err(Error::ScratchTooSmall {
                needed: 68,
                got: 64
            })
        ));
    }

    #[test]
    fn typed_maps_are_aligned_kept_and_planned_exactly() {
        let run = |a: &mut Arena| -> Result<(usize, Map<i32>), Error> {
            let x = a.filled::<i8>(1, 3, 3, -5)?;
            let mark = a.mark();
            let _tmp = a.filled::<i16>(1, 1, 3, 7)?;
            let y = a.filled::<i32>(2, 1, 3, -70_000)?;
            let y = a.keep(mark, y)?;
            if !a.planning() {
                assert_eq!(a.get(x)?, &[-5i8; 9]);
                assert_eq!(a.get(y)?, &[-70_000; 6]);
            }
            Ok((a.high_water(), y))
        };
        let (planned, py) = run(&mut Arena::planner(16)).unwrap();
        assert_eq!(planned, 16 + 16 + 32);
        let mut buf = [0.0f32; 16];
        let mut a = Arena::new(&mut buf, 16);
        let (used, y) = run(&mut a).unwrap();
        assert_eq!((used, y, y.off % 16), (planned, py, 0));
        assert_eq!(a.mark(), 16 + 32);
        assert_eq!(
            a.alloc::<i8>(1, 1, 17),
            Err(Error::ScratchTooSmall {
                needed: 48 + 32,
                got: 64
            })
        );
        // A map that starts at an odd byte cannot be viewed as i32: an error, not a panic.
        assert_eq!(a.get(Map::<i32>::new(1, 1, 1, 2)), Err(Error::LAYOUT));
        assert_eq!(a.get(Map::<i8>::new(60, 1, 1, 8)), Err(Error::LAYOUT));
    }
}
