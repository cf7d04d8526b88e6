//! Weight files (`docs/weights-format.md`): one safetensors file, read in place.
//!
//! [`WeightFile::parse`] validates everything once (layout, header JSON, metadata, version,
//! checksum, dtypes, offsets, names, config) so that the forward pass can trust what it gets;
//! afterwards a lookup is a binary search in a fixed table and a tensor is a slice of the
//! caller's bytes. Nothing is allocated; the table is a fixed-capacity [`TensorTable`] (about
//! 70 KiB, which is why the number of tensors is bounded) that the caller owns and the
//! [`WeightFile`] borrows, so that it is never moved or copied on the stack: an ECU keeps it
//! in a static, and `Model::new` then needs a few KiB of stack.
//!
//! Checks run in an order that names the real cause: the length prefix and the JSON syntax
//! first (nothing can be read without them), then the format and its version (a future
//! version may change everything after it), then the checksum, and only then what the header
//! says about tensors and the network, so a corrupted file reports corruption.

pub mod crc32;
mod header;
mod json;
mod metadata;

pub use metadata::KEYS as METADATA_KEYS;
#[cfg(test)]
mod tests;

use crate::config::Config;
use crate::name::Name;
use crate::{Error, Shape};
use core::fmt;
use header::Reader;
use heapless::Vec;
use metadata::KEYS;

/// Most tensors a file may hold (the `paper` network has about 900).
pub const MAX_TENSORS: usize = 2048;
/// The format version this core reads.
pub const FORMAT_VERSION: u32 = 1;
/// Largest header accepted (safetensors' own limit); it keeps file offsets of names in u32.
pub const MAX_HEADER: usize = 100_000_000;

/// Bytes of the little-endian u64 header length that starts the file.
const PREFIX: usize = 8;

/// Element type of a stored tensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DType {
    F32,
    /// IEEE binary16.
    F16,
    /// The integer types of int8 files (`docs/int8-scheme.md`), little-endian.
    I8,
    I16,
    I32,
    U8,
}

impl DType {
    const ALL: [DType; 6] = [
        DType::F32,
        DType::F16,
        DType::I8,
        DType::I16,
        DType::I32,
        DType::U8,
    ];

    /// Bytes per element.
    pub const fn size(self) -> usize {
        match self {
            DType::F32 | DType::I32 => 4,
            DType::F16 | DType::I16 => 2,
            DType::I8 | DType::U8 => 1,
        }
    }

    /// The safetensors name.
    pub const fn name(self) -> &'static str {
        match self {
            DType::F32 => "F32",
            DType::F16 => "F16",
            DType::I8 => "I8",
            DType::I16 => "I16",
            DType::I32 => "I32",
            DType::U8 => "U8",
        }
    }

    fn from_name(s: &str) -> Option<Self> {
        DType::ALL.into_iter().find(|d| d.name() == s)
    }
}

/// The precision a file was exported at (`precision` metadata); every tensor of a float file
/// has its dtype, an int8 file holds integer tensors only.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    F32,
    F16,
    /// The integer network of `docs/int8-scheme.md` (`integer_scheme` [`INTEGER_SCHEME`]).
    Int8,
}

impl Precision {
    /// The weights' dtype.
    pub const fn dtype(self) -> DType {
        match self {
            Precision::F32 => DType::F32,
            Precision::F16 => DType::F16,
            Precision::Int8 => DType::I8,
        }
    }

    /// Whether a tensor of this file may have dtype `d`.
    pub const fn accepts(self, d: DType) -> bool {
        match self {
            Precision::F32 => matches!(d, DType::F32),
            Precision::F16 => matches!(d, DType::F16),
            Precision::Int8 => matches!(d, DType::I8 | DType::I16 | DType::I32 | DType::U8),
        }
    }

    /// The metadata value.
    pub const fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F16 => "f16",
            Precision::Int8 => "int8",
        }
    }

    /// The `integer_scheme` metadata value a file of this precision must carry.
    pub const fn integer_scheme(self) -> &'static str {
        match self {
            Precision::F32 | Precision::F16 => "none",
            Precision::Int8 => INTEGER_SCHEME,
        }
    }
}

