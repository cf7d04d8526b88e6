//! The one error enum of the core.

use crate::config::ConfigError;
use crate::name::Name;
use crate::net::Stage;
use core::fmt;

/// A tensor shape of rank ≤ 4 (unused trailing dimensions are 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Shape {
    pub dims: [usize; 4],
    pub rank: usize,
}

impl Shape {
    pub fn new(dims: &[usize]) -> Self {
        let mut s = Shape::default();
        for (d, &v) in s.dims.iter_mut().zip(dims) {
            *d = v;
        }
        s.rank = dims.len().min(4);
        s
    }

    pub fn as_slice(&self) -> &[usize] {
        self.dims.get(..self.rank).unwrap_or(&self.dims)
    }

    /// Number of elements; `None` on overflow.
    pub fn elements(&self) -> Option<usize> {
        self.as_slice()
            .iter()
            .try_fold(1usize, |n, &d| n.checked_mul(d))
    }
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("[")?;
        for (i, d) in self.as_slice().iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{d}")?;
        }
        f.write_str("]")
    }
}

/// Every way a core call can fail. Errors are values; the core never panics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Error {
    /// Two buffers that must describe the same pixels have different lengths.
    LengthMismatch { expected: usize, got: usize },
    /// A label space larger than the core's fixed confusion-matrix capacity.
    TooManyClasses { classes: usize, max: usize },
    /// A label space with no classes.
    NoClasses,

    // --- weight files (safetensors, decision 16) ---
    /// The file ends before its 8-byte header length or before the header it declares.
    Truncated { needed: u64, len: usize },
    /// The header is not the JSON safetensors defines; `offset` is the byte in the file.
    HeaderSyntax { offset: usize },
    /// A `__metadata__` entry the format requires is absent.
    MissingMetadata { key: &'static str },
    /// A `__metadata__` entry has a value the core cannot use.
    BadMetadata { key: &'static str },
    /// The file is of another format version than the core reads.
    FormatVersion { found: u32, supported: u32 },
    /// The stored checksum does not match the file's content (corruption).
    Checksum { stored: u32, computed: u32 },
    /// More tensors than the core's fixed table holds.
    TooManyTensors { max: usize },
    /// A tensor name longer than the core handles.
    NameTooLong { offset: usize },
    /// The same tensor name twice.
    DuplicateTensor { name: Name },
    /// A dtype the core does not read at this precision.
    TensorDtype { name: Name },
    /// Offsets outside the data section, overlapping, or not matching shape × dtype.
    TensorOffsets { name: Name },
    /// A tensor the configured network needs is absent.
    TensorMissing { name: Name },
    /// A tensor has another shape than the configured network needs.
    TensorShape {
        name: Name,
        expected: Shape,
        found: Shape,
    },
    /// A tensor the configured network never reads (the config and the weights disagree).
    UnusedTensor { name: Name },
    /// The stored network geometry is invalid.
    Config(ConfigError),
    /// An int8 file of another integer scheme than the one this core implements.
    IntegerScheme {
        found: Name,
        supported: &'static str,
    },
    /// An int8 tensor holds a value outside its scheme range (a multiplier outside
    /// [2^30, 2^31), a shift outside 1..=62, a zero point outside i8, a bad table).
    QuantParam { name: Name },
    /// The file asks for something this core's int8 path does not implement.
    Unsupported { what: &'static str },

    // --- inference ---
    /// Left and right images differ in size.
    PairMismatch { left: [usize; 2], right: [usize; 2] },
    /// An image's buffer does not hold width × height × 3 bytes.
    InputSize {
        width: usize,
        height: usize,
        bytes: usize,
    },
    /// An image side is 0 or above [`MAX_SIDE`](crate::MAX_SIDE).
    ImageSides { width: usize, height: usize },
    /// The scratch buffer is smaller than `Model::scratch_bytes` says.
    ScratchTooSmall { needed: usize, got: usize },
    /// An output buffer has the wrong length.
    OutputSize {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// A feature map outside the scratch layout or of an unexpected size: a core defect,
    /// reported instead of a panic, with where in the forward pass it was found.
    Layout(Site),
}

/// Where a broken internal invariant was found: the forward pass's stage and the last layer
/// it named (by the tensor it read or the output it tapped); unknown outside a forward pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Site {
    pub stage: Option<Stage>,
    pub layer: Name,
}

impl Error {
    /// A layout violation not yet located; the forward pass fills in its [`Site`].
    pub const LAYOUT: Error = Error::Layout(Site {
        stage: None,
        layer: Name::new(),
    });
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::LengthMismatch { expected, got } => write!(
                f,
                "buffer length mismatch: expected {expected} elements, got {got}"
            ),
            Error::TooManyClasses { classes, max } => write!(
                f,
                "{classes} classes requested, the core supports at most {max}"
            ),
            Error::NoClasses => write!(f, "a label space needs at least one class"),
            Error::Truncated { needed, len } => write!(
                f,
                "file truncated: {len} bytes, the header says at least {needed}"
            ),
            Error::HeaderSyntax { offset } => {
                write!(f, "safetensors header is malformed at byte {offset}")
            }
            Error::MissingMetadata { key } => write!(f, "__metadata__ has no `{key}` entry"),
            Error::BadMetadata { key } => write!(f, "__metadata__ `{key}` has an unusable value"),
            Error::FormatVersion { found, supported } => write!(
                f,
                "weight format version {found}; this core reads version {supported}"
            ),
            Error::Checksum { stored, computed } => write!(
                f,
                "checksum mismatch: stored crc32 {stored:08x}, content gives {computed:08x} (the file is corrupt)"
            ),
            Error::TooManyTensors { max } => write!(f, "more than {max} tensors"),
            Error::NameTooLong { offset } => write!(
                f,
                "tensor name at byte {offset} is longer than {} bytes",
                crate::name::MAX_NAME
            ),
            Error::DuplicateTensor { name } => write!(f, "tensor `{name}` appears twice"),
            Error::TensorDtype { name } => write!(f, "tensor `{name}` has an unsupported dtype"),
            Error::TensorOffsets { name } => write!(
                f,
                "tensor `{name}`: data offsets outside the data section, overlapping, or not shape × dtype"
            ),
            Error::TensorMissing { name } => write!(f, "tensor `{name}` is missing"),
            Error::TensorShape {
                name,
                expected,
                found,
            } => write!(
                f,
                "tensor `{name}` has shape {found}, the stored config needs {expected}"
            ),
            Error::UnusedTensor { name } => write!(
                f,
                "tensor `{name}` is not read by the network the stored config describes"
            ),
            Error::Config(e) => write!(f, "invalid stored config: {e}"),
            Error::IntegerScheme { found, supported } => write!(
                f,
                "int8 file of integer scheme `{found}`; this core implements `{supported}`"
            ),
            Error::QuantParam { name } => write!(
                f,
                "tensor `{name}` holds a value outside the integer scheme's range"
            ),
            Error::Unsupported { what } => write!(f, "not supported by the int8 core: {what}"),
            Error::PairMismatch { left, right } => write!(
                f,
                "left image is {}x{}, right image {}x{}",
                left[0], left[1], right[0], right[1]
            ),
            Error::InputSize {
                width,
                height,
                bytes,
            } => write!(
                f,
                "image {width}x{height} with {bytes} bytes: needs width × height × 3 bytes"
            ),
            Error::ImageSides { width, height } => write!(
                f,
                "image {width}x{height}: each side must be 1 to {} pixels",
                crate::MAX_SIDE
            ),
            Error::ScratchTooSmall { needed, got } => write!(
                f,
                "scratch buffer holds {got} bytes, this input needs {needed}"
            ),
            Error::OutputSize {
                what,
                expected,
                got,
            } => write!(
                f,
                "output `{what}` holds {got} elements, the input needs {expected}"
            ),
            Error::Layout(Site { stage, layer }) => {
                f.write_str("internal scratch layout violated (a defect of s3m-core)")?;
                if let Some(stage) = stage {
                    write!(f, " in stage {stage:?}")?;
                }
                if !layer.as_str().is_empty() {
                    write!(f, " at layer `{layer}`")?;
                }
                Ok(())
            }
        }
    }
}

impl From<ConfigError> for Error {
    fn from(e: ConfigError) -> Self {
        Error::Config(e)
    }
}

impl core::error::Error for Error {}
