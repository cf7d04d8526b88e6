//! The one error type of the dataset readers: every variant names the file it is about.

use std::path::PathBuf;

/// Why a dataset, a sample or a file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The file or folder could not be read at all.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A file a sample needs is not there.
    #[error("{}: {what} not found", path.display())]
    Missing { path: PathBuf, what: &'static str },
    /// The bytes are not a valid image (truncated or corrupt); `message` is the decoder's.
    #[error("{}: cannot decode image: {message}", path.display())]
    Decode { path: PathBuf, message: String },
    /// The image decodes but has the wrong pixel type, e.g. 8-bit RGB where 16-bit gray is needed.
    #[error("{}: expected {expected}, found {found}", path.display())]
    BitDepth {
        path: PathBuf,
        expected: &'static str,
        found: String,
    },
    /// A part of a sample (right image, disparity, labels) is not the size of the left image.
    #[error(
        "{}: size {}x{} does not match the rest of the sample ({}x{})",
        path.display(), found.0, found.1, expected.0, expected.1
    )]
    SizeMismatch {
        path: PathBuf,
        expected: (u32, u32),
        found: (u32, u32),
    },
    /// The content breaks the format: a bad PFM header, an unknown class colour, a bad text line.
    #[error("{}: {message}", path.display())]
    Format { path: PathBuf, message: String },
    /// A dataset root without samples; `message` names the root and the layout looked for.
    #[error("{message}")]
    Empty { path: PathBuf, message: String },
    /// An output cannot be written there: a file where a folder belongs, a folder over the
    /// inputs, a name that is no file name.
    #[error("{}: {message}", path.display())]
    Output { path: PathBuf, message: String },
}

impl DataError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        DataError::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn output(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        DataError::Output {
            path: path.into(),
            message: message.into(),
        }
    }

    pub(crate) fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        DataError::Format {
            path: path.into(),
            message: message.into(),
        }
    }
}
