//! A static handed out once as `&'static mut` (the cortex-m `singleton!` pattern): the image's
//! big buffers live in `.bss` without `static mut` and without a heap.
#![allow(unsafe_code)]

use core::cell::UnsafeCell;
use core::sync::atomic::{AtomicBool, Ordering};

pub struct Singleton<T> {
    taken: AtomicBool,
    value: UnsafeCell<T>,
}

// SAFETY: the value is reachable only through `take`, which hands out at most one reference
// for the whole run, so it is never shared between threads (or with itself).
unsafe impl<T: Send> Sync for Singleton<T> {}

impl<T> Singleton<T> {
    pub const fn new(value: T) -> Self {
        Self {
            taken: AtomicBool::new(false),
            value: UnsafeCell::new(value),
        }
    }

    /// The value, the first time; `None` ever after.
    // The point of the type: `taken` makes the one `&mut` out of `&self` unique.
    #[allow(clippy::mut_from_ref)]
    pub fn take(&'static self) -> Option<&'static mut T> {
        if self.taken.swap(true, Ordering::AcqRel) {
            return None;
        }
        // SAFETY: `taken` was false and is now true for good: this is the only reference.
        Some(unsafe { &mut *self.value.get() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hands_out_once() {
        static S: Singleton<[u32; 4]> = Singleton::new([0; 4]);
        let a = S.take().expect("first take");
        a[1] = 5;
        assert!(S.take().is_none());
        assert_eq!(a[1], 5);
    }
}
