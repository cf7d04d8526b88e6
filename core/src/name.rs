//! Tensor names built without allocation: the trainer's module paths
//! (`stereo.encoder.layer1.0.conv1.weight`) assembled from parts, and carried inside errors.
//!
//! Hand-written rather than a `heapless::String<MAX_NAME>`: a [`Name`] is `Copy`,
//! and so is every [`Error`](crate::Error), which carries one inline and is returned by value
//! throughout the core; `heapless::String` wraps a `heapless::Vec`, which implements `Drop`
//! and so can never be `Copy`. Making names (and errors) move-only would change the API that
//! the forward pass, the int8 path and the host crates use (`let n = *prefix`, errors copied
//! out of state), for a type of about 40 lines. The overflow rule (a part that does not fit
//! is not written and marks the name, which then matches no tensor) stays as it was.

use core::fmt;

/// Longest tensor name the core handles; longer names in a file are an error.
pub const MAX_NAME: usize = 96;

/// A tensor name of at most [`MAX_NAME`] bytes. Pushing past the end sets an overflow flag
/// (the name then matches no tensor), so building a name never fails or panics.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Name {
    bytes: [u8; MAX_NAME],
    len: u8,
    overflow: bool,
}

impl Name {
    pub const fn new() -> Self {
        Self {
            bytes: [0; MAX_NAME],
            len: 0,
            overflow: false,
        }
    }

    /// A name from a string (truncated names are marked as overflowed).
    pub fn from(s: &str) -> Self {
        let mut n = Self::new();
        n.push(s);
        n
    }

    /// Appends `s`.
    pub fn push(&mut self, s: &str) -> &mut Self {
        self.push_bytes(s.as_bytes())
    }

    /// Appends a decimal number.
    pub fn push_index(&mut self, mut i: usize) -> &mut Self {
        // usize::MAX has 20 digits, written from the end.
        let mut digits = [0u8; 20];
        let mut n = 0;
        for d in digits.iter_mut().rev() {
            *d = b'0' + (i % 10) as u8;
            n += 1;
            i /= 10;
            if i == 0 {
                break;
            }
        }
        self.push_bytes(digits.get(digits.len() - n..).unwrap_or(&[]))
    }

    /// `self` + "." + `part`.
    pub fn join(&self, part: &str) -> Self {
        let mut n = *self;
        if n.len > 0 {
            n.push(".");
        }
        n.push(part);
        n
    }

    /// `self` + "." + index.
    pub fn index(&self, i: usize) -> Self {
        let mut n = *self;
        if n.len > 0 {
            n.push(".");
        }
        n.push_index(i);
        n
    }

    fn push_bytes(&mut self, b: &[u8]) -> &mut Self {
        let start = self.len as usize;
        match self.bytes.get_mut(start..start.saturating_add(b.len())) {
            Some(dst) if !self.overflow => {
                dst.copy_from_slice(b);
                self.len += b.len() as u8;
            }
            _ => self.overflow = true,
        }
        self
    }

    pub fn as_bytes(&self) -> &[u8] {
        self.bytes.get(..self.len as usize).unwrap_or(&[])
    }

    /// Whether a part did not fit.
    pub fn overflowed(&self) -> bool {
        self.overflow
    }

    pub fn as_str(&self) -> &str {
        // Only whole &str parts and ASCII digits are pushed, so the bytes are UTF-8; a
        // truncated multi-byte part is never written (push_bytes writes all or nothing).
        core::str::from_utf8(self.as_bytes()).unwrap_or("<non-UTF-8 name>")
    }
}

impl Default for Name {
    fn default() -> Self {
        Self::new()
    }
}

impl fmt::Display for Name {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())?;
        if self.overflow {
            f.write_str("…")?;
        }
        Ok(())
    }
}

impl fmt::Debug for Name {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builds_module_paths_and_flags_overflow() {
        let n = Name::from("stereo.encoder")
            .join("layer1")
            .index(0)
            .join("conv1");
        assert_eq!(n.as_str(), "stereo.encoder.layer1.0.conv1");
        assert_eq!(Name::new().index(12).as_str(), "12");
        let mut long = Name::new();
        for _ in 0..20 {
            long.push("abcdefg");
        }
        assert!(long.overflowed());
        assert_eq!(long.as_str().len(), 91);
    }
}
