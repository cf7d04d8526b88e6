//! CRC-32/ISO-HDLC, the checksum of zlib's `crc32` (and Python's `zlib.crc32`), which the
//! exporter writes: reflected polynomial 0xEDB88320, initial value and final xor 0xFFFFFFFF.
//!
//! The arithmetic is the `crc` crate's; this module only keeps zlib's composable
//! `update(crc, bytes)` convention, which the checksum (computed over the file around its own
//! digits) and the tests use.

use crc::{CRC_32_ISO_HDLC, Crc, Table};

/// Slicing-by-16: sixteen 256-entry tables (16 KiB), computed at compile time into read-only
/// data, never on the stack. Measured on x86-64 over 64 MiB: about 2.0 GB/s, against 1.2 GB/s
/// for the slicing-by-8 code this replaced and 0.26 GB/s for the one-table `Table<1>` (1 KiB).
/// The checksum runs over the whole model at every load (and over every bit flip of a model
/// in the tests), so the speed is worth the 15 KiB of flash.
const CRC32: Crc<u32, Table<16>> = Crc::<u32, Table<16>>::new(&CRC_32_ISO_HDLC);

/// Continues `crc` over `bytes` (zlib's convention: start from 0, and
/// `update(update(0, a), b) == crc32(a ++ b)`), so a file can be checked in pieces.
pub fn update(crc: u32, bytes: &[u8]) -> u32 {
    // A finished CRC is the register xor 0xFFFFFFFF; the crate takes the initial register
    // unreflected and reflects it (the algorithm's `refin`), so hand it back reflected.
    let mut digest = CRC32.digest_with_initial((!crc).reverse_bits());
    digest.update(bytes);
    digest.finalize()
}

/// The CRC-32 of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    CRC32.checksum(bytes)
}

/// Writes the checksum of a weight file whose content was edited: the CRC-32 of the file
/// without the 8 digits of its first `"checksum":"crc32:` entry, in those digits as lowercase
/// hex. For tools that edit a file on purpose (the tests and the fuzzer break one thing at a
/// time and must get past the checksum). `None` when the file has no such entry.
pub fn seal(file: &mut [u8]) -> Option<u32> {
    const MARKER: &[u8] = br#""checksum":"crc32:"#;
    let at = file.windows(MARKER.len()).position(|w| w == MARKER)? + MARKER.len();
    let end = at.checked_add(8)?;
    let (before, rest) = file.split_at_checked(at)?;
    let after = rest.get(8..)?;
    let crc = update(update(0, before), after);
    let digits = file.get_mut(at..end)?;
    for (i, d) in digits.iter_mut().enumerate() {
        *d = char::from_digit((crc >> (28 - 4 * i)) & 0xf, 16)? as u8;
    }
    Some(crc)
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;

    #[test]
    fn matches_the_check_value_and_composes() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        assert_eq!(update(0, b"123456789"), 0xCBF4_3926);
        assert_eq!(update(crc32(b"1234"), b"56789"), 0xCBF4_3926);
        assert_eq!(update(crc32(b"123456789"), b""), 0xCBF4_3926);
        // zlib.crc32(b"The quick brown fox jumps over the lazy dog")
        assert_eq!(
            crc32(b"The quick brown fox jumps over the lazy dog"),
            0x414F_A339
        );
        // Split at every point, across the 16-byte blocks of the sliced tables.
        let text = b"The quick brown fox jumps over the lazy dog";
        for at in 0..=text.len() {
            assert_eq!(update(crc32(&text[..at]), &text[at..]), 0x414F_A339, "{at}");
        }
    }

    #[test]
    fn sealing_writes_the_crc_around_its_own_digits() {
        let mut file = *br#"{"checksum":"crc32:00000000","x":1}"#;
        let crc = seal(&mut file).unwrap();
        let digits = &file[19..27];
        let expected = update(update(0, &file[..19]), &file[27..]);
        assert_eq!(crc, expected);
        assert_eq!(digits, std::format!("{crc:08x}").as_bytes());
        assert_eq!(seal(&mut { *b"{}" }), None);
        assert_eq!(seal(&mut { *br#""checksum":"crc32:0000"# }), None);
    }
}
