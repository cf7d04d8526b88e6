//! CRC-32/ISO-HDLC, the checksum of zlib's `crc32` (and Python's `zlib.crc32`), which the
//! exporter writes: reflected polynomial 0xEDB88320, initial value and final xor 0xFFFFFFFF.
//! The 256-entry table is computed at compile time, so nothing runs before the first use.

const POLY: u32 = 0xEDB8_8320;

/// Slicing-by-8 tables: `TABLES[0]` is the classic byte table, `TABLES[k]` advances a byte
/// through k more zero bytes, so eight bytes are folded in per step (every bit flip of a
/// model file is checked in the tests, so speed matters there as much as at boot).
const TABLES: [[u32; 256]; 8] = tables();

const fn tables() -> [[u32; 256]; 8] {
    let mut t = [[0u32; 256]; 8];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { POLY ^ (c >> 1) } else { c >> 1 };
            k += 1;
        }
        t[0][i] = c;
        i += 1;
    }
    let mut k = 1;
    while k < 8 {
        let mut i = 0;
        while i < 256 {
            let prev = t[k - 1][i];
            t[k][i] = (prev >> 8) ^ t[0][(prev & 0xff) as usize];
            i += 1;
        }
        k += 1;
    }
    t
}

/// Entry `b` of table `k` (a u8 index into a 256-entry table cannot be out of bounds).
fn t(k: usize, b: u32) -> u32 {
    TABLES[k][(b & 0xff) as usize]
}

/// Continues `crc` over `bytes` (zlib's convention: start from 0, and
/// `update(update(0, a), b) == crc32(a ++ b)`), so a file can be checked in pieces.
pub fn update(crc: u32, bytes: &[u8]) -> u32 {
    let mut c = !crc;
    let mut chunks = bytes.chunks_exact(8);
    for ch in &mut chunks {
        let [a0, a1, a2, a3, b0, b1, b2, b3] = <[u8; 8]>::try_from(ch).unwrap_or([0; 8]);
        let lo = c ^ u32::from_le_bytes([a0, a1, a2, a3]);
        let hi = u32::from_le_bytes([b0, b1, b2, b3]);
        c = t(7, lo)
            ^ t(6, lo >> 8)
            ^ t(5, lo >> 16)
            ^ t(4, lo >> 24)
            ^ t(3, hi)
            ^ t(2, hi >> 8)
            ^ t(1, hi >> 16)
            ^ t(0, hi >> 24);
    }
    for &b in chunks.remainder() {
        c = t(0, c ^ u32::from(b)) ^ (c >> 8);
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
