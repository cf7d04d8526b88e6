//! Camera effects (`s3m synth --camera-effects`): what a real rig does to the pictures a
//! renderer makes perfect. Exposure, white balance and tone curve, vignetting, defocus and
//! motion blur, sensor noise, JPEG, and optionally a vertical rectification error of the right
//! view. Ground truth is untouched: these are the cameras' faults, not the scene's.
//!
//! Every effect is drawn from (seed, frame, variation) alone. Where the two cameras of a rig
//! share a cause (the scene's light, the vehicle's motion, one lens model, one encoder) one
//! draw serves both views; where they differ (each sensor's gain and colour response, each
//! lens's focus, each pixel's noise) each view gets its own draw on top of the shared one.

use super::random::mix64;
use image::RgbImage;

/// The ranges effects are drawn from. `Default` is the set `--camera-effects` uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraEffects {
    /// Exposure in stops: shared draw within ±`exposure`, each view ±`exposure_mismatch` on top.
    pub exposure: f32,
    pub exposure_mismatch: f32,
    /// Per-channel white-balance gains: exp of a shared draw within ±`white_balance`, each
    /// view ±`white_balance_mismatch` on top.
    pub white_balance: f32,
    pub white_balance_mismatch: f32,
    /// Tone curve v^γ with γ drawn within [1/`gamma`, `gamma`] per view.
    pub gamma: f32,
    /// Largest vignetting fall-off at the corners (fraction lost), one lens model for both.
    pub vignetting: f32,
    /// Largest defocus blur σ (px), each view its own focus.
    pub defocus: f32,
    /// Longest motion-blur streak (px), shared: both shutters open while the vehicle moves.
    pub motion_blur: f32,
    /// Largest read-noise σ and shot-noise scale (fraction of full scale), each view its own.
    pub noise: f32,
    /// Chance of a JPEG round trip, and the lowest quality drawn (up to 95).
    pub jpeg_chance: f32,
    pub jpeg_quality: u8,
    /// Largest vertical offset of the right view (px), the rig's rectification error; 0: none.
    pub rectification_error: f32,
}

impl Default for CameraEffects {
    /// Ranges of automotive cameras: a stop of auto-exposure spread, a tenth of a stop
    /// between two units of one rig, mild lens shading and blur, noise of a small sensor in
    /// daylight, half the frames through a typical JPEG quality. No rectification error: a
    /// calibrated rig's is well below a pixel and is asked for explicitly.
    fn default() -> Self {
        Self {
            exposure: 1.0,
            exposure_mismatch: 0.1,
            white_balance: 0.1,
            white_balance_mismatch: 0.03,
            gamma: 1.25,
            vignetting: 0.3,
            defocus: 1.0,
            motion_blur: 3.0,
            noise: 0.02,
            jpeg_chance: 0.5,
            jpeg_quality: 60,
            rectification_error: 0.0,
        }
    }
}

/// One view's drawn effects.
#[derive(Debug, Clone, Copy, PartialEq)]
struct View {
    gain: [f32; 3],
    gamma: f32,
    vignetting: f32,
    defocus: f32,
    /// Streak length (px) and direction (radians).
    motion: (f32, f32),
    noise: f32,
    jpeg: Option<u8>,
    /// Vertical offset (px) of this view's picture.
    dy: f32,
}

/// A stream of uniform draws from one key.
struct Draws(u64);

