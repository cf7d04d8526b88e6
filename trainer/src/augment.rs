//! Training augmentation (decision 12), with the authors' defects fixed: photometric jitter
//! (asymmetric with p 0.2), an eraser on the right image, spatial scale and stretch, y-jitter of
//! the right crop, labels resized nearest-neighbour, disparity resized without ever mixing in
//! its invalid pixels, and the valid mask following the data.

use image::{Rgb, RgbImage};
use rand::Rng;
use s3m_data::{Disparity, GroundTruth, Labels, Sample};
use serde::{Deserialize, Serialize};

/// Photometric jitter (RAFT-Stereo's colour jitter).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Photometric {
    /// Brightness factor drawn from [1 − b, 1 + b].
    pub brightness: f32,
    /// Contrast factor drawn from [1 − c, 1 + c].
    pub contrast: f32,
    /// Saturation factor range.
    pub saturation: [f32; 2],
    /// Hue shift drawn from [−h, h], in turns (0.5/π as RAFT-Stereo).
    pub hue: f32,
    /// Probability that the two images get independent jitter (else the same).
    pub asymmetric: f64,
}

/// Every augmentation knob; `Default` is decision 12's recipe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AugmentConfig {
    /// Crop height and width (multiples of 32, decision 13).
    pub crop: [usize; 2],
    /// log2 range of the isotropic scale.
    pub scale: [f32; 2],
    /// log2 half-range of the independent x/y stretch, applied with `stretch_prob`.
    pub stretch: f32,
    pub stretch_prob: f64,
    pub photometric: Option<Photometric>,
    /// Probability of erasing 1–2 rectangles of the right image (occlusion robustness).
    pub eraser_prob: f64,
    /// Side range of an erased rectangle (px); [`AugmentConfig::for_crop`] scales it with the
    /// crop height.
    pub eraser_size: [u32; 2],
    /// Largest vertical offset of the right crop (imperfect rectification).
    pub y_jitter: i64,
}

impl Default for AugmentConfig {
    fn default() -> Self {
        Self {
            crop: [320, 640],
            scale: [-0.2, 0.4],
            stretch: 0.2,
            stretch_prob: 0.8,
            photometric: Some(Photometric {
                brightness: 0.4,
                contrast: 0.4,
                saturation: [0.6, 1.4],
                hue: 0.5 / std::f32::consts::PI,
                asymmetric: 0.2,
            }),
            eraser_prob: 0.5,
            eraser_size: [50, 100],
            y_jitter: 2,
        }
    }
}

/// RAFT-Stereo's crop height, at which its eraser sides of 50–100 px were chosen.
const ERASER_REFERENCE_HEIGHT: u32 = 320;

impl AugmentConfig {
    /// The default recipe at `crop` (H×W), with the eraser's sides scaled by crop height / 320.
    /// RAFT-Stereo's 50–100 px boxes hide up to 10 % of its 320×720 crops, but half of a
    /// 128×320 one and all of a 64×128 one; erased like that, edge learned pure matching
    /// (scripts/matching-check.sh, 64×128) far slower: training EPE 6.4 px after 400 steps
    /// against 3.2 px without the eraser.
    pub fn for_crop(crop: [usize; 2]) -> Self {
        let d = Self::default();
        let scale = |side: u32| {
            let scaled = u64::from(side) * crop[0] as u64 / u64::from(ERASER_REFERENCE_HEIGHT);
            u32::try_from(scaled).unwrap_or(u32::MAX).max(1)
        };
        Self {
            crop,
            eraser_size: d.eraser_size.map(scale),
            ..d
        }
    }
}

#[derive(Clone, Copy)]
struct Jitter {
    brightness: f32,
    contrast: f32,
    saturation: f32,
    hue: f32,
}

impl Jitter {
    fn draw(p: &Photometric, rng: &mut impl Rng) -> Self {
        Self {
            brightness: rng.random_range(1.0 - p.brightness..=1.0 + p.brightness),
            contrast: rng.random_range(1.0 - p.contrast..=1.0 + p.contrast),
            saturation: rng.random_range(p.saturation[0]..=p.saturation[1]),
            hue: rng.random_range(-p.hue..=p.hue),
        }
    }

