//! Helpers shared by the cross-crate tests in `tests/tests/`.

pub mod parity;

use std::path::PathBuf;

/// The shared real-data folder (`../shared/data` next to the repository), or `None` with a
/// visible note on stderr when it is absent (a user's fresh clone).
pub fn shared_data() -> Option<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
    if root.join("README.md").is_file() {
        Some(root)
    } else {
        eprintln!(
            "SKIPPED: {} is absent; real-data checks need the shared samples",
            root.display()
        );
        None
    }
}

/// Recomputes the checksum of an edited weight file (CRC-32 over the file without its 8
/// digits, docs/weights-format.md), so a test can make one specific defect at a time.
pub fn reseal(file: &mut [u8]) {
    let key = b"\"checksum\":\"crc32:";
    let at = file
        .windows(key.len())
        .position(|w| w == key)
        .expect("weight files have a checksum")
        + key.len();
    let crc = s3m_core::file::crc32::update(
        s3m_core::file::crc32::update(0, &file[..at]),
        &file[at + 8..],
    );
    file[at..at + 8].copy_from_slice(format!("{crc:08x}").as_bytes());
}