impl Draws {
    fn new(key: [u64; 4]) -> Self {
        Self(key.iter().fold(0x5eed_ca3e_u64, |h, &k| mix64(h ^ k)))
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f32 {
        self.0 = mix64(self.0.wrapping_add(0x9e37_79b9_7f4a_7c15));
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in [−r, r].
    fn within(&mut self, r: f32) -> f32 {
        (2.0 * self.unit() - 1.0) * r
    }
}

impl CameraEffects {
    /// Every effect off (a base for asking for one alone, e.g. only a rectification error).
    pub fn none() -> Self {
        Self {
            exposure: 0.0,
            exposure_mismatch: 0.0,
            white_balance: 0.0,
            white_balance_mismatch: 0.0,
            gamma: 1.0,
            vignetting: 0.0,
            defocus: 0.0,
            motion_blur: 0.0,
            noise: 0.0,
            jpeg_chance: 0.0,
            jpeg_quality: 95,
            rectification_error: 0.0,
        }
    }

    /// The effects of both views of frame `index` (variation `variation`) under `seed`.
    fn draw(&self, seed: u64, index: u32, variation: u64) -> [View; 2] {
        let mut shared = Draws::new([seed, u64::from(index), variation, 2]);
        let exposure = shared.within(self.exposure);
        let balance = [0; 3].map(|_| shared.within(self.white_balance));
        let vignetting = shared.unit() * self.vignetting;
        let motion = (
            shared.unit() * self.motion_blur,
            shared.within(std::f32::consts::PI),
        );
        let jpeg = (shared.unit() < self.jpeg_chance).then(|| {
            let span = 95u8.saturating_sub(self.jpeg_quality);
            self.jpeg_quality + (shared.unit() * f32::from(span)) as u8
        });
        let dy = shared.within(self.rectification_error);
        [0u64, 1].map(|cam| {
            let mut own = Draws::new([seed, u64::from(index), variation, cam]);
            let stops = exposure + own.within(self.exposure_mismatch);
            let gain = balance.map(|b| {
                (stops * std::f32::consts::LN_2 + b + own.within(self.white_balance_mismatch)).exp()
            });
            let g = self.gamma.max(1.0).ln();
            View {
                gain,
                gamma: own.within(g).exp(),
                vignetting,
                defocus: own.unit() * self.defocus,
                motion,
                noise: own.unit() * self.noise,
                jpeg,
                // The right camera carries the rig's vertical error.
                dy: if cam == 1 { dy } else { 0.0 },
            }
        })
    }

    /// Applies the effects of frame `index` (variation `variation`) to both views.
    pub fn apply(
        &self,
        views: [&mut RgbImage; 2],
        seed: u64,
        index: u32,
        variation: u64,
    ) -> Result<(), image::ImageError> {
        let drawn = self.draw(seed, index, variation);
        for (cam, (img, view)) in views.into_iter().zip(drawn).enumerate() {
            let key = mix64(seed ^ mix64(u64::from(index) ^ mix64(variation * 2 + cam as u64)));
            *img = apply_view(img, &view, key)?;
        }
        Ok(())
    }
}

/// One view through its camera: in linear light, the vertical offset, gains, vignetting,
/// blurs and noise; then the tone curve back to 8-bit sRGB, and JPEG.
fn apply_view(img: &RgbImage, v: &View, noise_key: u64) -> Result<RgbImage, image::ImageError> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut px: Vec<[f32; 3]> = img
        .pixels()
        .map(|p| p.0.map(|c| (f32::from(c) / 255.0).powf(2.2)))
        .collect();
    if v.dy != 0.0 {
        px = shift_rows(&px, (w, h), v.dy);
    }
    let (cx, cy) = (w as f32 / 2.0, h as f32 / 2.0);
    let corner = (cx * cx + cy * cy).max(1.0);
    for (i, p) in px.iter_mut().enumerate() {
        let (x, y) = ((i % w) as f32 + 0.5 - cx, (i / w) as f32 + 0.5 - cy);
        let fall = 1.0 - v.vignetting * (x * x + y * y) / corner;
        for (c, g) in p.iter_mut().zip(v.gain) {
            *c *= g * fall;
        }
    }
    if v.defocus >= 0.3 {
        px = gaussian(&px, (w, h), v.defocus);
    }
    if v.motion.0 >= 1.0 {
        px = streak(&px, (w, h), v.motion);
    }
    let mut out = RgbImage::new(w as u32, h as u32);
    for (i, (p, o)) in px.iter().zip(out.pixels_mut()).enumerate() {
        for (k, (&c, o)) in p.iter().zip(o.0.iter_mut()).enumerate() {
            let c = c.clamp(0.0, 1.0);
            // Read noise (a quarter of the scale) plus shot noise (σ ∝ √signal).
            let n = normal(noise_key, (i * 3 + k) as u64) * v.noise * (0.25 + c.sqrt());
            let tone = (c + n).clamp(0.0, 1.0).powf(v.gamma / 2.2);
            *o = (tone * 255.0).round() as u8;
        }
    }
    match v.jpeg {
        Some(q) => jpeg(&out, q),
        None => Ok(out),
    }
}

/// A standard normal draw for sample `i` of a key (Box–Muller on two uniforms).
fn normal(key: u64, i: u64) -> f32 {
    let a = mix64(key ^ mix64(i.wrapping_mul(2)));
    let b = mix64(key ^ mix64(i.wrapping_mul(2) + 1));
    let u1 = ((a >> 40) as f32 + 1.0) / (1u64 << 24) as f32;
    let u2 = (b >> 40) as f32 / (1u64 << 24) as f32;
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

/// The picture moved down by `dy` px (linear interpolation between rows; edges repeat).
fn shift_rows(px: &[[f32; 3]], (w, h): (usize, usize), dy: f32) -> Vec<[f32; 3]> {
    let at = |x: usize, y: isize| px[y.clamp(0, h as isize - 1) as usize * w + x];
    let (whole, frac) = (dy.floor(), dy - dy.floor());
    (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, (i / w) as isize - whole as isize);
            let (a, b) = (at(x, y), at(x, y - 1));
            [0, 1, 2].map(|c| a[c] * (1.0 - frac) + b[c] * frac)
        })
        .collect()
}

