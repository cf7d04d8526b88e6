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
