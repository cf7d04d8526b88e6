//! Portable float maps (`.pfm`): FlyingThings3D and Middlebury disparity.
//!
//! Header: `PF` (3 channels) or `Pf` (1), width, height, scale, as whitespace-separated ASCII
//! tokens, then exactly one whitespace byte and the float32 data. A negative scale means
//! little-endian, positive big-endian; rows are stored bottom to top.

use super::image_file::read_file;
use super::{DataError, Disparity};
use std::path::Path;

/// Reads channel 0 of a PFM, rows top to bottom: (width, height, values).
pub fn read_pfm(path: &Path) -> Result<(u32, u32, Vec<f32>), DataError> {
    decode_pfm(path, &read_file(path)?)
}

fn decode_pfm(path: &Path, bytes: &[u8]) -> Result<(u32, u32, Vec<f32>), DataError> {
    let header = |message: String| DataError::format(path, format!("bad PFM header: {message}"));
    let mut pos = 0;
    let mut tokens = [""; 4];
    for (i, what) in ["magic", "width", "height", "scale"]
        .into_iter()
        .enumerate()
    {
        tokens[i] = next_token(bytes, &mut pos)
            .ok_or_else(|| header(format!("missing or non-ASCII {what}")))?;
    }
    let [magic, width, height, scale] = tokens;
    let channels = match magic {
        "PF" => 3,
        "Pf" => 1,
        _ => {
            return Err(header(format!(
                "magic {magic:?}, expected \"PF\" or \"Pf\""
            )));
        }
    };
    let dim = |s: &str, what: &str| match s.parse::<u32>() {
        Ok(v) if v > 0 => Ok(v),
        _ => Err(header(format!("{what} {s:?} is not a positive integer"))),
    };
    let (w, h) = (dim(width, "width")?, dim(height, "height")?);
    let little_endian = match scale.parse::<f32>() {
        Ok(s) if s.is_finite() && s != 0.0 => s < 0.0,
        _ => return Err(header(format!("scale {scale:?} is not a non-zero number"))),
    };
    // `pos` is at the whitespace byte that ended the scale; the data follows it.
    let data = bytes.get(pos + 1..).unwrap_or_default();
    let expected = (w as usize)
        .checked_mul(h as usize)
        .and_then(|n| n.checked_mul(channels * 4));
    if expected != Some(data.len()) {
        let expected = expected.map_or("more than addressable".to_string(), |n| n.to_string());
        return Err(DataError::format(
            path,
            format!(
                "PFM data of {w}x{h}x{channels} float32 needs {expected} bytes, found {}",
                data.len()
            ),
        ));
    }
    let value = |k: usize| {
        let b = [
            data[4 * k],
            data[4 * k + 1],
            data[4 * k + 2],
            data[4 * k + 3],
        ];
        if little_endian {
            f32::from_le_bytes(b)
        } else {
            f32::from_be_bytes(b)
        }
    };
    let (w_us, h_us) = (w as usize, h as usize);
    let values = (0..h_us)
        .rev()
        .flat_map(|row| (0..w_us).map(move |x| (row * w_us + x) * channels))
        .map(value)
        .collect();
    Ok((w, h, values))
}

/// Reads a PFM disparity map; infinite, NaN and non-positive values (Middlebury marks unknown
/// pixels with inf) are no ground truth.
pub fn read_pfm_disparity(path: &Path) -> Result<Disparity, DataError> {
    decode_pfm_disparity(path, &read_file(path)?)
}

/// [`read_pfm_disparity`] of bytes already read from `path` (which only names them in errors).
pub fn decode_pfm_disparity(path: &Path, bytes: &[u8]) -> Result<Disparity, DataError> {
    let (w, h, values) = decode_pfm(path, bytes)?;
    Ok(Disparity::from_pixels(
        w,
        h,
        values
            .into_iter()
            .map(|d| (d.is_finite() && d > 0.0).then_some(d)),
    ))
}

/// The next whitespace-separated ASCII token from `pos`, leaving `pos` just after it.
fn next_token<'a>(bytes: &'a [u8], pos: &mut usize) -> Option<&'a str> {
    while bytes.get(*pos).is_some_and(u8::is_ascii_whitespace) {
        *pos += 1;
    }
    let start = *pos;
    while bytes.get(*pos).is_some_and(|b| !b.is_ascii_whitespace()) {
        *pos += 1;
    }
    std::str::from_utf8(&bytes[start..*pos])
        .ok()
        .filter(|t| !t.is_empty())
}

/// A one-channel PFM of `values` (rows top to bottom, `width × height`), little-endian, as
/// FlyingThings3D's are written: the inverse of [`read_pfm`].
pub fn pfm_bytes(width: u32, height: u32, values: &[f32]) -> Vec<u8> {
    let mut bytes = format!("Pf\n{width} {height}\n-1.0\n").into_bytes();
    let w = width as usize;
    for row in values.chunks(w.max(1)).rev() {
        bytes.extend(row.iter().flat_map(|v| v.to_le_bytes()));
    }
    bytes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_maps_read_back_row_for_row() {
        let values: Vec<f32> = (0..12).map(|i| i as f32 * 1.5 - 2.0).collect();
        let bytes = pfm_bytes(4, 3, &values);
        assert!(bytes.starts_with(b"Pf\n4 3\n-1.0\n"));
        // Bottom row first on disk.
        assert_eq!(&bytes[12..16], &values[8].to_le_bytes());
        let read = decode_pfm(Path::new("t.pfm"), &bytes).unwrap();
        assert_eq!(read, (4, 3, values));
    }
}
