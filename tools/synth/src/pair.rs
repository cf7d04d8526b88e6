//! A textured stereo pair with a known, constant disparity: golden vectors, calibration of
//! test models, benchmarks and tests use it where a rendered scene would be too slow.

use image::RgbImage;

/// A deterministic textured pair of `w` × `h`: the right image is the left shifted by
/// `shift` pixels (a constant disparity), over noise and diagonal stripes, so that matching
/// and segmentation both see structure.
pub fn synthetic_pair(w: u32, h: u32, shift: u32, seed: u64) -> (RgbImage, RgbImage) {
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let wide = w + shift;
    let mut base = RgbImage::new(wide, h);
    for y in 0..h {
        for x in 0..wide {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = (state >> 56) as u8;
            let stripe = ((x / 6 + y / 4) % 2) as u8 * 110;
            let blob = if (x / 16 + y / 16) % 3 == 0 { 60 } else { 0 };
            base.put_pixel(
                x,
                y,
                image::Rgb([noise / 2 + stripe, noise / 3 + blob, 250 - stripe]),
            );
        }
    }
    let view = |x0: u32| RgbImage::from_fn(w, h, |x, y| *base.get_pixel(x + x0, y));
    (view(shift), view(0))
}
