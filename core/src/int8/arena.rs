//! The int8 path's scratch stack: [`crate::arena::Arena`]'s discipline (one caller buffer,
//! planning mode, `keep` and `keep_span`) over bytes, holding i8, i16 and i32 maps. The
//! caller's `&mut [f32]` is viewed as bytes (bytemuck, no unsafe); every allocation starts at a
//! multiple of [`ALIGN`] bytes from the buffer's start, which is 4-aligned, so every map can be
//! viewed as a slice of its element type.

use crate::Error;
use crate::net::TapData;
use core::marker::PhantomData;

/// Allocation granule in bytes: offsets and lengths are rounded up to it.
pub const ALIGN: usize = 16;

/// An element type of the int8 path's maps.
pub trait Elem: bytemuck::Pod + Default + Into<i64> + core::fmt::Debug {
    /// The element's range, for saturating casts from i64.
    const LO: i64;
    const HI: i64;
    /// `v` clamped to the type (sat8 / sat16 / sat32).
    fn sat(v: i64) -> Self;
    /// The observer's view of a map of this type.
    fn tap(data: &[Self]) -> TapData<'_>;
}

macro_rules! elem {
    ($t:ty, $tap:ident) => {
        impl Elem for $t {
            const LO: i64 = <$t>::MIN as i64;
            const HI: i64 = <$t>::MAX as i64;
            fn sat(v: i64) -> Self {
                v.clamp(Self::LO, Self::HI) as $t
            }
            fn tap(data: &[Self]) -> TapData<'_> {
                TapData::$tap(data)
            }
        }
    };
}
elem!(i8, I8);
elem!(i16, I16);
elem!(i32, I32);

/// A [C, H, W] map of `T` at byte offset `off` of the scratch buffer.
#[derive(Debug, PartialEq, Eq)]
pub struct QMap<T> {
    pub off: usize,
    pub c: usize,
    pub h: usize,
    pub w: usize,
    ty: PhantomData<T>,
}

impl<T> Clone for QMap<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for QMap<T> {}

impl<T: Elem> QMap<T> {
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
            return Err(Error::Layout);
        }
        Ok(Self::new(
            self.off + first * self.plane() * size_of::<T>(),
            n,
            self.h,
            self.w,
        ))
    }

    pub fn same_size<U>(&self, other: &QMap<U>) -> bool {
        self.h == other.h && self.w == other.w
    }
}

/// `n` rounded up to the allocation granule.
const fn granule(n: usize) -> Option<usize> {
    match n.checked_add(ALIGN - 1) {
        Some(v) => Some(v / ALIGN * ALIGN),
        None => None,
    }
}

/// The elements of `m` inside `buf` (which starts at offset 0).
pub fn view<T: Elem>(buf: &[u8], m: QMap<T>) -> Result<&[T], Error> {
    let bytes = buf.get(m.off..m.end()).ok_or(Error::Layout)?;
    bytemuck::try_cast_slice(bytes).map_err(|_| Error::Layout)
}

fn view_mut<T: Elem>(buf: &mut [u8], m: QMap<T>) -> Result<&mut [T], Error> {
    let bytes = buf.get_mut(m.off..m.end()).ok_or(Error::Layout)?;
    bytemuck::try_cast_slice_mut(bytes).map_err(|_| Error::Layout)
}

/// The bytes below an output, the output, and a second output above it.
pub type Io2<'b, T, U> = (&'b [u8], &'b mut [T], &'b mut [U]);

/// A stack allocator over the scratch bytes (see [`crate::arena::Arena`]).
pub struct QArena<'s> {
    buf: &'s mut [u8],
    top: usize,
    high: usize,
    planning: bool,
}

