//! The int8 network (docs/int8-scheme.md): calibration and export on the host, and the
//! trainer's independent integer reference that the core must match bit for bit.
//!
//! - [`plan`]: what the int8 network quantises, walked from the config.
//! - [`calibrate`]: activation ranges from the core's f32 network on calibration frames.
//! - [`export`]: the int8 weight file (folding, scales, multipliers, tables).
//! - [`reference`]: the integer network in Burn tensor ops.

pub mod calibrate;
pub mod export;
pub mod plan;
pub mod reference;

use crate::export::Exported;
use calibrate::Ranges;
use export::{Options, QuantError};
use s3m_data::{DataError, StereoDataset};

#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    #[error("the float model: {0}")]
    Model(Box<s3m_core::Error>),
    #[error(transparent)]
    Data(#[from] DataError),
    #[error("calibration frame {id}: {source}")]
    Frame {
        id: String,
        source: Box<s3m_core::Error>,
    },
    #[error("the calibration set {0} has no frames")]
    Empty(String),
    #[error(transparent)]
    Quant(#[from] QuantError),
}

/// The `frames` calibration frames of `set`, evenly spread over it (all if it has fewer).
pub fn calibration_frames(set: &dyn StereoDataset, frames: usize) -> Vec<usize> {
    let n = set.len();
    let take = frames.clamp(1, n.max(1)).min(n);
    (0..take).map(|j| j * n / take).collect()
}

/// Calibrates the float file on `frames` frames of `set` (calling `progress` after each) and
/// writes its int8 file.
pub fn int8_from_float(
    float_file: &[u8],
    set: &dyn StereoDataset,
    frames: usize,
    opts: &Options,
    mut progress: impl FnMut(usize, usize),
) -> Result<Exported, CalibrationError> {
    let mut table = s3m_core::TensorTable::new();
    let model = s3m_core::Model::new(float_file, &mut table)
        .map_err(|e| CalibrationError::Model(Box::new(e)))?;
    let picked = calibration_frames(set, frames);
    if picked.is_empty() {
        return Err(CalibrationError::Empty(set.root().display().to_string()));
    }
    let mut ranges = Ranges::default();
    let mut scratch = Vec::new();
    for (done, &i) in picked.iter().enumerate() {
        let s = set.sample(i)?;
        let (w, h) = s.left.dimensions();
        ranges
            .run(
                &model,
                &mut scratch,
                (s.left.as_raw(), s.right.as_raw()),
                (h as usize, w as usize),
            )
            .map_err(|source| CalibrationError::Frame {
                id: s.id.clone(),
                source: Box::new(source),
            })?;
        progress(done + 1, picked.len());
    }
    Ok(export::quantise(float_file, &ranges, opts)?)
}