/// Separable Gaussian blur of σ `sigma` px (edges repeat).
fn gaussian(px: &[[f32; 3]], (w, h): (usize, usize), sigma: f32) -> Vec<[f32; 3]> {
    let r = (3.0 * sigma).ceil() as isize;
    let taps: Vec<f32> = (-r..=r)
        .map(|t| (-(t * t) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f32 = taps.iter().sum();
    let pass = |src: &[[f32; 3]], step: (isize, isize)| -> Vec<[f32; 3]> {
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as isize, (i / w) as isize);
                let mut acc = [0.0; 3];
                for (t, k) in (-r..=r).zip(&taps) {
                    let sx = (x + t * step.0).clamp(0, w as isize - 1) as usize;
                    let sy = (y + t * step.1).clamp(0, h as isize - 1) as usize;
                    let s = src[sy * w + sx];
                    (0..3).for_each(|c| acc[c] += s[c] * k / sum);
                }
                acc
            })
            .collect()
    };
    pass(&pass(px, (1, 0)), (0, 1))
}

/// Motion blur: the mean of the picture along a streak of `len` px at angle `dir`.
fn streak(px: &[[f32; 3]], (w, h): (usize, usize), (len, dir): (f32, f32)) -> Vec<[f32; 3]> {
    let n = len.ceil() as usize + 1;
    let (dx, dy) = (dir.cos(), dir.sin());
    (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            let mut acc = [0.0; 3];
            for s in 0..n {
                let t = (s as f32 / (n - 1) as f32 - 0.5) * len;
                let sx = (x + t * dx).round().clamp(0.0, w as f32 - 1.0) as usize;
                let sy = (y + t * dy).round().clamp(0.0, h as f32 - 1.0) as usize;
                let p = px[sy * w + sx];
                (0..3).for_each(|c| acc[c] += p[c] / n as f32);
            }
            acc
        })
        .collect()
}

