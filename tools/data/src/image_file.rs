//! Readers of single image files (PNG, JPEG), shared by every dataset and by `s3m score`.
//!
//! A file is read into memory first, so `Io` means "could not read the file" and `Decode`
//! means "the bytes are not a valid image"; the format is guessed from the content, not the name.

use super::{DataError, Disparity};
use image::{ColorType, DynamicImage, ImageReader, RgbImage};
use std::io::Cursor;
use std::path::Path;

/// Reads an 8-bit image as RGB. Gray is replicated and alpha dropped, because the networks only
/// see colour and some writers add an opaque alpha channel. 16-bit and float images are refused:
/// there is no agreed scaling to 8 bits, and such a file is usually a ground-truth map passed
/// where an image belongs.
pub fn read_rgb(path: &Path) -> Result<RgbImage, DataError> {
    decode_rgb(path, &read_file(path)?)
}

/// [`read_rgb`] of bytes already read from `path` (which only names them in errors).
pub(crate) fn decode_rgb(path: &Path, bytes: &[u8]) -> Result<RgbImage, DataError> {
    match decode(path, bytes)? {
        DynamicImage::ImageRgb8(img) => Ok(img),
        img @ (DynamicImage::ImageLuma8(_)
        | DynamicImage::ImageLumaA8(_)
        | DynamicImage::ImageRgba8(_)) => Ok(img.to_rgb8()),
        img => Err(bit_depth(path, "8-bit RGB, RGBA or gray image", &img)),
    }
}

/// Reads a 16-bit single-channel PNG: (width, height, row-major values).
pub fn read_png_u16(path: &Path) -> Result<(u32, u32, Vec<u16>), DataError> {
    decode_png_u16(path, &read_file(path)?)
}

pub(crate) fn decode_png_u16(path: &Path, bytes: &[u8]) -> Result<(u32, u32, Vec<u16>), DataError> {
    match decode(path, bytes)? {
        DynamicImage::ImageLuma16(img) => Ok((img.width(), img.height(), img.into_raw())),
        img => Err(bit_depth(path, "16-bit grayscale PNG", &img)),
    }
}

/// Reads an 8-bit single-channel PNG (label ids): (width, height, row-major values).
pub fn read_png_u8_gray(path: &Path) -> Result<(u32, u32, Vec<u8>), DataError> {
    decode_png_u8_gray(path, &read_file(path)?)
}

/// [`read_png_u8_gray`] of bytes already read from `path` (which only names them in errors).
pub fn decode_png_u8_gray(path: &Path, bytes: &[u8]) -> Result<(u32, u32, Vec<u8>), DataError> {
    match decode(path, bytes)? {
        DynamicImage::ImageLuma8(img) => Ok((img.width(), img.height(), img.into_raw())),
        img => Err(bit_depth(path, "8-bit grayscale PNG", &img)),
    }
}

/// Reads a KITTI disparity PNG: uint16 holding disparity·256, 0 = no ground truth.
pub fn read_kitti_disparity(path: &Path) -> Result<Disparity, DataError> {
    decode_kitti_disparity(path, &read_file(path)?)
}

/// [`read_kitti_disparity`] of bytes already read from `path` (which only names them in errors).
pub fn decode_kitti_disparity(path: &Path, bytes: &[u8]) -> Result<Disparity, DataError> {
    let (w, h, raw) = decode_png_u16(path, bytes)?;
    Ok(Disparity::from_pixels(
        w,
        h,
        raw.into_iter().map(|v| (v != 0).then(|| v as f32 / 256.0)),
    ))
}

/// An image's width and height from its header, without decoding the pixels.
pub fn image_size(path: &Path) -> Result<(u32, u32), DataError> {
    ImageReader::open(path)
        .map_err(|e| DataError::io(path, e))?
        .with_guessed_format()
        .map_err(|e| DataError::io(path, e))?
        .into_dimensions()
        .map_err(|e| DataError::Decode {
            path: path.into(),
            message: e.to_string(),
        })
}

pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, DataError> {
    std::fs::read(path).map_err(|e| DataError::io(path, e))
}

fn decode(path: &Path, bytes: &[u8]) -> Result<DynamicImage, DataError> {
    let decode_error = |e: image::ImageError| DataError::Decode {
        path: path.into(),
        message: e.to_string(),
    };
    ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| decode_error(e.into()))?
        .decode()
        .map_err(decode_error)
}

fn bit_depth(path: &Path, expected: &'static str, found: &DynamicImage) -> DataError {
    DataError::BitDepth {
        path: path.into(),
        expected,
        found: describe(found.color()),
    }
}

/// "8-bit RGB", "16-bit gray", "32-bit float RGBA", ...
fn describe(color: ColorType) -> String {
    let channels = color.channel_count();
    let bits = 8 * color.bytes_per_pixel() / channels;
    let float = if matches!(color, ColorType::Rgb32F | ColorType::Rgba32F) {
        " float"
    } else {
        ""
    };
    let kind = match channels {
        1 => "gray",
        2 => "gray+alpha",
        3 => "RGB",
        _ => "RGBA",
    };
    format!("{bits}-bit{float} {kind}")
}

#[cfg(test)]
mod tests {
    use super::describe;
    use image::ColorType;

    #[test]
    fn pixel_types_are_described_as_people_name_them() {
        assert_eq!(describe(ColorType::L8), "8-bit gray");
        assert_eq!(describe(ColorType::La16), "16-bit gray+alpha");
        assert_eq!(describe(ColorType::Rgb8), "8-bit RGB");
        assert_eq!(describe(ColorType::Rgba16), "16-bit RGBA");
        assert_eq!(describe(ColorType::Rgb32F), "32-bit float RGB");
    }
}
