//! Reading the header: the JSON walk that fills the tensor table and collects the metadata,
//! and the table checks that run once the checksum has been verified.

use super::json::{Lexer, SyntaxError};
use super::metadata::{HOST_KEYS, KEYS};
use super::{DType, Entry, MAX_TENSORS, PREFIX, Precision};
use crate::Error;
use crate::name::{MAX_NAME, Name};
use heapless::Vec;

fn syntax(e: SyntaxError) -> Error {
    Error::HeaderSyntax { offset: e.offset }
}

/// State while the header is read. Problems that are not JSON syntax are `deferred` (the
/// first one is kept) until the checksum has been verified.
pub(super) struct Reader<'a, 't> {
    pub header: &'a str,
    pub data_len: usize,
    /// Raw text and file offset of each of [`KEYS`].
    pub meta: [Option<(&'a str, usize)>; KEYS.len()],
    pub seen_metadata: bool,
    /// The caller's table (`TensorTable::entries`), filled in place.
    pub entries: &'t mut Vec<Entry, MAX_TENSORS>,
    pub deferred: Option<Error>,
}

impl<'a> Reader<'a, '_> {
    fn defer(&mut self, e: Error) {
        self.deferred.get_or_insert(e);
    }

    pub fn get(&self, key: &'static str) -> Result<(&'a str, usize), Error> {
        let i = KEYS.iter().position(|k| *k == key);
        let value = i.and_then(|i| self.meta.get(i).copied().flatten());
        value.ok_or(Error::MissingMetadata { key })
    }

    pub fn read(&mut self) -> Result<(), Error> {
        let mut lx = Lexer::new(self.header, PREFIX);
        lx.begin_object().map_err(syntax)?;
        let mut first = true;
        while let Some((key, at)) = lx.next_key(&mut first).map_err(syntax)? {
            if key == "__metadata__" {
                self.read_metadata(&mut lx)?;
            } else {
                self.read_tensor(&mut lx, key, at)?;
            }
        }
        lx.finish().map_err(syntax)
    }

    fn read_metadata(&mut self, lx: &mut Lexer<'a>) -> Result<(), Error> {
        if core::mem::replace(&mut self.seen_metadata, true) {
            self.defer(Error::BadMetadata {
                key: "__metadata__",
            });
        }
        lx.begin_object().map_err(syntax)?;
        let mut first = true;
        while let Some((key, _)) = lx.next_key(&mut first).map_err(syntax)? {
            let value = lx.string().map_err(syntax)?;
            if HOST_KEYS.contains(&key) {
                continue;
            }
            let i = KEYS.iter().position(|k| *k == key);
            match i.and_then(|i| Some((self.meta.get_mut(i)?, *KEYS.get(i)?))) {
                Some((slot @ None, _)) => *slot = Some(value),
                Some((_, key)) => self.defer(Error::BadMetadata { key }),
                None => self.defer(Error::BadMetadata {
                    key: "__metadata__",
                }),
            }
        }
        Ok(())
    }

    /// One `name: {"dtype", "shape", "data_offsets"}` entry; `at` is the name's file offset.
    fn read_tensor(&mut self, lx: &mut Lexer<'a>, name: &'a str, at: usize) -> Result<(), Error> {
        if name.len() > MAX_NAME {
            return Err(Error::NameTooLong { offset: at });
        }
        // Names are compared as raw text, so an escape would make two spellings of one name.
        if let Some(i) = name.find('\\') {
            return Err(Error::HeaderSyntax { offset: at + i });
        }
        let too_many = Error::TooManyTensors { max: MAX_TENSORS };
        if self.entries.is_full() {
            return Err(too_many);
        }
        let (mut dtype, mut shape, mut offsets) = (None, None, None);
        lx.begin_object().map_err(syntax)?;
        let mut first = true;
        while let Some((key, key_at)) = lx.next_key(&mut first).map_err(syntax)? {
            let repeated = match key {
                "dtype" => dtype.replace(lx.string().map_err(syntax)?.0).is_some(),
                "shape" => shape.replace(integers::<4>(lx)?).is_some(),
                "data_offsets" => {
                    let (o, n) = integers::<2>(lx)?;
                    if n != 2 {
                        return Err(Error::HeaderSyntax {
                            offset: lx.offset(),
                        });
                    }
                    offsets.replace(o).is_some()
                }
                _ => true,
            };
            if repeated {
                return Err(Error::HeaderSyntax { offset: key_at });
            }
        }
        let (Some(dtype), Some((dims, rank)), Some([begin, end])) = (dtype, shape, offsets) else {
            return Err(Error::HeaderSyntax { offset: at });
        };
        let name_at = u32::try_from(at.saturating_sub(PREFIX))
            .map_err(|_| Error::HeaderSyntax { offset: at })?;

        let dtype = DType::from_name(dtype).unwrap_or_else(|| {
            self.defer(Error::TensorDtype {
                name: Name::from(name),
            });
            DType::F32
        });
        let dims32 = dims.map(|d| u32::try_from(d).ok());
        let bytes = dims
            .get(..rank)
            .unwrap_or(&[])
            .iter()
            .try_fold(1u64, |n, &d| n.checked_mul(d))
            .and_then(|n| n.checked_mul(dtype.size() as u64));
        let fits = dims32.iter().all(Option::is_some)
            && begin <= end
            && end <= self.data_len as u64
            && bytes == Some(end - begin);
        if !fits {
            self.defer(Error::TensorOffsets {
                name: Name::from(name),
            });
        }
        let entry = Entry {
            begin: usize::try_from(begin).unwrap_or(0),
            dims: dims32.map(|d| d.unwrap_or(0)),
            name_at,
            name_len: name.len() as u8,
            rank: rank as u8,
            dtype,
        };
        self.entries.push(entry).map_err(|_| too_many)
    }

    /// Checks dtypes, names and offsets; sorts the table by name and writes the data order
    /// into `order` (empty).
    pub fn check_tensors(
        &mut self,
        precision: Precision,
        order: &mut Vec<u16, MAX_TENSORS>,
    ) -> Result<(), Error> {
        let header = self.header;
        let err_name = |e: &Entry| Name::from(e.name(header));
        let entries = self.entries.as_mut_slice();
        if let Some(e) = entries.iter().find(|e| !precision.accepts(e.dtype)) {
            return Err(Error::TensorDtype { name: err_name(e) });
        }
        entries.sort_unstable_by(|a, b| a.name(header).cmp(b.name(header)));
        for pair in entries.windows(2) {
            if let [a, b] = pair
                && a.name(header) == b.name(header)
            {
                return Err(Error::DuplicateTensor { name: err_name(a) });
            }
        }

        for i in 0..entries.len() {
            // entries.len() <= MAX_TENSORS = the capacity, and MAX_TENSORS fits u16.
            let i = u16::try_from(i).map_err(|_| Error::TooManyTensors { max: MAX_TENSORS })?;
            order
                .push(i)
                .map_err(|_| Error::TooManyTensors { max: MAX_TENSORS })?;
        }
        let span = |i: u16| entries.get(usize::from(i)).map(|e| (e.begin, e.end()));
        order.sort_unstable_by_key(|&i| span(i));
        // Contiguous from 0 to the end of the data: no overlap, no hole, nothing outside.
        let mut next = 0;
        let mut last = Name::new();
        for &i in order.iter() {
            let Some(e) = entries.get(usize::from(i)) else {
                continue;
            };
            last = err_name(e);
            match e.end() {
                Some(end) if e.begin == next => next = end,
                _ => return Err(Error::TensorOffsets { name: last }),
            }
        }
        if next != self.data_len {
            return Err(Error::TensorOffsets { name: last });
        }
        Ok(())
    }
}

/// An array of at most `N` integers and how many there were.
fn integers<const N: usize>(lx: &mut Lexer<'_>) -> Result<([u64; N], usize), Error> {
    let mut out = [0; N];
    let mut n = 0;
    lx.begin_array().map_err(syntax)?;
    let mut first = true;
    while lx.next_item(&mut first).map_err(syntax)? {
        let at = lx.offset();
        let slot = out.get_mut(n).ok_or(Error::HeaderSyntax { offset: at })?;
        *slot = lx.integer().map_err(syntax)?;
        n += 1;
    }
    Ok((out, n))
}
