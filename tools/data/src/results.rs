//! Results in KITTI's layout: disparity as uint16·256 PNG (`disp_0/`), written so that
//! [`crate::read_kitti_disparity`] reads back what was predicted.

use image::{ImageBuffer, Luma};

/// The KITTI PNG16 value of disparity `d` px: round(d·256) within 1..=65535 where d > 0 (so a
/// positive prediction never reads back as "no value"), 0 otherwise (NaN included).
pub fn kitti_disparity_u16(d: f32) -> u16 {
    if d > 0.0 {
        (d * 256.0).round().clamp(1.0, 65535.0) as u16
    } else {
        0
    }
}

/// A disparity map (`width`×`height` values, row-major) as a KITTI PNG16 image.
pub fn kitti_disparity_image(
    width: u32,
    height: u32,
    disparity: &[f32],
) -> ImageBuffer<Luma<u16>, Vec<u16>> {
    let raw = disparity.iter().map(|&d| kitti_disparity_u16(d)).collect();
    ImageBuffer::from_raw(width, height, raw).expect("one value per pixel")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kitti_values_invert_the_reader() {
        assert_eq!(kitti_disparity_u16(0.0), 0);
        assert_eq!(kitti_disparity_u16(-3.0), 0);
        assert_eq!(kitti_disparity_u16(f32::NAN), 0);
        assert_eq!(kitti_disparity_u16(1e-6), 1);
        assert_eq!(kitti_disparity_u16(1.0), 256);
        assert_eq!(kitti_disparity_u16(10.5 / 256.0), 11);
        assert_eq!(kitti_disparity_u16(300.0), 65535);
        assert_eq!(kitti_disparity_u16(f32::INFINITY), 65535);
    }
}
