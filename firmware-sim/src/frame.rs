//! The image's file formats, shared by the firmware (which reads frames and writes results)
//! and the host tool (which writes frames from PNGs and turns results into `s3m infer`'s
//! pictures). Little-endian throughout; no allocation.
//!
//! Frame file: `S3MF`, width u32, height u32, frame id u32, then the left image and the right
//! image, each RGB8 row-major (width × height × 3 bytes).
//!
//! Result record (one per accepted frame, appended to one results stream): `S3MR`, frame id
//! u32, width u32, height u32, flags u32 (bit 0: disparity follows, bit 1: labels follow),
//! then the disparity as f32 (width × height × 4 bytes) and the labels as u8 (width × height).

/// Bytes before a frame's pixels.
pub const FRAME_HEADER: usize = 16;
/// Bytes before a result's payload.
pub const RESULT_HEADER: usize = 20;
pub const FRAME_MAGIC: [u8; 4] = *b"S3MF";
pub const RESULT_MAGIC: [u8; 4] = *b"S3MR";
pub const HAS_DISPARITY: u32 = 1;
pub const HAS_LABELS: u32 = 2;

/// Bytes of a frame file of `width` × `height` (`None` on overflow).
pub fn frame_len(width: usize, height: usize) -> Option<usize> {
    width
        .checked_mul(height)?
        .checked_mul(6)?
        .checked_add(FRAME_HEADER)
}

/// A frame file's header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameHeader {
    pub width: u32,
    pub height: u32,
    pub id: u32,
}

fn le(b: &[u8], at: usize) -> Option<u32> {
    let w: [u8; 4] = b.get(at..at + 4)?.try_into().ok()?;
    Some(u32::from_le_bytes(w))
}

impl FrameHeader {
    pub fn encode(&self) -> [u8; FRAME_HEADER] {
        let mut h = [0u8; FRAME_HEADER];
        h[..4].copy_from_slice(&FRAME_MAGIC);
        h[4..8].copy_from_slice(&self.width.to_le_bytes());
        h[8..12].copy_from_slice(&self.height.to_le_bytes());
        h[12..16].copy_from_slice(&self.id.to_le_bytes());
        h
    }

    /// The header at the start of `bytes`; `None` if it is shorter or not a frame file.
    pub fn decode(bytes: &[u8]) -> Option<Self> {
        (bytes.get(..4)? == FRAME_MAGIC).then_some(())?;
        Some(Self {
            width: le(bytes, 4)?,
            height: le(bytes, 8)?,
            id: le(bytes, 12)?,
        })
    }
}

/// A result record's header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ResultHeader {
    pub id: u32,
    pub width: u32,
    pub height: u32,
    pub flags: u32,
}

impl ResultHeader {
    pub fn encode(&self) -> [u8; RESULT_HEADER] {
        let mut h = [0u8; RESULT_HEADER];
        h[..4].copy_from_slice(&RESULT_MAGIC);
        for (i, v) in [self.id, self.width, self.height, self.flags]
            .into_iter()
            .enumerate()
        {
            h[4 + 4 * i..8 + 4 * i].copy_from_slice(&v.to_le_bytes());
        }
        h
    }

    pub fn decode(bytes: &[u8]) -> Option<Self> {
        (bytes.get(..4)? == RESULT_MAGIC).then_some(())?;
        Some(Self {
            id: le(bytes, 4)?,
            width: le(bytes, 8)?,
            height: le(bytes, 12)?,
            flags: le(bytes, 16)?,
        })
    }

    /// Payload bytes after the header (`None` on overflow).
    pub fn payload_len(&self) -> Option<usize> {
        let n = (self.width as usize).checked_mul(self.height as usize)?;
        let d = if self.flags & HAS_DISPARITY != 0 {
            // Checked: 2^31 × 2^31 pixels would otherwise wrap to an empty payload.
            n.checked_mul(4)?
        } else {
            0
        };
        let l = if self.flags & HAS_LABELS != 0 { n } else { 0 };
        d.checked_add(l)
    }
}

/// One decoded result record, borrowing the stream.
#[derive(Debug, Clone, Copy)]
pub struct ResultRecord<'a> {
    pub header: ResultHeader,
    /// The disparity's f32 little-endian bytes.
    pub disparity: Option<&'a [u8]>,
    pub labels: Option<&'a [u8]>,
}

impl ResultRecord<'_> {
    /// The disparity as values (the bytes need not be aligned).
    pub fn disparity_at(&self, i: usize) -> Option<f32> {
        // Checked: any index is a question, and one past 2^62 has no value either.
        let at = i.checked_mul(4)?;
        let b = self.disparity?.get(at..at.checked_add(4)?)?;
        Some(f32::from_le_bytes(b.try_into().ok()?))
    }
}