/// The integer scheme this core implements (`docs/int8-scheme.md`); an int8 file with any
/// other value is refused ([`Error::IntegerScheme`]).
pub const INTEGER_SCHEME: &str = "s3m-int8/1";

/// How input bytes become network inputs (`input_normalisation`): `f32(byte) · scale + offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Normalisation {
    pub scale: f32,
    pub offset: f32,
}

impl Normalisation {
    /// One channel value, computed in f32 without fused multiply-add, as the trainer does.
    pub fn apply(&self, byte: u8) -> f32 {
        f32::from(byte) * self.scale + self.offset
    }
}

/// A tensor's bytes inside the file (little-endian, row-major).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tensor<'a> {
    pub name: &'a str,
    pub dtype: DType,
    pub shape: Shape,
    pub data: &'a [u8],
}

impl<'a> Tensor<'a> {
    pub fn elements(&self) -> usize {
        self.shape.elements().unwrap_or(0)
    }

    /// The bytes of elements `[start, end)`; `Err(Error::LengthMismatch)` if that range is
    /// not inside the tensor.
    fn span(&self, start: usize, end: usize) -> Result<&'a [u8], Error> {
        let elements = self.elements();
        let size = self.dtype.size();
        (start <= end && end <= elements)
            .then(|| {
                self.data
                    .get(start.checked_mul(size)?..end.checked_mul(size)?)
            })
            .flatten()
            .ok_or(Error::LengthMismatch {
                expected: elements,
                got: end,
            })
    }

    /// `Err(Error::TensorDtype)` unless the tensor has dtype `d`.
    fn expect(&self, d: DType) -> Result<(), Error> {
        match self.dtype == d {
            true => Ok(()),
            false => Err(Error::TensorDtype {
                name: Name::from(self.name),
            }),
        }
    }

    /// Widens elements `[start, start + out.len())` of a float tensor to f32 into `out`;
    /// `Err(Error::LengthMismatch)` if that range is not inside the tensor,
    /// `Err(Error::TensorDtype)` for an integer tensor (the f32 path never reads one).
    pub fn read(&self, start: usize, out: &mut [f32]) -> Result<(), Error> {
        let bytes = self.span(start, start.saturating_add(out.len()))?;
        match self.dtype {
            DType::F32 => {
                for (o, b) in out.iter_mut().zip(bytes.as_chunks::<4>().0) {
                    *o = f32::from_le_bytes(*b);
                }
            }
            DType::F16 => {
                for (o, b) in out.iter_mut().zip(bytes.as_chunks::<2>().0) {
                    *o = half::f16::from_le_bytes(*b).to_f32();
                }
            }
            DType::I8 | DType::I16 | DType::I32 | DType::U8 => self.expect(DType::F32)?,
        }
        Ok(())
    }

    /// The elements of an I8 tensor, in place (any alignment: i8 has size 1).
    pub fn i8s(&self) -> Result<&'a [i8], Error> {
        self.expect(DType::I8)?;
        let bytes = self.span(0, self.elements())?;
        Ok(bytemuck::cast_slice(bytes))
    }

    /// The elements of a U8 tensor, in place.
    pub fn u8s(&self) -> Result<&'a [u8], Error> {
        self.expect(DType::U8)?;
        self.span(0, self.elements())
    }

    /// The elements of an I16 tensor (little-endian, read at any alignment).
    pub fn i16s(&self) -> Result<impl ExactSizeIterator<Item = i16> + 'a, Error> {
        self.expect(DType::I16)?;
        let bytes = self.span(0, self.elements())?;
        Ok(bytes
            .as_chunks::<2>()
            .0
            .iter()
            .map(|b| i16::from_le_bytes(*b)))
    }

    /// The elements of an I32 tensor (little-endian, read at any alignment).
    pub fn i32s(&self) -> Result<impl ExactSizeIterator<Item = i32> + 'a, Error> {
        self.expect(DType::I32)?;
        let bytes = self.span(0, self.elements())?;
        Ok(bytes
            .as_chunks::<4>()
            .0
            .iter()
            .map(|b| i32::from_le_bytes(*b)))
    }

    /// Element `i` of an I16 tensor.
    pub fn i16_at(&self, i: usize) -> Result<i16, Error> {
        self.expect(DType::I16)?;
        let b = self.span(i, i.saturating_add(1))?;
        let b = b.first_chunk::<2>().ok_or(Error::LAYOUT)?;
        Ok(i16::from_le_bytes(*b))
    }

    /// Element `i` of an I32 tensor.
    pub fn i32_at(&self, i: usize) -> Result<i32, Error> {
        self.expect(DType::I32)?;
        let b = self.span(i, i.saturating_add(1))?;
        let b = b.first_chunk::<4>().ok_or(Error::LAYOUT)?;
        Ok(i32::from_le_bytes(*b))
    }
}