    fn apply(&self, img: &mut RgbImage) {
        let n = (img.width() * img.height()).max(1) as f32;
        let mean_gray =
            img.pixels().map(|p| gray(p.0.map(f32::from))).sum::<f32>() / n * self.brightness;
        // Hue: rotation about the grey axis in RGB space.
        let (s, c) = (self.hue * std::f32::consts::TAU).sin_cos();
        let k = (1.0 - c) / 3.0;
        let r3 = 3f32.sqrt().recip() * s;
        let rot = [
            [c + k, k - r3, k + r3],
            [k + r3, c + k, k - r3],
            [k - r3, k + r3, c + k],
        ];
        for p in img.pixels_mut() {
            let v = p.0.map(|x| f32::from(x) * self.brightness);
            let v = v.map(|x| mean_gray + (x - mean_gray) * self.contrast);
            let g = gray(v);
            let v = v.map(|x| g + (x - g) * self.saturation);
            let v: [f32; 3] =
                std::array::from_fn(|i| rot[i][0] * v[0] + rot[i][1] * v[1] + rot[i][2] * v[2]);
            p.0 = v.map(|x| x.round().clamp(0.0, 255.0) as u8);
        }
    }
}

fn gray(c: [f32; 3]) -> f32 {
    0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]
}

fn erase(img: &mut RgbImage, cfg: &AugmentConfig, rng: &mut impl Rng) {
    let (w, h) = img.dimensions();
    let n = (w * h).max(1) as u64;
    let mut sum = [0u64; 3];
    img.pixels()
        .for_each(|p| (0..3).for_each(|c| sum[c] += u64::from(p[c])));
    let mean = Rgb(sum.map(|s| (s / n) as u8));
    for _ in 0..rng.random_range(1..=2) {
        let (lo, hi) = (
            cfg.eraser_size[0].min(w).min(h),
            cfg.eraser_size[1].min(w).min(h),
        );
        let (dw, dh) = (
            rng.random_range(lo..=hi.max(lo)),
            rng.random_range(lo..=hi.max(lo)),
        );
        let (x0, y0) = (rng.random_range(0..=w - dw), rng.random_range(0..=h - dh));
        for y in y0..y0 + dh {
            for x in x0..x0 + dw {
                img.put_pixel(x, y, mean);
            }
        }
    }
}

/// Source coordinate of target pixel `t` for a resize by `scale` (pixel centres aligned).
fn source(t: u32, scale: f32) -> f32 {
    (t as f32 + 0.5) / scale - 0.5
}

fn resize_rgb(img: &RgbImage, w: u32, h: u32) -> RgbImage {
    image::imageops::resize(img, w, h, image::imageops::FilterType::Triangle)
}

/// Disparity resized by (sx, sy) and multiplied by sx. Bilinear where all four source taps
/// are valid, else the nearest tap if it is valid, else invalid: invalid (zero) pixels never
/// leak into a value, which is what the authors' dense treatment of KITTI got wrong.
fn resize_disparity(d: &Disparity, w: u32, h: u32, sx: f32, sy: f32) -> Disparity {
    let (sw, sh) = (d.width as i64, d.height as i64);
    let at = |x: i64, y: i64| {
        let (x, y) = (x.clamp(0, sw - 1), y.clamp(0, sh - 1));
        let i = (y * sw + x) as usize;
        d.valid[i].then(|| d.values[i])
    };
    let mut values = Vec::with_capacity((w * h) as usize);
    let mut valid = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        let fy = source(y, sy);
        for x in 0..w {
            let fx = source(x, sx);
            let (x0, y0) = (fx.floor() as i64, fy.floor() as i64);
            let (tx, ty) = (fx - x0 as f32, fy - y0 as f32);
            let taps = [
                at(x0, y0),
                at(x0 + 1, y0),
                at(x0, y0 + 1),
                at(x0 + 1, y0 + 1),
            ];
            let v = match taps {
                [Some(a), Some(b), Some(c), Some(e)] => {
                    Some((a * (1.0 - tx) + b * tx) * (1.0 - ty) + (c * (1.0 - tx) + e * tx) * ty)
                }
                _ => at(fx.round() as i64, fy.round() as i64),
            };
            values.push(v.map_or(0.0, |v| v * sx));
            valid.push(v.is_some());
        }
    }
    Disparity {
        width: w,
        height: h,
        values,
        valid,
    }
}

