//! Helpers shared by the cross-crate tests in `tests/tests/`.

pub mod int8;
pub mod parity;

use std::path::PathBuf;
use std::process::Command;
use std::sync::OnceLock;

/// The repository's root (models/, samples/, docs/ are read from it).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The `s3m` command line, built by cargo once per test binary into the target folder this
/// test runs from (cargo gives a test binary the paths of its own package's binaries only).
pub fn s3m_bin() -> &'static PathBuf {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        // target/<profile>/deps/<this test>
        let exe = std::env::current_exe().expect("the test binary's path");
        let profile_dir = exe
            .parent()
            .and_then(|deps| deps.parent())
            .expect("a test binary lies in target/<profile>/deps");
        let target = profile_dir.parent().expect("target/<profile>");
        let profile = match profile_dir.file_name().and_then(|n| n.to_str()) {
            Some("debug") => "dev",
            Some(other) => other,
            None => "dev",
        };
        let status = Command::new(env!("CARGO"))
            .current_dir(repo_root())
            .env("CARGO_TARGET_DIR", target)
            .args(["build", "--locked", "-q", "-p", "s3m", "--bin", "s3m"])
            .args(["--profile", profile])
            .status()
            .expect("cargo runs");
        assert!(status.success(), "building the s3m binary failed");
        profile_dir.join("s3m")
    })
}

/// The shared real-data folder (`../shared/data` next to the repository), or `None` with a
/// visible note on stderr when it is absent (a user's fresh clone).
pub fn shared_data() -> Option<PathBuf> {
    let root = repo_root().join("../shared/data");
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

/// The knobs the presets leave at one value, each varied on `base`: instance-norm matching
/// features (`paper`), concatenation fusion, bottleneck E^D blocks, the `alt` correlation,
/// fewer GRU levels, slow-fast at 1/8, an E^D with deeper stages.
pub fn knob_variants(
    base: s3m_trainer::config::ModelConfig,
) -> Vec<(&'static str, s3m_trainer::config::ModelConfig)> {
    use s3m_trainer::config::{BlockKind, CorrImpl, Fusion, Norm};
    let mut variants = Vec::new();
    let mut v = base.clone();
    v.encoder.matching_norm = Norm::Instance;
    v.encoder.norm = Norm::Instance;
    variants.push(("instance norm", v));
    let mut v = base.clone();
    v.ffa.fusion = Fusion::Concat;
    variants.push(("concat fusion", v));
    let mut v = base.clone();
    v.ffa.disparity_encoder.block = BlockKind::Bottleneck;
    v.ffa.disparity_encoder.blocks = [1, 2, 1, 1];
    variants.push(("bottleneck E^D", v));
    let mut v = base.clone();
    v.corr.implementation = CorrImpl::Alt;
    v.corr.levels = 3;
    variants.push(("alt correlation", v));
    let mut v = base.clone();
    v.update.gru_levels = 1;
    v.ffa.taps = [1, 2, 3];
    variants.push(("one GRU level", v));
    let mut v = base;
    v.encoder.n_downsample = 3;
    v.update.gru_levels = 2;
    v.update.slow_fast = true;
    v.ffa.taps = [1, 2, 3];
    variants.push(("1/8 slow-fast", v));
    variants
}
