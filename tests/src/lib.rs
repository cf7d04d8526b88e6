//! Helpers shared by the cross-crate tests in `tests/tests/`.

pub mod int8;
pub mod parity;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;
use std::sync::Mutex;

/// The repository's root (models/, samples/, docs/ are read from it).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Set by scripts/test.sh for its `cargo test` of the whole workspace, which has built every
/// binary of the run into the target folder before any test starts. A `cargo build -p` of one
/// package resolves its dependencies' features without the workspace's dev-dependencies, so in
/// a clean clone it compiled the binary a second time (84 s of CI for tests/tests/infer_cli.rs).
pub const BINARIES_BUILT: &str = "S3M_BINARIES_BUILT";

/// Binary `bin` of workspace package `package`, built by cargo once per test binary into the
/// target folder this test runs from (cargo hands a test the paths of its own package's
/// binaries only), unless [`BINARIES_BUILT`] says the run's build already made it. Only for
/// packages whose build resolves the features of the test build (`s3m`): the trainer's would
/// rebuild Burn, so its binary is tested in its own package.
pub fn binary(package: &str, bin: &str) -> PathBuf {
    static BUILT: Mutex<BTreeMap<String, PathBuf>> = Mutex::new(BTreeMap::new());
    let mut built = BUILT.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(path) = built.get(bin) {
        return path.clone();
    }
    // target/<profile>/deps/<this test>
    let exe = std::env::current_exe().expect("the test binary's path");
    let profile_dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("a test binary lies in target/<profile>/deps");
    let target = profile_dir.parent().expect("target/<profile>");
    let profile = match profile_dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") | None => "dev",
        Some(other) => other,
    };
    if std::env::var_os(BINARIES_BUILT).is_none() {
        let status = Command::new(env!("CARGO"))
            .current_dir(repo_root())
            .env("CARGO_TARGET_DIR", target)
            .args(["build", "--locked", "-q", "-p", package, "--bin", bin])
            .args(["--profile", profile])
            .status()
            .expect("cargo runs");
        assert!(status.success(), "building {bin} of {package} failed");
    }
    let path = profile_dir.join(bin);
    assert!(
        path.is_file(),
        "{} is missing after the build (or {BINARIES_BUILT} set where the run built no {bin})",
        path.display()
    );
    built.insert(bin.to_string(), path.clone());
    path
}

/// Runs binary `bin` of `package` with `args`: (success, stdout, stderr).
pub fn run(package: &str, bin: &str, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(binary(package, bin))
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("run {bin}: {e}"));
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

// The one lookup of the shared real samples (and its CI=true rule), from the readers' fixtures.
#[allow(dead_code)]
#[path = "../../tools/data/tests/readers/fixtures.rs"]
mod fixtures;
pub use fixtures::shared_data;

/// Recomputes the checksum of an edited weight file (CRC-32 over the file without its 8
/// digits, docs/weights-format.md), so a test can make one specific defect at a time.
pub fn reseal(file: &mut [u8]) {
    s3m_core::file::crc32::seal(file).expect("weight files have a checksum");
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