fn resize_labels(l: &Labels, w: u32, h: u32, sx: f32, sy: f32) -> Labels {
    let mut ids = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        let sy_ = (source(y, sy).round().max(0.0) as u32).min(l.height - 1);
        for x in 0..w {
            let sx_ = (source(x, sx).round().max(0.0) as u32).min(l.width - 1);
            ids.push(l.ids[(sy_ * l.width + sx_) as usize]);
        }
    }
    Labels {
        width: w,
        height: h,
        ids,
    }
}

fn crop_rgb(img: &RgbImage, x0: u32, y0: u32, w: u32, h: u32) -> RgbImage {
    image::imageops::crop_imm(img, x0, y0, w, h).to_image()
}

fn crop_vec<T: Copy>(v: &[T], width: u32, x0: u32, y0: u32, w: u32, h: u32) -> Vec<T> {
    (y0..y0 + h)
        .flat_map(|y| {
            v[(y * width + x0) as usize..(y * width + x0 + w) as usize]
                .iter()
                .copied()
        })
        .collect()
}

/// One augmented training crop of `sample`. The crop must fit the image at the smallest
/// allowed scale (checked by the caller's configuration check; here clipped as RAFT-Stereo
/// does, so the scaled image is at least crop + 8 px).
pub fn augment(sample: &Sample, cfg: &AugmentConfig, rng: &mut impl Rng) -> Sample {
    let (mut left, mut right) = (sample.left.clone(), sample.right.clone());
    if let Some(p) = &cfg.photometric {
        let a = Jitter::draw(p, rng);
        let b = if rng.random_bool(p.asymmetric) {
            Jitter::draw(p, rng)
        } else {
            a
        };
        a.apply(&mut left);
        b.apply(&mut right);
    }
    if rng.random_bool(cfg.eraser_prob) {
        erase(&mut right, cfg, rng);
    }
    let (w, h) = left.dimensions();
    let [ch, cw] = cfg.crop.map(|c| c as u32);
    let min_scale = ((ch + 8) as f32 / h as f32).max((cw + 8) as f32 / w as f32);
    let s = 2f32.powf(rng.random_range(cfg.scale[0]..=cfg.scale[1]));
    let (mut sx, mut sy) = (s, s);
    if rng.random_bool(cfg.stretch_prob) {
        sx *= 2f32.powf(rng.random_range(-cfg.stretch..=cfg.stretch));
        sy *= 2f32.powf(rng.random_range(-cfg.stretch..=cfg.stretch));
    }
    let (sx, sy) = (sx.max(min_scale), sy.max(min_scale));
    let (nw, nh) = (
        ((w as f32) * sx).round() as u32,
        ((h as f32) * sy).round() as u32,
    );
    let (sx, sy) = (nw as f32 / w as f32, nh as f32 / h as f32);
    let (left, right) = (resize_rgb(&left, nw, nh), resize_rgb(&right, nw, nh));
    let disparity = sample
        .gt
        .disparity
        .as_ref()
        .map(|d| resize_disparity(d, nw, nh, sx, sy));
    let labels = sample
        .gt
        .labels
        .as_ref()
        .map(|l| resize_labels(l, nw, nh, sx, sy));

    let x0 = rng.random_range(0..=nw - cw);
    let y0 = rng.random_range(0..=nh - ch);
    let jitter = rng.random_range(-cfg.y_jitter..=cfg.y_jitter);
    let y_right = (y0 as i64 + jitter).clamp(0, (nh - ch) as i64) as u32;
    Sample {
        id: sample.id.clone(),
        left: crop_rgb(&left, x0, y0, cw, ch),
        right: crop_rgb(&right, x0, y_right, cw, ch),
        gt: GroundTruth {
            disparity: disparity.map(|d| Disparity {
                width: cw,
                height: ch,
                values: crop_vec(&d.values, nw, x0, y0, cw, ch),
                valid: crop_vec(&d.valid, nw, x0, y0, cw, ch),
            }),
            labels: labels.map(|l| Labels {
                width: cw,
                height: ch,
                ids: crop_vec(&l.ids, nw, x0, y0, cw, ch),
            }),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn sample(w: u32, h: u32) -> Sample {
        let left = RgbImage::from_fn(w, h, |x, y| Rgb([(x * 3) as u8, (y * 5) as u8, 90]));
        // Sparse GT: every fourth column valid with disparity 10 + x/10.
        let valid: Vec<bool> = (0..w * h).map(|i| (i % w).is_multiple_of(4)).collect();
        let values = (0..w * h)
            .map(|i| {
                if (i % w).is_multiple_of(4) {
                    10.0 + (i % w) as f32 / 10.0
                } else {
                    0.0
                }
            })
            .collect();
        Sample {
            id: "t".into(),
            right: left.clone(),
            left,
            gt: GroundTruth {
                disparity: Some(Disparity {
                    width: w,
                    height: h,
                    values,
                    valid,
                }),
                labels: Some(Labels {
                    width: w,
                    height: h,
                    ids: (0..w * h).map(|i| (i % w < w / 2) as u8).collect(),
                }),
            },
        }
    }

    #[test]
    fn the_eraser_scales_with_the_crop_height() {
        assert_eq!(
            AugmentConfig::for_crop([320, 640]),
            AugmentConfig::default()
        );
        assert_eq!(AugmentConfig::for_crop([128, 320]).eraser_size, [20, 40]);
        assert_eq!(AugmentConfig::for_crop([64, 128]).eraser_size, [10, 20]);
        assert_eq!(AugmentConfig::for_crop([1, 32]).eraser_size, [1, 1]);
    }

    #[test]
    fn crops_have_the_configured_size_and_valid_labels() {
        let cfg = AugmentConfig {
            crop: [32, 64],
            eraser_size: [5, 10],
            ..AugmentConfig::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..20 {
            let out = augment(&sample(80, 48), &cfg, &mut rng);
            assert_eq!(out.left.dimensions(), (64, 32));
            assert_eq!(out.right.dimensions(), (64, 32));
            let l = out.gt.labels.unwrap();
            assert!(
                l.ids.iter().all(|&i| i <= 1),
                "nearest neighbour never invents a label"
            );
            let d = out.gt.disparity.unwrap();
            assert_eq!(d.values.len(), 64 * 32);
            for (&v, &ok) in d.values.iter().zip(&d.valid) {
                assert_eq!(ok, v > 0.0);
            }
        }
    }

    #[test]
    fn sparse_disparity_never_mixes_in_invalid_pixels() {
        let s = sample(40, 8);
        // Upscaling ×1.5: every output value must be a source value × 1.5 or a blend of four
        // valid ones; with every fourth column valid, no four-tap neighbourhood is all valid.
        let d = resize_disparity(s.gt.disparity.as_ref().unwrap(), 60, 12, 1.5, 1.5);
        let sources: Vec<f32> = (0..40)
            .filter(|x| x % 4 == 0)
            .map(|x| (10.0 + x as f32 / 10.0) * 1.5)
            .collect();
        for (&v, &ok) in d.values.iter().zip(&d.valid) {
            if ok {
                assert!(
                    sources.iter().any(|&s| (s - v).abs() < 1e-5),
                    "{v} is not a scaled source value"
                );
            }
        }
        assert!(d.valid.iter().filter(|&&v| v).count() > 0);
        assert!(
            d.valid.iter().filter(|&&v| !v).count() > 0,
            "sparse stays sparse"
        );
    }

    #[test]
    fn dense_disparity_is_scaled_with_the_width() {
        let d = Disparity {
            width: 8,
            height: 4,
            values: vec![5.0; 32],
            valid: vec![true; 32],
        };
        let r = resize_disparity(&d, 16, 4, 2.0, 1.0);
        assert!(r.valid.iter().all(|&v| v));
        assert!(r.values.iter().all(|&v| (v - 10.0).abs() < 1e-6));
    }

    #[test]
    fn photometric_identity_and_hue_turn() {
        let mut img = RgbImage::from_fn(4, 4, |x, y| Rgb([(x * 60) as u8, (y * 60) as u8, 30]));
        let orig = img.clone();
        Jitter {
            brightness: 1.0,
            contrast: 1.0,
            saturation: 1.0,
            hue: 0.0,
        }
        .apply(&mut img);
        assert_eq!(img, orig);
        // A third of a turn maps pure red to pure green.
        let mut red = RgbImage::from_pixel(1, 1, Rgb([200, 0, 0]));
        Jitter {
            brightness: 1.0,
            contrast: 1.0,
            saturation: 1.0,
            hue: 1.0 / 3.0,
        }
        .apply(&mut red);
        assert_eq!(red.get_pixel(0, 0), &Rgb([0, 200, 0]));
    }
}