/// One tensor of the table: the name as a span of the header, the shape, the data start.
#[derive(Clone, Copy)]
struct Entry {
    /// Start of the data, relative to the data section.
    begin: usize,
    dims: [u32; 4],
    /// Start of the name, relative to the header.
    name_at: u32,
    name_len: u8,
    rank: u8,
    dtype: DType,
}

const _: () = assert!(core::mem::size_of::<Entry>() <= 32);
// `order` holds table positions as u16.
const _: () = assert!(MAX_TENSORS <= 1 << 16);

impl Entry {
    fn shape(&self) -> Shape {
        let mut s = Shape::default();
        for (d, &v) in s.dims.iter_mut().zip(&self.dims) {
            *d = v as usize;
        }
        s.rank = usize::from(self.rank).min(4);
        s
    }

    /// End of the data (checked at parse time, so `None` only for a damaged table).
    fn end(&self) -> Option<usize> {
        let bytes = self.shape().elements()?.checked_mul(self.dtype.size())?;
        self.begin.checked_add(bytes)
    }

    fn name<'a>(&self, header: &'a str) -> &'a str {
        let at = self.name_at as usize;
        header
            .get(at..at.saturating_add(usize::from(self.name_len)))
            .unwrap_or("")
    }
}

/// The tensor table a [`WeightFile`] is parsed into and borrows (see the module
/// documentation); reused by each parse.
pub struct TensorTable {
    /// Sorted by name.
    entries: Vec<Entry, MAX_TENSORS>,
    /// Indices into `entries`, in data-offset order.
    order: Vec<u16, MAX_TENSORS>,
}

impl TensorTable {
    pub const fn new() -> Self {
        Self {
            entries: Vec::new(),
            order: Vec::new(),
        }
    }
}

impl Default for TensorTable {
    fn default() -> Self {
        Self::new()
    }
}

/// A validated weight file, borrowing its bytes and its tensor table.
pub struct WeightFile<'a> {
    bytes: &'a [u8],
    header: &'a str,
    config: Config,
    precision: Precision,
    normalisation: Normalisation,
    norm_epsilon: f32,
    checksum: u32,
    meta: [Option<&'a str>; KEYS.len()],
    /// Sorted by name.
    entries: &'a [Entry],
    /// Indices into `entries`, in data-offset order.
    order: &'a [u16],
}

