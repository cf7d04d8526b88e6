//! CRC-32/ISO-HDLC, the checksum of zlib's `crc32` (and Python's `zlib.crc32`), which the
//! exporter writes: reflected polynomial 0xEDB88320, initial value and final xor 0xFFFFFFFF.
//! The 256-entry table is computed at compile time, so nothing runs before the first use.

const POLY: u32 = 0xEDB8_8320;

const TABLE: [u32; 256] = table();

const fn table() -> [u32; 256] {
    let mut t = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { POLY ^ (c >> 1) } else { c >> 1 };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
}

/// Continues `crc` over `bytes` (zlib's convention: start from 0, and
/// `update(update(0, a), b) == crc32(a ++ b)`), so a file can be checked in pieces.
pub fn update(crc: u32, bytes: &[u8]) -> u32 {
    let mut c = !crc;
    for &b in bytes {
        // A u8 index into a 256-entry table cannot be out of bounds.
        c = TABLE[usize::from(c as u8 ^ b)] ^ (c >> 8);
    }
    !c
}

/// The CRC-32 of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    update(0, bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_check_value_and_composes() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        assert_eq!(update(crc32(b"1234"), b"56789"), 0xCBF4_3926);
        // zlib.crc32(b"The quick brown fox jumps over the lazy dog")
        assert_eq!(
            crc32(b"The quick brown fox jumps over the lazy dog"),
            0x414F_A339
        );
    }
}
