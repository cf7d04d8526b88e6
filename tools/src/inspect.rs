//! `s3m inspect`: what a weight file holds (docs/weights-format.md): its size, format version,
//! precision and verified checksum, the stored config, classes and input normalisation, the
//! tensors (per component or one by one) and the core's scratch size at an input size.
//!
//! The core validates the file ([`Model::new`]); the metadata values it hands out are still
//! JSON-escaped, so this module also reads the header on the host side ([`Header`], the
//! `safetensors` crate), which `s3m infer` reuses for the class colours.

use crate::CliError;
use clap::Args;
use s3m_core::{Model, TensorTable};
use s3m_data::weights::Header;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct InspectArgs {
    /// The weight file (`.safetensors`, as `s3m-train export` writes it).
    pub model: PathBuf,
    /// Input size WxH the scratch size is computed for.
    #[arg(long, value_parser = parse_size, default_value = "1248x384")]
    pub size: (usize, usize),
    /// List every tensor instead of one row per component.
    #[arg(long)]
    pub tensors: bool,
}

/// Parses `WxH` (e.g. `1248x384`) into (width, height).
pub fn parse_size(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("size {s:?} is not WxH with positive whole numbers (e.g. 1248x384)");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    match (w.trim().parse::<usize>(), h.trim().parse::<usize>()) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => Err(bad()),
    }
}

/// Reads a whole file; the error names it.
pub fn read_file(path: &Path) -> Result<Vec<u8>, CliError> {
    std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()).into())
}

/// Validates weight-file bytes with the core into `table`; the error names the file.
pub fn load_model<'a>(
    path: &Path,
    bytes: &'a [u8],
    table: &'a mut TensorTable,
) -> Result<Model<'a>, CliError> {
    Model::new(bytes, table).map_err(|e| format!("{}: {e}", path.display()).into())
}

const MIB: f64 = 1024.0 * 1024.0;

/// `1234567 bytes (1.18 MiB)`.
pub fn bytes_and_mib(n: usize) -> String {
    format!("{n} bytes ({:.2} MiB)", n as f64 / MIB)
}

/// The component of a tensor: its first two path segments.
fn component(name: &str) -> &str {
    match name.match_indices('.').nth(1) {
        Some((i, _)) => &name[..i],
        None => name,
    }
}

pub fn run(args: &InspectArgs) -> Result<(), CliError> {
    let path = &args.model;
    let bytes = read_file(path)?;
    let mut table = TensorTable::new();
    let model = load_model(path, &bytes, &mut table)?;
    let header = Header::read(path, &bytes)?;
    let name = |e: String| -> CliError { format!("{}: {e}", path.display()).into() };
    let file = model.file();
    let norm = file.normalisation();

    outln!("{}", path.display());
    outln!("  file           {}", bytes_and_mib(bytes.len()));
    outln!("  header         {} bytes", file.header_len());
    outln!(
        "  format         {} version {}",
        header.meta("format").map_err(name)?,
        header.meta("format_version").map_err(name)?
    );
    outln!("  precision      {}", file.precision().name());
    outln!("  checksum       crc32:{:08x} ok", file.checksum());
    outln!("  norm epsilon   {:e}", file.norm_epsilon());
    let layout = header
        .meta_json::<serde_json::Value>("input_normalisation")
        .map_err(name)?["layout"]
        .as_str()
        .unwrap_or("?")
        .to_string();
    let sign = if norm.offset < 0.0 { '−' } else { '+' };
    outln!(
        "  input          {layout}: f32(byte) · {} {sign} {} per channel",
        norm.scale,
        norm.offset.abs()
    );

    // The config as the core read it, in its field order, with the preset it started from.
    #[derive(serde::Serialize)]
    struct Shown<'c> {
        preset: String,
        #[serde(flatten)]
        net: &'c s3m_core::config::Config,
    }
    let shown = Shown {
        preset: header.preset().map_err(name)?,
        net: model.config(),
    };
    let config = serde_json::to_string_pretty(&shown).map_err(|e| name(e.to_string()))?;
    outln!("config:");
    for line in config.lines() {
        outln!("  {line}");
    }

    let classes = header.classes().map_err(name)?;
    outln!("classes ({}):", classes.len());
    for (i, (class, [r, g, b])) in classes.iter().enumerate() {
        outln!("  {i:>3}  {class:<20} #{r:02x}{g:02x}{b:02x}  ({r}, {g}, {b})");
    }

    let tensors: Vec<_> = file.tensors().collect();
    let total: usize = tensors.iter().map(|t| t.data.len()).sum();
    outln!("tensors: {}, {}", tensors.len(), bytes_and_mib(total));
    if args.tensors {
        let width = tensors.iter().map(|t| t.name.len()).max().unwrap_or(4);
        outln!(
            "  {:<width$}  dtype  {:<18} {:>12}",
            "name",
            "shape",
            "bytes"
        );
        for t in &tensors {
            outln!(
                "  {:<width$}  {:<5}  {:<18} {:>12}",
                t.name,
                t.dtype.name(),
                t.shape.to_string(),
                t.data.len()
            );
        }
    } else {
        let mut rows: Vec<(&str, usize, usize)> = Vec::new();
        for t in &tensors {
            let c = component(t.name);
            match rows.iter_mut().find(|r| r.0 == c) {
                Some(r) => {
                    r.1 += 1;
                    r.2 += t.data.len();
                }
                None => rows.push((c, 1, t.data.len())),
            }
        }
        let width = rows.iter().map(|r| r.0.len()).max().unwrap_or(9).max(9);
        outln!(
            "  {:<width$}  {:>7}  {:>12}",
            "component",
            "tensors",
            "bytes"
        );
        for (c, n, b) in rows {
            outln!("  {c:<width$}  {n:>7}  {b:>12}");
        }
    }
    let (w, h) = args.size;
    let scratch = model
        .scratch_bytes(h, w)
        .map_err(|e| name(format!("at {w}x{h}: {e}")))?;
    outln!("scratch at {w}x{h}: {}", bytes_and_mib(scratch));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_components() {
        assert_eq!(parse_size("1248x384"), Ok((1248, 384)));
        assert_eq!(parse_size("70X37"), Ok((70, 37)));
        assert!(parse_size("0x5").is_err() && parse_size("12").is_err());
        assert_eq!(
            component("stereo.encoder.stem.conv.weight"),
            "stereo.encoder"
        );
        assert_eq!(component("decoder.head"), "decoder.head");
        assert_eq!(component("bias"), "bias");
    }
}
