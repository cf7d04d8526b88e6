//! `s3m-train golden`: the integer reference's golden vectors of an int8 weight file
//! (docs/int8-scheme.md, "Golden vectors"): the input pair as PNGs and every tap and output
//! in one safetensors file, which the core's bit-exact tests compare against.

use crate::quant::reference::{RefOutput, Reference, TapKind};
use image::{ImageFormat, RgbImage};
use safetensors::Dtype;
use safetensors::tensor::TensorView;
use std::collections::HashMap;
use std::fs;
use std::io::Cursor;
use std::path::{Path, PathBuf};

/// The size of the synthetic pair written without --left/--right.
pub const SYNTHETIC: [u32; 2] = [64, 128];

#[derive(Debug, clap::Args)]
pub struct GoldenArgs {
    /// The int8 weight file (precision int8, integer_scheme s3m-int8/1).
    #[arg(long)]
    pub model: PathBuf,
    /// The folder to write left.png, right.png and golden.safetensors into (created).
    #[arg(long)]
    pub out: PathBuf,
    /// The left image (PNG or JPEG); without --left/--right a synthetic 64x128 pair.
    #[arg(long, requires = "right")]
    pub left: Option<PathBuf>,
    #[arg(long, requires = "left")]
    pub right: Option<PathBuf>,
}

#[derive(Debug, thiserror::Error)]
pub enum GoldenError {
    /// Writing a file (atomically, as the exporter does).
    #[error(transparent)]
    Write(#[from] crate::export::ExportError),
    #[error("{}: {action}: {source}", .path.display())]
    Io {
        path: PathBuf,
        action: &'static str,
        source: std::io::Error,
    },
    #[error("{}: {source}", .path.display())]
    Image {
        path: PathBuf,
        source: image::ImageError,
    },
    #[error("{}: {source}", .path.display())]
    Model {
        path: PathBuf,
        source: crate::quant::reference::RefError,
    },
    #[error("{} is {left:?} but {} is {right:?} (width, height): the pair must have one size", .left_path.display(), .right_path.display())]
    PairSize {
        left_path: PathBuf,
        right_path: PathBuf,
        left: (u32, u32),
        right: (u32, u32),
    },
    #[error("{}: cannot serialise: {source}", .path.display())]
    Serialise {
        path: PathBuf,
        source: safetensors::SafeTensorError,
    },
}

/// The golden file of one run: `<index, 5 digits>:<tap>` per tap ([c, h, w], I8/I16/I32),
/// `output:disparity` (I32 [H, W]) and `output:labels` (U8 [H, W]) where the task has them,
/// metadata `model` = `model_name`.
pub fn golden_bytes(
    out: &RefOutput,
    model_name: &str,
) -> Result<Vec<u8>, safetensors::SafeTensorError> {
    let mut tensors: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = Vec::new();
    for (i, tap) in out.taps.iter().enumerate() {
        let (dtype, bytes): (Dtype, Vec<u8>) = match tap.kind {
            TapKind::I8 => (Dtype::I8, tap.data.iter().map(|&v| v as i8 as u8).collect()),
            TapKind::I16 => (
                Dtype::I16,
                tap.data
                    .iter()
                    .flat_map(|&v| (v as i16).to_le_bytes())
                    .collect(),
            ),
            TapKind::I32 => (
                Dtype::I32,
                tap.data
                    .iter()
                    .flat_map(|&v| (v as i32).to_le_bytes())
                    .collect(),
            ),
        };
        tensors.push((
            format!("{i:05}:{}", tap.name),
            dtype,
            tap.shape.to_vec(),
            bytes,
        ));
    }
    let hw = vec![out.height, out.width];
    if let Some(d) = &out.disparity {
        let bytes = d.iter().flat_map(|v| v.to_le_bytes()).collect();
        tensors.push(("output:disparity".into(), Dtype::I32, hw.clone(), bytes));
    }
    if let Some(l) = &out.labels {
        tensors.push(("output:labels".into(), Dtype::U8, hw, l.clone()));
    }
    let views = tensors
        .iter()
        .map(|(name, dtype, shape, bytes)| {
            TensorView::new(*dtype, shape.clone(), bytes).map(|v| (name.clone(), v))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let metadata = HashMap::from([("model".to_string(), model_name.to_string())]);
    safetensors::serialize(views, Some(metadata))
}

fn png(path: &Path, image: &RgbImage) -> Result<Vec<u8>, GoldenError> {
    let mut bytes = Cursor::new(Vec::new());
    image
        .write_to(&mut bytes, ImageFormat::Png)
        .map_err(|source| GoldenError::Image {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(bytes.into_inner())
}

fn open(path: &Path) -> Result<RgbImage, GoldenError> {
    image::open(path)
        .map(|i| i.to_rgb8())
        .map_err(|source| GoldenError::Image {
            path: path.to_path_buf(),
            source,
        })
}

/// What [`run`] wrote.
#[derive(Debug, Clone)]
pub struct Written {
    pub dir: PathBuf,
    pub taps: usize,
    pub size: (u32, u32),
    pub warnings: Vec<String>,
    pub notes: Vec<String>,
}

/// Runs the reference on the pair (or the synthetic one) and writes the golden directory.
pub fn write(args: &GoldenArgs) -> Result<Written, GoldenError> {
    let model_bytes = fs::read(&args.model).map_err(|source| GoldenError::Io {
        path: args.model.clone(),
        action: "cannot read",
        source,
    })?;
    let reference = Reference::new(&model_bytes).map_err(|source| GoldenError::Model {
        path: args.model.clone(),
        source,
    })?;
    let (left, right) = match (&args.left, &args.right) {
        (Some(l), Some(r)) => {
            let (left, right) = (open(l)?, open(r)?);
            if left.dimensions() != right.dimensions() {
                return Err(GoldenError::PairSize {
                    left_path: l.clone(),
                    right_path: r.clone(),
                    left: left.dimensions(),
                    right: right.dimensions(),
                });
            }
            (left, right)
        }
        _ => s3m_synth::synthetic_pair(SYNTHETIC[1], SYNTHETIC[0], 6, 1),
    };
    let (w, h) = left.dimensions();
    let out = reference.run(left.as_raw(), right.as_raw(), h as usize, w as usize);
    fs::create_dir_all(&args.out).map_err(|source| GoldenError::Io {
        path: args.out.clone(),
        action: "cannot create the folder",
        source,
    })?;
    let model_name = args.model.file_name().map_or_else(
        || args.model.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let golden = args.out.join("golden.safetensors");
    let bytes = golden_bytes(&out, &model_name).map_err(|source| GoldenError::Serialise {
        path: golden.clone(),
        source,
    })?;
    for (name, image) in [("left.png", &left), ("right.png", &right)] {
        let path = args.out.join(name);
        crate::export::write_atomic(&path, &png(&path, image)?)?;
    }
    crate::export::write_atomic(&golden, &bytes)?;
    Ok(Written {
        dir: args.out.clone(),
        taps: out.taps.len(),
        size: (w, h),
        warnings: reference.warnings().to_vec(),
        notes: out.notes,
    })
}

/// The command: writes and reports.
pub fn run(args: &GoldenArgs) -> Result<(), Box<dyn std::error::Error>> {
    let w = write(args)?;
    for warning in &w.warnings {
        eprintln!("warning: {}: {warning}", args.model.display());
    }
    for note in &w.notes {
        eprintln!("note: {note}");
    }
    println!(
        "wrote {}: left.png, right.png ({}x{}), golden.safetensors ({} taps)",
        w.dir.display(),
        w.size.0,
        w.size.1,
        w.taps
    );
    Ok(())
}