impl<'a> WeightFile<'a> {
    /// Validates the whole file (see the module documentation for the order of the checks)
    /// into `table`, which the file then borrows.
    pub fn parse(bytes: &'a [u8], table: &'a mut TensorTable) -> Result<Self, Error> {
        table.entries.clear();
        table.order.clear();
        let len = bytes.len();
        let prefix = bytes.first_chunk::<PREFIX>().ok_or(Error::Truncated {
            needed: PREFIX as u64,
            len,
        })?;
        let needed = u64::from_le_bytes(*prefix).saturating_add(PREFIX as u64);
        let data_start = usize::try_from(needed)
            .ok()
            .filter(|&s| s <= len)
            .ok_or(Error::Truncated { needed, len })?;
        if data_start.saturating_sub(PREFIX) > MAX_HEADER {
            return Err(Error::HeaderSyntax { offset: 0 });
        }
        let raw = bytes.get(PREFIX..data_start).unwrap_or(&[]);
        let header = core::str::from_utf8(raw).map_err(|e| Error::HeaderSyntax {
            offset: PREFIX + e.valid_up_to(),
        })?;
        let mut r = Reader {
            header,
            data_len: len.saturating_sub(data_start),
            meta: [None; KEYS.len()],
            seen_metadata: false,
            entries: &mut table.entries,
            deferred: None,
        };
        r.read()?;

        let format = r.get("format")?.0;
        if format != "s3m" {
            return Err(Error::BadMetadata { key: "format" });
        }
        let found = metadata::version(r.get("format_version")?.0)?;
        if found != FORMAT_VERSION {
            return Err(Error::FormatVersion {
                found,
                supported: FORMAT_VERSION,
            });
        }
        for key in KEYS {
            r.get(key)?;
        }
        let (text, at) = r.get("checksum")?;
        let stored = metadata::checksum(text)?;
        let digits = at.saturating_add(metadata::CHECKSUM_PREFIX);
        let before = bytes.get(..digits).unwrap_or(&[]);
        let after = bytes.get(digits.saturating_add(8)..).unwrap_or(&[]);
        let computed = crc32::update(crc32::update(0, before), after);
        if stored != computed {
            // A file cut inside its data section says so rather than only failing its
            // checksum (with a matching checksum, such offsets are a bad table instead).
            let data_end = r.entries.iter().filter_map(Entry::end).max();
            if let Some(end) = data_end.filter(|&end| end > r.data_len) {
                return Err(Error::Truncated {
                    needed: data_start.saturating_add(end) as u64,
                    len,
                });
            }
            return Err(Error::Checksum { stored, computed });
        }
        if let Some(e) = r.deferred {
            return Err(e);
        }

        let precision = metadata::precision(r.get("precision")?.0)?;
        let scheme = r.get("integer_scheme")?.0;
        if scheme != precision.integer_scheme() {
            return Err(match precision {
                Precision::Int8 => Error::IntegerScheme {
                    found: Name::from(scheme),
                    supported: INTEGER_SCHEME,
                },
                _ => Error::BadMetadata {
                    key: "integer_scheme",
                },
            });
        }
        let norm_epsilon = metadata::epsilon(r.get("norm_epsilon")?.0)?;
        let normalisation = metadata::normalisation(r.get("input_normalisation")?.0)?;
        r.check_tensors(precision, &mut table.order)?;
        let config = metadata::config(r.get("config")?.0)?;
        config.validate()?;
        metadata::class_table(
            r.get("classes")?.0,
            r.get("class_colors")?.0,
            config.classes,
        )?;
        let meta = r.meta.map(|m| m.map(|(text, _)| text));
        let table: &'a TensorTable = table;

        Ok(Self {
            bytes,
            header,
            config,
            precision,
            normalisation,
            norm_epsilon,
            checksum: stored,
            meta,
            entries: &table.entries,
            order: &table.order,
        })
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    pub fn precision(&self) -> Precision {
        self.precision
    }

    pub fn normalisation(&self) -> Normalisation {
        self.normalisation
    }

    pub fn norm_epsilon(&self) -> f32 {
        self.norm_epsilon
    }

    /// The stored (and verified) CRC-32.
    pub fn checksum(&self) -> u32 {
        self.checksum
    }

    pub fn tensor_count(&self) -> usize {
        self.entries.len()
    }

    fn entries(&self) -> &'a [Entry] {
        self.entries
    }

    /// Position of `name` in the table (0..tensor_count, in name order).
    pub fn index(&self, name: &str) -> Option<usize> {
        self.entries()
            .binary_search_by(|e| e.name(self.header).cmp(name))
            .ok()
    }