impl<'s> QArena<'s> {
    /// Planning mode: allocations are only counted.
    pub fn planner() -> QArena<'static> {
        QArena {
            buf: &mut [],
            top: 0,
            high: 0,
            planning: true,
        }
    }

    /// Over the caller's f32 scratch, viewed as bytes.
    pub fn new(scratch: &'s mut [f32]) -> Self {
        Self::over_bytes(bytemuck::cast_slice_mut(scratch))
    }

    /// Over bytes whose start is 4-aligned (as an f32 buffer's is); maps whose type needs
    /// more alignment than the buffer has cannot be viewed (`Error::Layout`).
    pub fn over_bytes(buf: &'s mut [u8]) -> Self {
        Self {
            buf,
            top: 0,
            high: 0,
            planning: false,
        }
    }

    pub fn planning(&self) -> bool {
        self.planning
    }

    /// Most bytes in use at any time so far (a multiple of [`ALIGN`]).
    pub fn high_water(&self) -> usize {
        self.high
    }

    pub fn alloc<T: Elem>(&mut self, c: usize, h: usize, w: usize) -> Result<QMap<T>, Error> {
        let bytes = c
            .checked_mul(h)
            .and_then(|n| n.checked_mul(w))
            .and_then(|n| n.checked_mul(size_of::<T>()))
            .and_then(granule)
            .ok_or(Error::Layout)?;
        let end = self.top.checked_add(bytes).ok_or(Error::Layout)?;
        if !self.planning && end > self.buf.len() {
            return Err(Error::ScratchTooSmall {
                needed: end,
                got: self.buf.len(),
            });
        }
        let m = QMap::new(self.top, c, h, w);
        self.top = end;
        self.high = self.high.max(end);
        Ok(m)
    }

    /// A map of the given shape filled with `value`.
    pub fn filled<T: Elem>(
        &mut self,
        c: usize,
        h: usize,
        w: usize,
        v: T,
    ) -> Result<QMap<T>, Error> {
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

    /// Moves `m` (allocated after `mark`) down to `mark` and frees everything above it.
    pub fn keep<T: Elem>(&mut self, mark: usize, m: QMap<T>) -> Result<QMap<T>, Error> {
        if m.off < mark || m.end() > self.top || !mark.is_multiple_of(ALIGN) {
            return Err(Error::Layout);
        }
        if !self.planning && m.off != mark {
            if m.end() > self.buf.len() {
                return Err(Error::Layout);
            }
            self.buf.copy_within(m.off..m.end(), mark);
        }
        self.top = mark + granule(m.bytes()).ok_or(Error::Layout)?;
        Ok(m.at(mark))
    }

    /// Moves everything from `start` to the top down to `mark`; returns how far (in bytes)
    /// the maps moved (a multiple of [`ALIGN`]).
    pub fn keep_span(&mut self, mark: usize, start: usize) -> Result<usize, Error> {
        if start < mark || start > self.top || !(start - mark).is_multiple_of(ALIGN) {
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

    /// Copies `src` into `dst` (same shape, any positions).
    pub fn copy<T: Elem>(&mut self, src: QMap<T>, dst: QMap<T>) -> Result<(), Error> {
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

    /// Every byte in use (maps are read from it with [`view`]).
    pub fn in_use(&self) -> &[u8] {
        self.buf.get(..self.top).unwrap_or(&[])
    }

    pub fn get<T: Elem>(&self, m: QMap<T>) -> Result<&[T], Error> {
        view(self.buf, m)
    }

    pub fn get_mut<T: Elem>(&mut self, m: QMap<T>) -> Result<&mut [T], Error> {
        view_mut(self.buf, m)
    }

    /// Everything below `out` (where a kernel's inputs live, read with [`view`]) and `out`.
    pub fn io<T: Elem>(&mut self, out: QMap<T>) -> Result<(&[u8], &mut [T]), Error> {
        if out.end() > self.buf.len() {
            return Err(Error::Layout);
        }
        let (lo, hi) = self.buf.split_at_mut(out.off);
        Ok((lo, view_mut(hi, out.at(0))?))
    }

    /// Like [`QArena::io`] with a second output `tmp` allocated after `out`.
    pub fn io2<T: Elem, U: Elem>(
        &mut self,
        out: QMap<T>,
        tmp: QMap<U>,
    ) -> Result<Io2<'_, T, U>, Error> {
        if out.end() > tmp.off || tmp.end() > self.buf.len() {
            return Err(Error::Layout);
        }
        let (lo, hi) = self.buf.split_at_mut(out.off);
        let (o, t) = hi.split_at_mut(tmp.off - out.off);
        Ok((lo, view_mut(o, out.at(0))?, view_mut(t, tmp.at(0))?))
    }

    /// `dst` mutable and `src` readable, in either order; they must not overlap.
    pub fn pair<T: Elem, U: Elem>(
        &mut self,
        dst: QMap<T>,
        src: QMap<U>,
    ) -> Result<(&mut [T], &[U]), Error> {
        if dst.end() > self.buf.len() || src.end() > self.buf.len() {
            return Err(Error::Layout);
        }
        if src.end() <= dst.off {
            let (lo, hi) = self.buf.split_at_mut(dst.off);
            Ok((view_mut(hi, dst.at(0))?, view(lo, src)?))
        } else if dst.end() <= src.off {
            let (lo, hi) = self.buf.split_at_mut(src.off);
            Ok((view_mut(lo, dst)?, view(hi, src.at(0))?))
        } else {
            Err(Error::Layout)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn typed_maps_are_aligned_kept_and_planned_exactly() {
        let run = |a: &mut QArena| -> Result<(usize, QMap<i32>), Error> {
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
        let (planned, py) = run(&mut QArena::planner()).unwrap();
        assert_eq!(planned, 16 + 16 + 32);
        let mut buf = [0.0f32; 16];
        let mut a = QArena::new(&mut buf);
        let (used, y) = run(&mut a).unwrap();
        assert_eq!((used, y, y.off % ALIGN), (planned, py, 0));
        assert_eq!(a.mark(), 16 + 32);
        assert_eq!(
            a.alloc::<i8>(1, 1, 17),
            Err(Error::ScratchTooSmall {
                needed: 48 + 32,
                got: 64
            })
        );
        // A map that starts at an odd byte cannot be viewed as i32: an error, not a panic.
        assert_eq!(a.get(QMap::<i32>::new(1, 1, 1, 2)), Err(Error::Layout));
        assert_eq!(a.get(QMap::<i8>::new(60, 1, 1, 8)), Err(Error::Layout));
    }
}
