//! Pictures of a rendered frame for people to look at (not part of any dataset layout).

use super::frame::Frame;
use super::write::save;
use crate::Error as CliError;
use image::{GenericImage, RgbImage};
use s3m_core::classes::VKITTI2;
use s3m_data::output::png_bytes;
use s3m_data::pictures::{disparity_picture, label_picture};
use std::path::Path;

/// Disparity drawn at full colour from this many pixels on (about 3 m away at the default rig).
const MAX_DISPARITY: f32 = 128.0;

/// One PNG at `path`: the left image, its colour-mapped disparity and its vKITTI2 classes,
/// stacked top to bottom.
pub fn write_preview(path: &Path, frame: &Frame) -> Result<(), CliError> {
    let (w, h) = (frame.width, frame.height);
    let disparity = disparity_picture(w, h, &frame.disparity, None, MAX_DISPARITY);
    let labels = label_picture(w, h, &frame.vkitti2_labels(0), &VKITTI2);
    let mut sheet = RgbImage::new(w, 3 * h);
    for (i, panel) in [&frame.left, &disparity, &labels].into_iter().enumerate() {
        sheet.copy_from(panel, 0, i as u32 * h)?;
    }
    save(path, png_bytes(&sheet)?)
}
