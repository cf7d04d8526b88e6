//! The one error enum of the core.

use core::fmt;

/// Every way a core call can fail. Errors are values; the core never panics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Error {
    /// Two buffers that must describe the same pixels have different lengths.
    LengthMismatch { expected: usize, got: usize },
    /// A label space larger than the core's fixed confusion-matrix capacity.
    TooManyClasses { classes: usize, max: usize },
    /// A label space with no classes.
    NoClasses,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::LengthMismatch { expected, got } => {
                write!(
                    f,
                    "buffer length mismatch: expected {expected} elements, got {got}"
                )
            }
            Error::TooManyClasses { classes, max } => {
                write!(
                    f,
                    "{classes} classes requested, the core supports at most {max}"
                )
            }
            Error::NoClasses => write!(f, "a label space needs at least one class"),
        }
    }
}

impl core::error::Error for Error {}
