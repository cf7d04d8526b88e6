//! Stereo metrics: EPE, PEP>1, PEP>3 (absolute thresholds) and KITTI's D1-all.
//!
//! A pixel counts when its ground truth is valid, finite, positive and below the maximum
//! disparity (decision 15). Errors are pooled over all pixels of the set, not averaged per
//! image. A non-finite prediction counts as an outlier with the largest possible error
//! (the maximum disparity), so a broken output can never improve a score.

use super::{check_len, percent};
use crate::Error;

/// The paper's maximum disparity (px).
pub const MAX_DISPARITY: f32 = 192.0;

/// Pooled stereo errors over a set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoAccumulator {
    max_disparity: f32,
    sum_abs_error: f64,
    pixels: u64,
    over_1px: u64,
    over_3px: u64,
    d1_outliers: u64,
    non_finite: u64,
}

/// The stereo table of one evaluation set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoMetrics {
    /// Mean absolute disparity error over the counted pixels (px).
    pub epe: f64,
    /// Percentage of counted pixels with error > 1 px.
    pub pep1: f64,
    /// Percentage of counted pixels with error > 3 px.
    pub pep3: f64,
    /// KITTI D1-all: percentage with error > 3 px and > 5 % of the ground truth.
    pub d1: f64,
    /// Number of counted ground-truth pixels.
    pub pixels: u64,
    /// Counted pixels whose prediction was NaN or infinite.
    pub non_finite_predictions: u64,
}

impl Default for StereoAccumulator {
    fn default() -> Self {
        Self::new(MAX_DISPARITY)
    }
}

impl StereoAccumulator {
    /// An empty accumulator that counts ground truth in (0, `max_disparity`).
    pub const fn new(max_disparity: f32) -> Self {
        Self {
            max_disparity,
            sum_abs_error: 0.0,
            pixels: 0,
            over_1px: 0,
            over_3px: 0,
            d1_outliers: 0,
            non_finite: 0,
        }
    }

    /// Whether a ground-truth value is counted.
    pub fn counts(&self, gt: f32) -> bool {
        gt.is_finite() && gt > 0.0 && gt < self.max_disparity
    }

    /// Adds one pixel whose ground truth is known to be present.
    pub fn add(&mut self, pred: f32, gt: f32) {
        if !self.counts(gt) {
            return;
        }
        let err = if pred.is_finite() {
            let e = pred - gt;
            if e < 0.0 { -e } else { e }
        } else {
            self.non_finite += 1;
            self.max_disparity
        };
        self.pixels += 1;
        self.sum_abs_error += err as f64;
        self.over_1px += (err > 1.0) as u64;
        self.over_3px += (err > 3.0) as u64;
        self.d1_outliers += (err > 3.0 && err > 0.05 * gt) as u64;
    }

    /// Adds a frame: `valid[i]` says whether `gt[i]` is present (KITTI's 0 = none).
    pub fn add_frame(&mut self, pred: &[f32], gt: &[f32], valid: &[bool]) -> Result<(), Error> {
        check_len(gt.len(), pred.len())?;
        check_len(gt.len(), valid.len())?;
        for ((&p, &g), &v) in pred.iter().zip(gt).zip(valid) {
            if v {
                self.add(p, g);
            }
        }
        Ok(())
    }

    /// Pools another accumulator (for example one per thread) into this one.
    pub fn merge(&mut self, other: &Self) {
        self.sum_abs_error += other.sum_abs_error;
        self.pixels += other.pixels;
        self.over_1px += other.over_1px;
        self.over_3px += other.over_3px;
        self.d1_outliers += other.d1_outliers;
        self.non_finite += other.non_finite;
    }

    pub fn metrics(&self) -> StereoMetrics {
        StereoMetrics {
            epe: if self.pixels == 0 {
                0.0
            } else {
                self.sum_abs_error / self.pixels as f64
            },
            pep1: percent(self.over_1px, self.pixels),
            pep3: percent(self.over_3px, self.pixels),
            d1: percent(self.d1_outliers, self.pixels),
            pixels: self.pixels,
            non_finite_predictions: self.non_finite,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_errors() {
        // gt:   10    50    100   2     300 (beyond max, not counted)  20 (no gt)
        // pred: 10.5  53.5  104   6     0                              0
        // err:  0.5   3.5   4     4     -                              -
        // >1: 3 of 4, >3: 3 of 4, D1 (>3 and >5 %): 3.5 > 2.5 yes, 4 > 5 no, 4 > 0.1 yes -> 2 of 4
        let gt = [10.0, 50.0, 100.0, 2.0, 300.0, 20.0];
        let pred = [10.5, 53.5, 104.0, 6.0, 0.0, 0.0];
        let valid = [true, true, true, true, true, false];
        let mut acc = StereoAccumulator::default();
        acc.add_frame(&pred, &gt, &valid).unwrap();
        let m = acc.metrics();
        assert_eq!(m.pixels, 4);
        assert!((m.epe - 12.0 / 4.0).abs() < 1e-12);
        assert!((m.pep1 - 75.0).abs() < 1e-12);
        assert!((m.pep3 - 75.0).abs() < 1e-12);
        assert!((m.d1 - 50.0).abs() < 1e-12);
    }

    #[test]
    fn pooled_over_the_set_not_per_image() {
        // frame A: one pixel, error 4; frame B: three pixels, error 0. Pooled EPE = 1, not 2.
        let mut acc = StereoAccumulator::default();
        acc.add_frame(&[14.0], &[10.0], &[true]).unwrap();
        let mut b = StereoAccumulator::default();
        b.add_frame(&[5.0, 6.0, 7.0], &[5.0, 6.0, 7.0], &[true; 3])
            .unwrap();
        acc.merge(&b);
        assert!((acc.metrics().epe - 1.0).abs() < 1e-12);
        assert!((acc.metrics().pep3 - 25.0).abs() < 1e-12);
    }

    #[test]
    fn non_finite_predictions_are_worst_case_outliers() {
        let mut acc = StereoAccumulator::default();
        acc.add(f32::NAN, 10.0);
        let m = acc.metrics();
        assert_eq!(m.non_finite_predictions, 1);
        assert_eq!(m.epe, MAX_DISPARITY as f64);
        assert_eq!(m.pep3, 100.0);
    }

    #[test]
    fn mismatched_lengths_are_errors() {
        let mut acc = StereoAccumulator::default();
        assert_eq!(
            acc.add_frame(&[1.0], &[1.0, 2.0], &[true, true]),
            Err(Error::LengthMismatch {
                expected: 2,
                got: 1
            })
        );
        assert_eq!(acc.metrics().pixels, 0);
    }
}