    /// The name at table position `i`.
    pub fn name_at(&self, i: usize) -> &'a str {
        self.entries().get(i).map_or("", |e| e.name(self.header))
    }

    /// The tensor `name` with whatever shape it has.
    pub fn get(&self, name: &str) -> Option<Tensor<'a>> {
        let i = self.index(name)?;
        self.entries().get(i).map(|e| self.make(e))
    }

    /// The tensor `name`, which must have exactly `shape`.
    pub fn tensor(&self, name: &str, shape: &[usize]) -> Result<Tensor<'a>, Error> {
        self.lookup(name, shape).map(|(_, t)| t)
    }

    /// [`WeightFile::tensor`] with its table position (see [`WeightFile::index`]).
    pub fn lookup(&self, name: &str, shape: &[usize]) -> Result<(usize, Tensor<'a>), Error> {
        let missing = || Error::TensorMissing {
            name: Name::from(name),
        };
        let i = self.index(name).ok_or_else(missing)?;
        let t = self
            .entries()
            .get(i)
            .map(|e| self.make(e))
            .ok_or_else(missing)?;
        if t.shape.as_slice() != shape {
            return Err(Error::TensorShape {
                name: Name::from(name),
                expected: Shape::new(shape),
                found: t.shape,
            });
        }
        Ok((i, t))
    }

    /// Every tensor, in data-offset order.
    pub fn tensors(&self) -> impl Iterator<Item = Tensor<'a>> + '_ {
        self.order
            .iter()
            .filter_map(|&i| self.entries.get(usize::from(i)))
            .map(|e| self.make(e))
    }

    fn make(&self, e: &Entry) -> Tensor<'a> {
        let start = PREFIX + self.header.len();
        let data = e.end().and_then(|end| {
            self.bytes
                .get(start.checked_add(e.begin)?..start.checked_add(end)?)
        });
        Tensor {
            name: e.name(self.header),
            dtype: e.dtype,
            shape: e.shape(),
            data: data.unwrap_or(&[]),
        }
    }

    /// The raw text of metadata value `key` between its quotes (still JSON-escaped), for
    /// tools that parse it with a std JSON library.
    pub fn metadata(&self, key: &str) -> Option<&'a str> {
        let i = KEYS.iter().position(|k| *k == key)?;
        self.meta.get(i).copied().flatten()
    }

    pub fn bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// N, the header's length in bytes (the data section starts at 8 + N).
    pub fn header_len(&self) -> usize {
        self.header.len()
    }
}

/// Which tensors of a file a forward pass read (a bit per table position), so that loading
/// can refuse a file with tensors the configured network never reads.
#[derive(Clone)]
pub struct Reads {
    bits: [u64; MAX_TENSORS / 64],
}

impl Default for Reads {
    fn default() -> Self {
        Self {
            bits: [0; MAX_TENSORS / 64],
        }
    }
}

impl Reads {
    /// [`WeightFile::tensor`], marking the tensor as read.
    pub fn tensor<'a>(
        &mut self,
        file: &WeightFile<'a>,
        name: &Name,
        shape: &[usize],
    ) -> Result<Tensor<'a>, Error> {
        let (i, t) = file.lookup(name.as_str(), shape)?;
        if let Some(word) = self.bits.get_mut(i / 64) {
            *word |= 1 << (i % 64);
        }
        Ok(t)
    }

    /// The first tensor of `file` (in name order) that was not read.
    pub fn first_unread<'a>(&self, file: &WeightFile<'a>) -> Option<&'a str> {
        (0..file.tensor_count())
            .find(|&i| {
                self.bits
                    .get(i / 64)
                    .is_some_and(|w| w & (1 << (i % 64)) == 0)
            })
            .map(|i| file.name_at(i))
    }
}

impl fmt::Debug for WeightFile<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("WeightFile")
            .field("bytes", &self.bytes.len())
            .field("tensors", &self.entries.len())
            .field("precision", &self.precision)
            .field("checksum", &format_args!("{:08x}", self.checksum))
            .finish_non_exhaustive()
    }
}
