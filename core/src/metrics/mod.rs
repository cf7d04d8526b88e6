//! The paper's evaluation metrics (Sect. IV-C) as s3m decisions 14–15 define them.
//!
//! Both accumulators pool over a whole evaluation set: feed every frame, then read the result
//! once. Rates are returned as percentages, as the paper's tables print them.

pub mod report;
pub mod segmentation;
pub mod stereo;

pub use report::ClassIou;
pub use segmentation::{ConfusionMatrix, MAX_CLASSES, SegmentationMetrics};
pub use stereo::{MAX_DISPARITY, StereoAccumulator, StereoMetrics};

fn percent(part: u64, whole: u64) -> f64 {
    if whole == 0 {
        0.0
    } else {
        100.0 * part as f64 / whole as f64
    }
}

fn check_len(expected: usize, got: usize) -> Result<(), crate::Error> {
    if expected == got {
        Ok(())
    } else {
        Err(crate::Error::LengthMismatch { expected, got })
    }
}