/// A JPEG round trip at quality `q`.
fn jpeg(img: &RgbImage, q: u8) -> Result<RgbImage, image::ImageError> {
    let mut bytes = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, q).encode_image(img)?;
    Ok(image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)?.to_rgb8())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Effects with everything off but what `f` sets.
    fn only(f: impl FnOnce(&mut CameraEffects)) -> CameraEffects {
        let mut e = CameraEffects::none();
        f(&mut e);
        e
    }

    fn flat(v: u8) -> RgbImage {
        RgbImage::from_pixel(64, 48, image::Rgb([v, v, v]))
    }

    /// A picture whose top half is dark and bottom half light (the edge between rows 23, 24).
    fn edge() -> RgbImage {
        RgbImage::from_fn(64, 48, |_, y| {
            image::Rgb([if y < 24 { 40 } else { 200 }; 3])
        })
    }

    fn checks() -> RgbImage {
        RgbImage::from_fn(64, 48, |x, y| {
            image::Rgb([if (x + y) % 2 == 0 { 30 } else { 220 }; 3])
        })
    }

    fn run(e: &CameraEffects, imgs: [RgbImage; 2], index: u32) -> [RgbImage; 2] {
        let [mut l, mut r] = imgs;
        e.apply([&mut l, &mut r], 9, index, 0).unwrap();
        [l, r]
    }

    fn mean(img: &RgbImage) -> f64 {
        img.as_raw().iter().map(|&v| f64::from(v)).sum::<f64>() / img.as_raw().len() as f64
    }

    fn variance(img: &RgbImage) -> f64 {
        let m = mean(img);
        img.as_raw()
            .iter()
            .map(|&v| (f64::from(v) - m).powi(2))
            .sum::<f64>()
            / img.as_raw().len() as f64
    }

    #[test]
    fn all_off_leaves_the_pictures_as_they_are() {
        let [l, r] = run(&only(|_| {}), [checks(), edge()], 0);
        assert!(l == checks() && r == edge());
    }

    #[test]
    fn draws_depend_on_seed_frame_and_variation_only() {
        let e = CameraEffects::default();
        let a = run(&e, [checks(), checks()], 3);
        assert_eq!(
            a,
            run(&e, [checks(), checks()], 3),
            "same frame, same pictures"
        );
        assert_ne!(
            a,
            run(&e, [checks(), checks()], 4),
            "another frame, other effects"
        );
        assert_ne!(a[0], a[1], "each view its own noise and focus");
    }

    #[test]
    fn exposure_and_white_balance_change_brightness_and_the_views_differ() {
        let e = only(|e| {
            e.exposure = 1.0;
            e.exposure_mismatch = 0.3;
        });
        let spread: Vec<f64> = (0..8)
            .map(|i| mean(&run(&e, [flat(100), flat(100)], i)[0]))
            .collect();
        let (lo, hi) = spread
            .iter()
            .fold((255.0f64, 0.0f64), |(a, b), &m| (a.min(m), b.max(m)));
        assert!(
            hi - lo > 20.0,
            "a stop of exposure spread moves the mean: {spread:?}"
        );
        let [l, r] = run(&e, [flat(100), flat(100)], 0);
        assert!((mean(&l) - mean(&r)).abs() > 0.5, "the two units differ");
        let wb = only(|e| e.white_balance = 0.2);
        let [l, _] = run(&wb, [flat(100), flat(100)], 1);
        let p = l.get_pixel(0, 0).0;
        assert!(
            p[0] != p[1] || p[1] != p[2],
            "channels get their own gains: {p:?}"
        );
    }

    #[test]
    fn vignetting_darkens_the_corners_only() {
        let e = only(|e| e.vignetting = 0.3);
        // The drawn fall-off is a fraction of the maximum: find a frame with a visible one.
        let l = (0..16)
            .map(|i| run(&e, [flat(200), flat(200)], i)[0].clone())
            .find(|l| l.get_pixel(0, 0).0[0] < 190)
            .expect("some frame vignetted");
        let centre = l.get_pixel(32, 24).0[0];
        assert!(centre >= 199, "the centre keeps its value: {centre}");
        assert!(l.get_pixel(0, 0).0[0] < centre, "the corner is darker");
    }

    #[test]
    fn blur_and_noise_do_what_they_say() {
        let blur = only(|e| e.defocus = 2.0);
        let blurred = (0..8)
            .map(|i| variance(&run(&blur, [checks(), checks()], i)[0]))
            .fold(f64::MAX, f64::min);
        assert!(
            blurred < 0.5 * variance(&checks()),
            "defocus smooths a checkerboard"
        );
        let motion = only(|e| e.motion_blur = 4.0);
        let streaked = (0..8)
            .map(|i| variance(&run(&motion, [checks(), checks()], i)[0]))
            .fold(f64::MAX, f64::min);
        assert!(
            streaked < 0.8 * variance(&checks()),
            "motion blur smooths it too"
        );
        let noise = only(|e| e.noise = 0.05);
        let [l, r] = (0..8)
            .map(|i| run(&noise, [flat(120), flat(120)], i))
            .max_by(|a, b| variance(&a[0]).total_cmp(&variance(&b[0])))
            .unwrap();
        assert!(variance(&l) > 1.0, "noise on a flat picture");
        assert_ne!(l, r, "each sensor its own noise");
        assert!((mean(&l) - 120.0).abs() < 3.0, "zero-mean: {}", mean(&l));
    }

    #[test]
    fn the_rectification_error_moves_the_right_view_vertically() {
        let e = only(|e| e.rectification_error = 0.5);
        let mut moved = false;
        for i in 0..16 {
            let [l, r] = run(&e, [edge(), edge()], i);
            assert!(l == edge(), "the left view is the reference");
            // Rows 23/24 straddle the edge: a downward shift darkens row 24, an upward one
            // lightens row 23, by at most half the step.
            let (a, b) = (r.get_pixel(10, 23).0[0], r.get_pixel(10, 24).0[0]);
            if (a, b) != (40, 200) {
                moved = true;
                assert!(
                    a >= 40 && b <= 200 && (a == 40 || b == 200),
                    "one row changes: {a}, {b}"
                );
                assert!(a <= 150 && b >= 110, "half a pixel at most: {a}, {b}");
            }
        }
        assert!(moved, "some of 16 frames moved");
    }

    #[test]
    fn jpeg_round_trips_close_to_the_picture() {
        let e = only(|e| {
            e.jpeg_chance = 1.0;
            e.jpeg_quality = 80;
        });
        // An edge inside a JPEG block, over a gradient: what block coding rounds.
        let img = RgbImage::from_fn(64, 48, |x, y| {
            image::Rgb([(if y < 21 { 40 } else { 160 } + x) as u8; 3])
        });
        let [l, _] = run(&e, [img.clone(), img.clone()], 0);
        assert!(l != img, "JPEG changes pixels");
        let worst = l
            .as_raw()
            .iter()
            .zip(img.as_raw())
            .map(|(&a, &b)| a.abs_diff(b))
            .max()
            .unwrap();
        assert!(worst < 40, "but not far: {worst}");
        assert!((mean(&l) - mean(&img)).abs() < 2.0);
    }
}
