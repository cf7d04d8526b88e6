//! Files for the tests: the shared real samples, and small images, PFMs and text files.

use s3m_data::DataError;
use std::path::{Path, PathBuf};

/// `shared/data` next to the checkout, or `None` after printing why the test is skipped (a
/// user's fresh clone has no real samples). Under `CI=true` the samples are required: a CI
/// run without them fails instead of passing on tests that checked nothing.
pub fn shared_data(test: &str) -> Option<PathBuf> {
    // The workspace root (the folder with Cargo.lock) is a different number of levels up from
    // each crate that includes this file.
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let root = crate_dir
        .ancestors()
        .find(|d| d.join("Cargo.lock").is_file())
        .unwrap_or(crate_dir);
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    samples_at(test, root.join("../shared/data"), ci)
}

/// `dir` if it is there; else a panic under CI (`ci`), or `None` after saying so.
pub fn samples_at(test: &str, dir: PathBuf, ci: bool) -> Option<PathBuf> {
    if dir.is_dir() {
        Some(dir)
    } else if ci {
        panic!(
            "{test}: CI=true needs the real samples at {}",
            dir.display()
        );
    } else {
        // Straight to stderr: eprintln! would be captured and hidden by the test harness.
        let line = format!("SKIPPED: {test}: no real samples at {}\n", dir.display());
        std::io::Write::write_all(&mut std::io::stderr(), line.as_bytes()).unwrap();
        None
    }
}

fn parent_dirs(path: &Path) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
}

/// A w×h RGB image (PNG or JPEG by extension) whose pixels differ.
pub fn rgb(path: &Path, w: u32, h: u32) {
    parent_dirs(path);
    image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb([(x * 40) as u8, (y * 60) as u8, 128])
    })
    .save(path)
    .unwrap();
}

/// An RGB PNG with the given pixels, row-major.
pub fn rgb_pixels(path: &Path, w: u32, h: u32, pixels: &[[u8; 3]]) {
    parent_dirs(path);
    image::RgbImage::from_raw(w, h, pixels.concat())
        .unwrap()
        .save(path)
        .unwrap();
}

/// A 16-bit gray PNG.
pub fn png_u16(path: &Path, w: u32, h: u32, values: &[u16]) {
    parent_dirs(path);
    image::ImageBuffer::<image::Luma<u16>, _>::from_raw(w, h, values.to_vec())
        .unwrap()
        .save(path)
        .unwrap();
}

/// An 8-bit gray PNG.
pub fn png_gray(path: &Path, w: u32, h: u32, values: &[u8]) {
    parent_dirs(path);
    image::GrayImage::from_raw(w, h, values.to_vec())
        .unwrap()
        .save(path)
        .unwrap();
}

/// A single-channel little-endian PFM of `values` given top row first (stored bottom row first).
pub fn pfm(path: &Path, w: usize, h: usize, values: &[f32]) {
    let rows: Vec<f32> = values.chunks(w).rev().flatten().copied().collect();
    assert_eq!(rows.len(), w * h);
    raw_file(
        path,
        &pfm_bytes(&format!("Pf\n{w} {h}\n-1.0\n"), &rows, true),
    );
}

/// `header` followed by `floats` in the given byte order.
pub fn pfm_bytes(header: &str, floats: &[f32], little_endian: bool) -> Vec<u8> {
    let mut out = header.as_bytes().to_vec();
    for f in floats {
        out.extend(if little_endian {
            f.to_le_bytes()
        } else {
            f.to_be_bytes()
        });
    }
    out
}

pub fn raw_file(path: &Path, bytes: &[u8]) {
    parent_dirs(path);
    std::fs::write(path, bytes).unwrap();
}

/// Asserts that the error's message names `path`, and returns the message.
pub fn names(err: &DataError, path: &Path) -> String {
    let message = err.to_string();
    assert!(
        message.contains(&path.display().to_string()),
        "{message:?} does not name {}",
        path.display()
    );
    message
}
