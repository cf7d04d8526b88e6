//! Evaluation of a network over a set with the paper's metrics (the core's accumulators, so
//! training validation, `s3m-train eval` and `s3m eval` count the same way).

use super::batch::Batch;
use crate::model::network::{Mode, Output, S3mNet};
use burn::tensor::Device;
use s3m_core::classes::IGNORE;
use s3m_core::metrics::{ConfusionMatrix, SegmentationMetrics, StereoAccumulator, StereoMetrics};
use s3m_data::{DataError, Sample, StereoDataset};

/// The tables of one evaluation.
#[derive(Debug, Clone)]
pub struct Evaluation {
    pub frames: usize,
    pub stereo: Option<StereoMetrics>,
    pub segmentation: Option<(SegmentationMetrics, ConfusionMatrix)>,
}

/// Adds a batch's predictions to the accumulators, sample by sample against the samples'
/// ground truth; returns whether disparity and labels were scored.
pub fn accumulate(
    out: &Output,
    samples: &[Sample],
    stereo: &mut StereoAccumulator,
    matrix: &mut ConfusionMatrix,
) -> (bool, bool) {
    let (mut has_disp, mut has_labels) = (false, false);
    if let Some(pred) = out.disparity() {
        let pred: Vec<f32> = pred
            .clone()
            .try_into_vec_as()
            .expect("CPU tensors are readable");
        let n = pred.len() / samples.len().max(1);
        for (s, p) in samples.iter().zip(pred.chunks(n.max(1))) {
            if let Some(gt) = &s.gt.disparity {
                // Lengths match: the network returns the input's size.
                let _ = stereo.add_frame(p, &gt.values, &gt.valid);
                has_disp = true;
            }
        }
    }
    if let Some(pred) = out.labels() {
        let pred: Vec<u8> = pred
            .try_into_vec_as::<i64>()
            .expect("CPU tensors are readable")
            .into_iter()
            .map(|c| u8::try_from(c).unwrap_or(IGNORE))
            .collect();
        let n = pred.len() / samples.len().max(1);
        for (s, p) in samples.iter().zip(pred.chunks(n.max(1))) {
            if let Some(gt) = &s.gt.labels {
                let _ = matrix.add_frame(&gt.ids, p);
                has_labels = true;
            }
        }
    }
    (has_disp, has_labels)
}

/// Runs `model` (test mode) on the samples `indices` of `set`, one pair at a time at full size.
pub fn evaluate(
    model: &S3mNet,
    set: &dyn StereoDataset,
    indices: &[usize],
    device: &Device,
) -> Result<Evaluation, DataError> {
    let cfg = model.config();
    let mut stereo = StereoAccumulator::new(cfg.max_disparity);
    let (mut has_disp, mut has_labels) = (false, false);
    // validate() bounds the classes by the matrix's capacity.
    let mut matrix = ConfusionMatrix::new(cfg.classes).map_err(|e| DataError::Format {
        path: set.root().to_path_buf(),
        message: e.to_string(),
    })?;
    for &i in indices {
        let sample = set.sample(i)?;
        let batch = Batch::new(std::slice::from_ref(&sample), device);
        let out = model.forward(batch.left, batch.right, Mode::Test);
        let (d, l) = accumulate(
            &out,
            std::slice::from_ref(&sample),
            &mut stereo,
            &mut matrix,
        );
        has_disp |= d;
        has_labels |= l;
    }
    Ok(Evaluation {
        frames: indices.len(),
        stereo: has_disp.then(|| stereo.metrics()),
        segmentation: has_labels.then(|| (matrix.metrics(), matrix)),
    })
}
