//! Sizes the aarch64 image at build time. With `S3M_ECU_MODEL` (a weight file) and
//! `S3M_ECU_WIDTH` / `S3M_ECU_HEIGHT` (the camera resolution), writes `$OUT_DIR/linked.rs`:
//! the file's bytes linked in 16-byte aligned, the resolution, and the exact scratch length the
//! core's planner gives for that file at that resolution. The image's static scratch is that
//! long; at boot the image checks the linked file against it again.
//!
//! Without them (host builds and tests, which never compile the image) the generated file
//! is a `compile_error!` that names the variables, so the image cannot build unsized.

use std::env;
use std::fs;
use std::path::PathBuf;

fn main() {
    for var in [
        "S3M_ECU_MODEL",
        "S3M_ECU_WIDTH",
        "S3M_ECU_HEIGHT",
        "S3M_ECU_SCRATCH_LEN",
    ] {
        println!("cargo::rerun-if-env-changed={var}");
    }
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-env-changed=DEFMT_LOG");
    // defmt filters log levels at compile time by DEFMT_LOG (default: errors only); the image's
    // boot and frame lines are info and warn, so they are kept unless the builder says otherwise.
    let level = env::var("DEFMT_LOG").unwrap_or_else(|_| "info".into());
    println!("cargo::rustc-env=DEFMT_LOG={level}");
    println!("cargo::rerun-if-changed=link.x");
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let target = env::var("TARGET").unwrap_or_default();
    if target.starts_with("aarch64") && target.ends_with("-none") {
        let dir = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets it"));
        println!("cargo::rustc-link-search={}", dir.display());
        // link.x: memory map of QEMU virt; defmt.x (from the defmt crate): its symbol table.
        println!("cargo::rustc-link-arg-bin=s3m-ecu=-Tlink.x");
        println!("cargo::rustc-link-arg-bin=s3m-ecu=-Tdefmt.x");
    }
    fs::write(out.join("linked.rs"), linked()).expect("OUT_DIR is writable");
}

fn linked() -> String {
    let (Some(model), Some(w), Some(h)) = (
        env::var_os("S3M_ECU_MODEL"),
        env::var("S3M_ECU_WIDTH").ok(),
        env::var("S3M_ECU_HEIGHT").ok(),
    ) else {
        return "compile_error!(\"the image links a weight file: set S3M_ECU_MODEL, S3M_ECU_WIDTH and S3M_ECU_HEIGHT (firmware-sim/build.sh does)\");\n".into();
    };
    let model = PathBuf::from(model);
    let model = fs::canonicalize(&model)
        .unwrap_or_else(|e| panic!("S3M_ECU_MODEL {}: {e}", model.display()));
    println!("cargo::rerun-if-changed={}", model.display());
    let parse = |v: &str, name: &str| -> usize {
        v.parse()
            .unwrap_or_else(|_| panic!("{name}={v}: not a number of pixels"))
    };
    let (w, h) = (parse(&w, "S3M_ECU_WIDTH"), parse(&h, "S3M_ECU_HEIGHT"));
    let bytes = fs::read(&model).unwrap_or_else(|e| panic!("{}: {e}", model.display()));
    // S3M_ECU_SCRATCH_LEN overrides the planner's figure (a fault test: an image whose scratch
    // does not fit its weights must refuse to boot).
    let scratch = match env::var("S3M_ECU_SCRATCH_LEN") {
        Ok(v) => parse(&v, "S3M_ECU_SCRATCH_LEN"),
        Err(_) => {
            let mut table = s3m_core::TensorTable::new();
            let m = s3m_core::Model::new(&bytes, &mut table)
                .unwrap_or_else(|e| panic!("{}: {e}", model.display()));
            m.scratch_len(h, w)
                .unwrap_or_else(|e| panic!("{} at {w}x{h}: {e}", model.display()))
        }
    };
    format!(
        "/// The linked weight file ({len} B): {path}\n\
         pub static WEIGHTS: &Aligned<[u8; {len}]> = &Aligned(*include_bytes!({path:?}));\n\
         pub const WIDTH: usize = {w};\n\
         pub const HEIGHT: usize = {h};\n\
         /// The core's planner on the linked file at WIDTH x HEIGHT (f32 elements).\n\
         pub const SCRATCH_LEN: usize = {scratch};\n",
        len = bytes.len(),
        path = model.display().to_string(),
    )
}
