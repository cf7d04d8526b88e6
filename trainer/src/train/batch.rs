//! Samples to tensors: images normalised to [−1, 1] (2·I/255 − 1, architecture §0),
//! disparity with its validity, labels with 255 = ignore.

use crate::loss::{StereoTarget, Targets};
use burn::tensor::{Bool, Device, Int, Tensor, TensorData};
use s3m_core::classes::IGNORE;
use s3m_data::Sample;

/// A batch of equally sized samples on a device.
pub struct Batch {
    pub left: Tensor<4>,
    pub right: Tensor<4>,
    /// Positive disparity [B, 1, H, W] with its validity, and class ids [B, H, W]
    /// ([`IGNORE`] where unlabelled); each absent when no sample of the batch has it.
    pub targets: Targets,
}

/// An RGB image as a [3, H, W] row-major vector in [−1, 1].
pub fn normalise(img: &image::RgbImage) -> Vec<f32> {
    let (w, h) = img.dimensions();
    let mut out = vec![0.0; (3 * w * h) as usize];
    let plane = (w * h) as usize;
    for (i, p) in img.pixels().enumerate() {
        for c in 0..3 {
            out[c * plane + i] = f32::from(p[c]) * (2.0 / 255.0) - 1.0;
        }
    }
    out
}

impl Batch {
    /// Stacks samples (all of one size, as crops are) into tensors.
    pub fn new(samples: &[Sample], device: &Device) -> Self {
        let (w, h) = samples[0].left.dimensions();
        let (b, w, h) = (samples.len(), w as usize, h as usize);
        let images = |f: &dyn Fn(&Sample) -> &image::RgbImage| {
            let data: Vec<f32> = samples.iter().flat_map(|s| normalise(f(s))).collect();
            Tensor::<4>::from_data(TensorData::new(data, [b, 3, h, w]), device)
        };
        let disparity = samples.iter().any(|s| s.gt.disparity.is_some()).then(|| {
            let (mut values, mut valid) =
                (Vec::with_capacity(b * h * w), Vec::with_capacity(b * h * w));
            for s in samples {
                match &s.gt.disparity {
                    Some(d) => {
                        values.extend_from_slice(&d.values);
                        valid.extend_from_slice(&d.valid);
                    }
                    None => {
                        values.extend(std::iter::repeat_n(0.0, h * w));
                        valid.extend(std::iter::repeat_n(false, h * w));
                    }
                }
            }
            StereoTarget {
                disparity: Tensor::<4>::from_data(TensorData::new(values, [b, 1, h, w]), device),
                valid: Tensor::<4, Bool>::from_data(TensorData::new(valid, [b, 1, h, w]), device),
            }
        });
        let labels = samples.iter().any(|s| s.gt.labels.is_some()).then(|| {
            let ids: Vec<i64> = samples
                .iter()
                .flat_map(|s| match &s.gt.labels {
                    Some(l) => l.ids.iter().map(|&i| i64::from(i)).collect::<Vec<_>>(),
                    None => vec![i64::from(IGNORE); h * w],
                })
                .collect();
            Tensor::<3, Int>::from_data(TensorData::new(ids, [b, h, w]), device)
        });
        Self {
            left: images(&|s| &s.left),
            right: images(&|s| &s.right),
            targets: Targets {
                labels,
                stereo: disparity,
            },
        }
    }
}