/// The records of a results stream in order; stops at the first malformed or cut record
/// (`Err` with its byte offset).
pub fn records(stream: &[u8]) -> impl Iterator<Item = Result<ResultRecord<'_>, usize>> {
    let mut at = 0usize;
    let mut failed = false;
    core::iter::from_fn(move || {
        if failed || at == stream.len() {
            return None;
        }
        let rec = (|| {
            let rest = &stream[at..];
            let header = ResultHeader::decode(rest)?;
            let n = header.width as usize * header.height as usize;
            let body = rest.get(RESULT_HEADER..RESULT_HEADER + header.payload_len()?)?;
            let (disparity, labels) = match header.flags & HAS_DISPARITY != 0 {
                true => (Some(&body[..4 * n]), &body[4 * n..]),
                false => (None, body),
            };
            let labels = (header.flags & HAS_LABELS != 0).then_some(labels);
            Some((
                ResultRecord {
                    header,
                    disparity,
                    labels,
                },
                RESULT_HEADER + body.len(),
            ))
        })();
        Some(match rec {
            Some((r, len)) => {
                at += len;
                Ok(r)
            }
            None => {
                failed = true;
                Err(at)
            }
        })
    })
}

/// The non-empty lines of a frame list (one frame file path per line; `#` starts a comment
/// line; surrounding spaces and a trailing `\r` are ignored).
pub fn list_lines(list: &[u8]) -> ListLines<'_> {
    ListLines { rest: list }
}

/// Iterator of [`list_lines`] (a named type, so a platform can keep it in a struct).
#[derive(Debug, Clone)]
pub struct ListLines<'a> {
    rest: &'a [u8],
}

impl<'a> Iterator for ListLines<'a> {
    type Item = &'a [u8];

    fn next(&mut self) -> Option<&'a [u8]> {
        while !self.rest.is_empty() {
            let end = self.rest.iter().position(|&b| b == b'\n');
            let (line, rest) = match end {
                Some(i) => (&self.rest[..i], &self.rest[i + 1..]),
                None => (self.rest, &[][..]),
            };
            self.rest = rest;
            let line = line.trim_ascii();
            if !line.is_empty() && line[0] != b'#' {
                return Some(line);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_round_trip_and_reject_other_magic() {
        let f = FrameHeader {
            width: 96,
            height: 64,
            id: 7,
        };
        assert_eq!(FrameHeader::decode(&f.encode()), Some(f));
        let mut bad = f.encode();
        bad[0] = b'X';
        assert_eq!(FrameHeader::decode(&bad), None);
        assert_eq!(FrameHeader::decode(&f.encode()[..15]), None);
        let r = ResultHeader {
            id: 3,
            width: 5,
            height: 2,
            flags: HAS_DISPARITY | HAS_LABELS,
        };
        assert_eq!(ResultHeader::decode(&r.encode()), Some(r));
        assert_eq!(r.payload_len(), Some(50));
        assert_eq!(frame_len(96, 64), Some(16 + 96 * 64 * 6));
        assert_eq!(frame_len(usize::MAX, 2), None);
        let huge = ResultHeader {
            width: 1 << 31,
            height: 1 << 31,
            flags: HAS_DISPARITY,
            ..r
        };
        assert_eq!(huge.payload_len(), None);
    }

    #[test]
    fn records_split_a_stream_and_stop_at_a_cut_one() {
        let mut s = [0u8; 2 * (RESULT_HEADER + 10) + RESULT_HEADER + 1];
        let h = |id| ResultHeader {
            id,
            width: 2,
            height: 1,
            flags: HAS_DISPARITY | HAS_LABELS,
        };
        let rec = RESULT_HEADER + 10;
        for (i, id) in [4u32, 9].into_iter().enumerate() {
            s[i * rec..i * rec + RESULT_HEADER].copy_from_slice(&h(id).encode());
            s[i * rec + RESULT_HEADER..i * rec + RESULT_HEADER + 4]
                .copy_from_slice(&1.5f32.to_le_bytes());
            s[i * rec + RESULT_HEADER + 8] = 3;
        }
        s[2 * rec..2 * rec + RESULT_HEADER].copy_from_slice(&h(11).encode());
        let got: [_; 3] = core::array::from_fn(|_| None::<Result<(u32, f32, u8), usize>>);
        let mut got = got;
        for (slot, r) in got.iter_mut().zip(records(&s)) {
            *slot = Some(r.map(|r| {
                (
                    r.header.id,
                    r.disparity_at(0).unwrap(),
                    r.labels.unwrap()[0],
                )
            }));
        }
        assert_eq!(
            got,
            [
                Some(Ok((4, 1.5, 3))),
                Some(Ok((9, 1.5, 3))),
                Some(Err(2 * rec))
            ]
        );
        assert_eq!(records(&s).count(), 3, "nothing after the cut record");
        let first = records(&s).next().unwrap().unwrap();
        assert_eq!(first.disparity_at(usize::MAX), None);
    }

    #[test]
    fn list_lines_skip_blanks_and_comments() {
        let list = b"# frames\r\na.s3mf\r\n\n  b.s3mf  \n";
        let mut it = list_lines(list);
        assert_eq!(it.next(), Some(&b"a.s3mf"[..]));
        assert_eq!(it.next(), Some(&b"b.s3mf"[..]));
        assert_eq!(it.next(), None);
    }
}
