//! Pictures people look at: colour-mapped disparity, colour labels and overlays.

use image::{Rgb, RgbImage};
use s3m_core::classes::{Class, IGNORE};

/// Control points of the disparity colour map (near = warm), evenly spaced over [0, 1].
const RAMP: [[f32; 3]; 7] = [
    [0.05, 0.03, 0.20],
    [0.10, 0.30, 0.80],
    [0.10, 0.75, 0.90],
    [0.35, 0.90, 0.35],
    [0.95, 0.90, 0.15],
    [0.95, 0.45, 0.08],
    [0.60, 0.04, 0.04],
];

fn ramp(t: f32) -> Rgb<u8> {
    let x = t.clamp(0.0, 1.0) * (RAMP.len() - 1) as f32;
    let i = (x as usize).min(RAMP.len() - 2);
    let f = x - i as f32;
    let c = |k: usize| ((RAMP[i][k] * (1.0 - f) + RAMP[i + 1][k] * f) * 255.0).round() as u8;
    Rgb([c(0), c(1), c(2)])
}

/// Disparity in px drawn with a colour ramp from 0 to `max` px; invalid pixels are black.
pub fn disparity_picture(
    width: u32,
    height: u32,
    values: &[f32],
    valid: Option<&[bool]>,
    max: f32,
) -> RgbImage {
    RgbImage::from_fn(width, height, |x, y| {
        let i = (y * width + x) as usize;
        let ok = valid.is_none_or(|v| v.get(i).copied().unwrap_or(false));
        match values.get(i) {
            Some(&d) if ok && d.is_finite() && d > 0.0 => ramp(d / max),
            _ => Rgb([0, 0, 0]),
        }
    })
}

/// Class ids drawn in their label space's colours; ignore and unknown ids are black.
pub fn label_picture(width: u32, height: u32, ids: &[u8], classes: &[Class]) -> RgbImage {
    RgbImage::from_fn(width, height, |x, y| {
        let id = ids.get((y * width + x) as usize).copied().unwrap_or(IGNORE);
        Rgb(classes.get(id as usize).map_or([0, 0, 0], |c| c.color))
    })
}

/// `top` blended over `base` with opacity `alpha` (images of the same size).
pub fn overlay(base: &RgbImage, top: &RgbImage, alpha: f32) -> RgbImage {
    RgbImage::from_fn(base.width(), base.height(), |x, y| {
        let (b, t) = (base.get_pixel(x, y), top.get_pixel(x, y));
        Rgb(core::array::from_fn(|k| {
            (b[k] as f32 * (1.0 - alpha) + t[k] as f32 * alpha).round() as u8
        }))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_ends_and_invalid_pixels() {
        let img = disparity_picture(3, 1, &[0.0, 192.0, 500.0], Some(&[true, true, true]), 192.0);
        assert_eq!(img.get_pixel(0, 0), &Rgb([0, 0, 0]));
        assert_eq!(img.get_pixel(1, 0), &Rgb([153, 10, 10]));
        assert_eq!(img.get_pixel(2, 0), img.get_pixel(1, 0)); // clamped
        let masked = disparity_picture(1, 1, &[50.0], Some(&[false]), 192.0);
        assert_eq!(masked.get_pixel(0, 0), &Rgb([0, 0, 0]));
    }

    #[test]
    fn labels_and_overlay() {
        let classes = [Class {
            name: "a",
            color: [200, 100, 0],
        }];
        let img = label_picture(2, 1, &[0, IGNORE], &classes);
        assert_eq!(img.get_pixel(0, 0), &Rgb([200, 100, 0]));
        assert_eq!(img.get_pixel(1, 0), &Rgb([0, 0, 0]));
        let base = RgbImage::from_pixel(2, 1, Rgb([100, 100, 100]));
        let mixed = overlay(&base, &img, 0.5);
        assert_eq!(mixed.get_pixel(0, 0), &Rgb([150, 100, 50]));
    }
}
