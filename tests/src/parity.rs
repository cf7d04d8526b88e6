//! The core's f32 forward pass against the trainer's Burn forward on the same weights and
//! pair (decision 18): disparity within 1e-3 px (max abs), logits within 1e-4 relative to their
//! largest magnitude, labels equal on ≥ 99.9 % of pixels.

use burn::tensor::{Device, Tensor, TensorData};
use image::RgbImage;
use s3m_core::net::Outputs;
use s3m_core::{Image, Model};
use s3m_trainer::model::network::{Mode, S3mNet};
use s3m_trainer::train::batch::normalise;

/// How far the core is from Burn on one pair.
#[derive(Debug, Clone, Copy)]
pub struct Divergence {
    /// max |core − Burn| of the disparity (px), 0 without a stereo branch.
    pub disparity: f32,
    /// max |core − Burn| of the logits / max |Burn logit|, 0 without a semantic branch.
    pub logits: f32,
    /// Share of pixels whose labels agree (1 without a semantic branch).
    pub labels: f64,
    /// Largest |Burn disparity|, to show the comparison is not of zeros.
    pub disparity_range: f32,
}

impl Divergence {
    /// Decision 18's tolerances.
    pub fn within_contract(&self) -> bool {
        self.disparity <= 1e-3 && self.logits <= 1e-4 && self.labels >= 0.999
    }
}

/// A textured pair of `h` × `w` whose right image is the left shifted by `shift` pixels, so the
/// correlation has a true match (`s3m bench`'s pair).
pub fn stereo_pair(h: u32, w: u32, shift: u32, seed: u64) -> (RgbImage, RgbImage) {
    s3m_synth::synthetic_pair(w, h, shift, seed)
}

/// The core's view of an image.
pub fn image(img: &RgbImage) -> Image<'_> {
    let (w, h) = img.dimensions();
    Image {
        width: w as usize,
        height: h as usize,
        rgb: img.as_raw(),
    }
}

/// Runs both implementations on `pair` and measures how far apart they are.
pub fn compare(
    model: &S3mNet,
    file: &[u8],
    pair: &(RgbImage, RgbImage),
    device: &Device,
) -> Divergence {
    let (w, h) = pair.0.dimensions();
    let (w, h) = (w as usize, h as usize);
    let cfg = model.config();
    let tensor = |img: &RgbImage| {
        Tensor::<4>::from_data(TensorData::new(normalise(img), [1, 3, h, w]), device)
    };
    let want = model.forward(tensor(&pair.0), tensor(&pair.1), Mode::Test);
    let values = |t: &Tensor<4>| {
        t.clone()
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32 tensor")
    };

    let mut table = s3m_core::TensorTable::new();
    let core = Model::new(file, &mut table).expect("the exported file loads");
    let mut scratch = vec![0.0f32; core.scratch_len(h, w).expect("scratch size")];
    let (mut disparity, mut labels, mut logits) = (
        vec![0.0; h * w],
        vec![0u8; h * w],
        vec![0.0; cfg.classes * h * w],
    );
    let mut out = Outputs {
        disparity: Some(&mut disparity),
        labels: Some(&mut labels),
        logits: Some(&mut logits),
    };
    let stats = core
        .infer(
            &image(&pair.0),
            &image(&pair.1),
            &mut scratch,
            &mut out,
            &mut (),
        )
        .expect("the core runs");
    assert_eq!(
        stats.scratch_high_water,
        scratch.len() * 4,
        "scratch_bytes is exact"
    );

    let max_abs = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max)
    };
    let mut d = Divergence {
        disparity: 0.0,
        logits: 0.0,
        labels: 1.0,
        disparity_range: 0.0,
    };
    if let Some(t) = want.disparity() {
        let t = values(t);
        d.disparity = max_abs(&disparity, &t);
        d.disparity_range = t.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    }
    if let Some(t) = &want.logits {
        let t = values(t);
        let scale = t
            .iter()
            .fold(0.0f32, |m, v| m.max(v.abs()))
            .max(f32::MIN_POSITIVE);
        d.logits = max_abs(&logits, &t) / scale;
        let burn_labels = want
            .labels()
            .expect("logits give labels")
            .into_data()
            .convert::<i64>()
            .try_to_vec::<i64>()
            .expect("ints");
        let same = labels
            .iter()
            .zip(&burn_labels)
            .filter(|(a, b)| i64::from(**a) == **b)
            .count();
        d.labels = same as f64 / labels.len() as f64;
    }
    d
}
