//! vKITTI2 depth → disparity: d = f·B / Z, with Z in centimetres, so d = (f·B·100) / depth_cm.
//!
//! f is K[0,0] of camera 0 in `intrinsic.txt`, B = |t1(camera 1) − t1(camera 0)| from the
//! world-to-camera matrices of `extrinsic.txt`, both from the first frame listed (the rig is
//! fixed). Where a file is absent the dataset's published values are used. The product is taken
//! in f32 as (f·B)·100, so the defaults give 38623.027 (38623.03 rounded).

use super::super::image_file::{decode_png_u16, read_file};
use super::super::paths::child_ci;
use super::super::text::{data_lines, field, read_text};
use super::super::{DataError, Disparity};
use std::path::Path;

/// Focal length of vKITTI2's cameras in pixels.
pub const DEFAULT_FOCAL_PX: f32 = 725.0087;
/// Stereo baseline of vKITTI2 in metres.
pub const DEFAULT_BASELINE_M: f32 = 0.532725;
/// The depth value of the far cap (sky): no usable depth.
const FAR_CM: u16 = u16::MAX;

/// f·B·100 of a variation folder (see the module docs).
pub(crate) fn focal_baseline_cm(variation: &Path) -> Result<f32, DataError> {
    let f = match child_ci(variation, "intrinsic.txt") {
        Some(p) => focal(&p)?,
        None => DEFAULT_FOCAL_PX,
    };
    let b = match child_ci(variation, "extrinsic.txt") {
        Some(p) => baseline(&p)?,
        None => DEFAULT_BASELINE_M,
    };
    Ok(f * b * 100.0)
}

/// Reads a depth PNG (uint16 cm) as disparity; 0 and the far cap are no ground truth.
pub(crate) fn read_depth_disparity(
    path: &Path,
    focal_baseline_cm: f32,
) -> Result<Disparity, DataError> {
    decode_depth_disparity(path, &read_file(path)?, focal_baseline_cm)
}

/// [`Vkitti2`](super::Vkitti2)'s depth PNG of bytes already read from `path` (which only names
/// them in errors) as disparity, with `focal_baseline_cm` = f·B·100.
pub fn decode_depth_disparity(
    path: &Path,
    bytes: &[u8],
    focal_baseline_cm: f32,
) -> Result<Disparity, DataError> {
    let (w, h, cm) = decode_png_u16(path, bytes)?;
    let disparity = |cm: u16| (cm != 0 && cm != FAR_CM).then(|| focal_baseline_cm / cm as f32);
    Ok(Disparity::from_pixels(w, h, cm.into_iter().map(disparity)))
}

/// K[0,0] of camera 0 (header `frame cameraID K[0,0] K[1,1] K[0,2] K[1,2]`).
fn focal(path: &Path) -> Result<f32, DataError> {
    let rows = camera_rows(path)?;
    let cam0 = rows
        .iter()
        .find(|r| r.camera == 0)
        .ok_or_else(|| no_row(path, "camera 0"))?;
    positive(path, cam0.line, cam0.values.first().copied(), "K[0,0]")
}

/// |t1(camera 1) − t1(camera 0)| of the first frame (header `frame cameraID r1,1 r1,2 r1,3 t1 …`).
fn baseline(path: &Path) -> Result<f32, DataError> {
    let rows = camera_rows(path)?;
    let cam0 = rows
        .iter()
        .find(|r| r.camera == 0)
        .ok_or_else(|| no_row(path, "camera 0"))?;
    let cam1 = rows
        .iter()
        .find(|r| r.camera == 1 && r.frame == cam0.frame)
        .ok_or_else(|| no_row(path, &format!("camera 1 in frame {}", cam0.frame)))?;
    let t1 = |r: &Row| r.values.get(3).copied();
    positive(
        path,
        cam1.line,
        t1(cam1).zip(t1(cam0)).map(|(a, b)| (a - b).abs()),
        "baseline |t1(1) - t1(0)|",
    )
}

/// A row of a per-frame, per-camera table: the numbers after `frame cameraID`.
struct Row {
    line: usize,
    frame: u32,
    camera: u32,
    values: Vec<f32>,
}

/// The rows after the header line.
fn camera_rows(path: &Path) -> Result<Vec<Row>, DataError> {
    let text = read_text(path)?;
    let mut rows = Vec::new();
    for (line, fields) in data_lines(&text).skip(1) {
        rows.push(Row {
            line,
            frame: field(path, line, &fields, 0, "frame")?,
            camera: field(path, line, &fields, 1, "cameraID")?,
            values: (2..fields.len())
                .map(|i| field(path, line, &fields, i, "value"))
                .collect::<Result<_, _>>()?,
        });
    }
    Ok(rows)
}

fn no_row(path: &Path, what: &str) -> DataError {
    DataError::format(path, format!("no row for {what}"))
}

fn positive(path: &Path, line: usize, v: Option<f32>, what: &str) -> Result<f32, DataError> {
    match v {
        Some(v) if v.is_finite() && v > 0.0 => Ok(v),
        Some(v) => Err(DataError::format(
            path,
            format!("line {line}: {what} is {v}, expected a positive number"),
        )),
        None => Err(DataError::format(
            path,
            format!("line {line}: too few values for {what}"),
        )),
    }
}
