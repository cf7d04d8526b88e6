//! Pictures people look at: colour-mapped disparity and its errors, colour labels and overlays.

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

/// Colours of the error picture by normalised error (upper bounds, the last open): KITTI's
/// devkit log scale, blue within a sixteenth of the outlier threshold to dark red at 16 times it.
const ERROR_COLOURS: [(f32, [u8; 3]); 10] = [
    (0.0625, [49, 54, 149]),
    (0.125, [69, 117, 180]),
    (0.25, [116, 173, 209]),
    (0.5, [171, 217, 233]),
    (1.0, [224, 243, 248]),
    (2.0, [254, 224, 144]),
    (4.0, [253, 174, 97]),
    (8.0, [244, 109, 67]),
    (16.0, [215, 48, 39]),
    (f32::INFINITY, [165, 0, 38]),
];

/// Where a predicted disparity is wrong, as KITTI's devkit draws it: each pixel with ground
/// truth below `max` coloured by its error over the D1 outlier threshold,
/// min(|d − gt| / 3 px, |d − gt| / (5 % of gt)), so that the warm colours (1 and above) start
/// at D1's outlier threshold; pixels without ground truth, or at `max` and beyond, are black.
pub fn error_picture(
    width: u32,
    height: u32,
    pred: &[f32],
    (gt, valid): (&[f32], &[bool]),
    max: f32,
) -> RgbImage {
    RgbImage::from_fn(width, height, |x, y| {
        let i = (y * width + x) as usize;
        let (Some(&g), Some(true)) = (gt.get(i), valid.get(i).copied()) else {
            return Rgb([0, 0, 0]);
        };
        if g >= max || g.is_nan() {
            return Rgb([0, 0, 0]);
        }
        // A missing or non-finite prediction is the worst error.
        let err = pred.get(i).map_or(f32::INFINITY, |&d| (d - g).abs());
        let n = if err.is_nan() {
            f32::INFINITY
        } else {
            (err / 3.0).min(err / (0.05 * g))
        };
        let (_, c) = ERROR_COLOURS
            .iter()
            .find(|(below, _)| n < *below)
            .unwrap_or(&ERROR_COLOURS[ERROR_COLOURS.len() - 1]);
        Rgb(*c)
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

    /// 3 px at a near pixel and 5 % at a far one are both exactly the threshold (the first
    /// warm colour); a tenth of it is blue; no ground truth, ground truth at the maximum and
    /// NaN predictions are black, black and the darkest red.
    #[test]
    fn error_colours_follow_the_outlier_threshold() {
        let gt = [30.0, 100.0, 100.0, 10.0, 50.0, 192.0, 40.0];
        let valid = [true, true, true, true, false, true, true];
        let pred = [33.0, 105.0, 100.5, 10.3, 0.0, 0.0, f32::NAN];
        let img = error_picture(7, 1, &pred, (&gt, &valid), 192.0);
        let px = |x| img.get_pixel(x, 0).0;
        // 30 px: 3 / 3 = 1 (5 % is 1.5 px: 3 / 1.5 = 2; the minimum is 1).
        assert_eq!(px(0), [254, 224, 144]);
        // 100 px: min(5 / 3, 5 / 5) = 1.
        assert_eq!(px(1), [254, 224, 144]);
        // 0.5 px at 100: min(1/6, 1/10) = 0.1.
        assert_eq!(px(2), [69, 117, 180]);
        // 0.3 px at 10: min(0.1, 0.6) = 0.1.
        assert_eq!(px(3), [69, 117, 180]);
        assert_eq!(px(4), [0, 0, 0]);
        assert_eq!(px(5), [0, 0, 0]);
        assert_eq!(px(6), [165, 0, 38]);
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
