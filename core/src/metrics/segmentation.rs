//! Segmentation metrics from one confusion matrix over the whole set (decision 14).
//!
//! Rows are ground truth, columns prediction; ground-truth pixels labelled [`IGNORE`] (or any
//! id outside the label space) are excluded. A prediction outside the label space is kept in
//! an extra column: it counts against its ground-truth class (a miss) but for no class.
//!
//! With n_c the ground-truth support of class c and p_c its predicted count:
//! Acc = Σ M_cc / Σ M; mAcc = mean of M_cc / n_c over classes with n_c > 0; mIoU = mean of
//! M_cc / (n_c + p_c − M_cc) over classes with n_c + p_c > 0; fwIoU = Σ (n_c / Σ M) IoU_c.
//! Precision, recall and F1 are reported twice: support-weighted (what the paper's numbers
//! imply) and macro over the mIoU classes. Support-weighted recall over one global matrix
//! equals Acc by construction.

use super::{check_len, percent};
use crate::Error;
use crate::classes::IGNORE;

/// Largest label space the fixed-size matrix holds.
pub const MAX_CLASSES: usize = 64;

/// One confusion matrix over a set; its storage is fixed (no allocation).
#[derive(Clone, PartialEq, Eq)]
pub struct ConfusionMatrix {
    classes: usize,
    /// `counts[gt][pred]`; column `classes` holds predictions outside the label space.
    counts: [[u64; MAX_CLASSES + 1]; MAX_CLASSES],
}

/// The segmentation table of one evaluation set; rates in percent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentationMetrics {
    pub acc: f64,
    pub macc: f64,
    pub miou: f64,
    pub fwiou: f64,
    pub precision_weighted: f64,
    pub recall_weighted: f64,
    pub f1_weighted: f64,
    pub precision_macro: f64,
    pub recall_macro: f64,
    pub f1_macro: f64,
    /// Ground-truth pixels counted.
    pub pixels: u64,
}

impl core::fmt::Debug for ConfusionMatrix {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ConfusionMatrix")
            .field("classes", &self.classes)
            .finish_non_exhaustive()
    }
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

impl ConfusionMatrix {
    pub fn new(classes: usize) -> Result<Self, Error> {
        if classes == 0 {
            return Err(Error::NoClasses);
        }
        if classes > MAX_CLASSES {
            return Err(Error::TooManyClasses {
                classes,
                max: MAX_CLASSES,
            });
        }
        Ok(Self {
            classes,
            counts: [[0; MAX_CLASSES + 1]; MAX_CLASSES],
        })
    }

    pub fn classes(&self) -> usize {
        self.classes
    }

    /// Adds one pixel.
    pub fn add(&mut self, gt: u8, pred: u8) {
        let (g, p) = (gt as usize, pred as usize);
        if gt == IGNORE || g >= self.classes {
            return;
        }
        if let Some(n) = self
            .counts
            .get_mut(g)
            .and_then(|r| r.get_mut(p.min(self.classes)))
        {
            *n += 1;
        }
    }

    /// Adds a frame of ground-truth and predicted label ids.
    pub fn add_frame(&mut self, gt: &[u8], pred: &[u8]) -> Result<(), Error> {
        check_len(gt.len(), pred.len())?;
        for (&g, &p) in gt.iter().zip(pred) {
            self.add(g, p);
        }
        Ok(())
    }

    /// Pools another matrix of the same label space into this one.
    pub fn merge(&mut self, other: &Self) -> Result<(), Error> {
        check_len(self.classes, other.classes)?;
        for (row, other_row) in self.counts.iter_mut().zip(other.counts.iter()) {
            for (a, b) in row.iter_mut().zip(other_row) {
                *a += b;
            }
        }
        Ok(())
    }

    /// `M[gt][pred]`; `pred == classes()` reads the out-of-space column.
    pub fn count(&self, gt: usize, pred: usize) -> u64 {
        self.counts
            .get(gt)
            .and_then(|r| r.get(pred))
            .copied()
            .unwrap_or(0)
    }

    /// Ground-truth support n_c.
    pub fn support(&self, c: usize) -> u64 {
        self.counts
            .get(c)
            .and_then(|r| r.get(..=self.classes))
            .map_or(0, |r| r.iter().sum())
    }

    /// Predicted count p_c.
    pub fn predicted(&self, c: usize) -> u64 {
        self.counts
            .iter()
            .take(self.classes)
            .map(|r| r.get(c).copied().unwrap_or(0))
            .sum()
    }

    pub fn total(&self) -> u64 {
        (0..self.classes).map(|c| self.support(c)).sum()
    }

    /// IoU of class c, `None` when the class is neither in the ground truth nor predicted.
    pub fn iou(&self, c: usize) -> Option<f64> {
        let (tp, n, p) = (self.count(c, c), self.support(c), self.predicted(c));
        (n + p > 0).then(|| ratio(tp, n + p - tp))
    }

    pub fn metrics(&self) -> SegmentationMetrics {
        let total = self.total();
        let (mut correct, mut acc_sum, mut acc_n, mut iou_sum, mut iou_n, mut fw) =
            (0u64, 0.0, 0u32, 0.0, 0u32, 0.0);
        let (mut pw, mut rw, mut fw1, mut pm, mut rm, mut fm) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for c in 0..self.classes {
            let (tp, n, p) = (self.count(c, c), self.support(c), self.predicted(c));
            correct += tp;
            if n > 0 {
                acc_sum += ratio(tp, n);
                acc_n += 1;
            }
            let Some(iou) = self.iou(c) else { continue };
            iou_sum += iou;
            iou_n += 1;
            let weight = ratio(n, total);
            fw += weight * iou;
            let (precision, recall) = (ratio(tp, p), ratio(tp, n));
            let f1 = if precision + recall > 0.0 {
                2.0 * precision * recall / (precision + recall)
            } else {
                0.0
            };
            pw += weight * precision;
            rw += weight * recall;
            fw1 += weight * f1;
            pm += precision;
            rm += recall;
            fm += f1;
        }
        let mean = |s: f64, k: u32| if k == 0 { 0.0 } else { 100.0 * s / k as f64 };
        SegmentationMetrics {
            acc: percent(correct, total),
            macc: mean(acc_sum, acc_n),
            miou: mean(iou_sum, iou_n),
            fwiou: 100.0 * fw,
            precision_weighted: 100.0 * pw,
            recall_weighted: 100.0 * rw,
            f1_weighted: 100.0 * fw1,
            precision_macro: mean(pm, iou_n),
            recall_macro: mean(rm, iou_n),
            f1_macro: mean(fm, iou_n),
            pixels: total,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-9, "{a} != {b}");
    }

    /// Three classes; the hand-computed matrix (rows gt, columns pred) is
    ///   gt0: [3, 1, 0]   n0 = 4
    ///   gt1: [0, 2, 2]   n1 = 4
    ///   gt2: [0, 0, 0]   n2 = 0, but predicted twice
    /// p = [3, 3, 2]; plus one ignore pixel that must not count.
    fn example() -> ConfusionMatrix {
        let gt = [0, 0, 0, 0, 1, 1, 1, 1, IGNORE];
        let pred = [0, 0, 0, 1, 1, 1, 2, 2, 0];
        let mut m = ConfusionMatrix::new(3).unwrap();
        m.add_frame(&gt, &pred).unwrap();
        m
    }

    #[test]
    fn hand_computed_confusion_matrix() {
        let m = example();
        assert_eq!(m.count(0, 0), 3);
        assert_eq!(m.count(0, 1), 1);
        assert_eq!(m.count(1, 2), 2);
        assert_eq!(m.total(), 8);
        let s = m.metrics();
        close(s.acc, 100.0 * 5.0 / 8.0);
        // mAcc over classes with support: (3/4 + 2/4) / 2
        close(s.macc, 100.0 * (0.75 + 0.5) / 2.0);
        // IoU0 = 3/(4+3-3) = 3/4, IoU1 = 2/(4+3-2) = 2/5, IoU2 = 0/(0+2-0) = 0
        close(s.miou, 100.0 * (0.75 + 0.4 + 0.0) / 3.0);
        close(s.fwiou, 100.0 * (0.5 * 0.75 + 0.5 * 0.4));
        // precision 3/3, 2/3, 0; recall 3/4, 2/4, 0; F1 6/7, 4/7, 0
        close(s.precision_weighted, 100.0 * (0.5 * 1.0 + 0.5 * 2.0 / 3.0));
        close(s.recall_weighted, s.acc); // equal by construction over one global matrix
        close(s.f1_weighted, 100.0 * (0.5 * 6.0 / 7.0 + 0.5 * 4.0 / 7.0));
        close(s.precision_macro, 100.0 * (1.0 + 2.0 / 3.0) / 3.0);
        close(s.recall_macro, 100.0 * (0.75 + 0.5) / 3.0);
        close(s.f1_macro, 100.0 * (6.0 / 7.0 + 4.0 / 7.0) / 3.0);
    }

    #[test]
    fn out_of_space_predictions_are_misses() {
        let mut m = ConfusionMatrix::new(2).unwrap();
        m.add_frame(&[0, 0, 1, 7], &[0, 200, 1, 1]).unwrap(); // gt 7 is outside: skipped
        assert_eq!(m.total(), 3);
        assert_eq!(m.count(0, 2), 1);
        assert_eq!(m.predicted(0), 1);
        let s = m.metrics();
        close(s.acc, 100.0 * 2.0 / 3.0);
        close(s.miou, 100.0 * (0.5 + 1.0) / 2.0);
    }

    #[test]
    fn merge_equals_one_pass() {
        let mut a = ConfusionMatrix::new(3).unwrap();
        a.add_frame(&[0, 0, 0, 0], &[0, 0, 0, 1]).unwrap();
        let mut b = ConfusionMatrix::new(3).unwrap();
        b.add_frame(&[1, 1, 1, 1, IGNORE], &[1, 1, 2, 2, 0])
            .unwrap();
        a.merge(&b).unwrap();
        assert_eq!(a, example());
        assert!(a.merge(&ConfusionMatrix::new(2).unwrap()).is_err());
    }

    #[test]
    fn bad_label_spaces_are_errors() {
        assert_eq!(ConfusionMatrix::new(0).unwrap_err(), Error::NoClasses);
        assert!(matches!(
            ConfusionMatrix::new(65),
            Err(Error::TooManyClasses { .. })
        ));
        let mut m = ConfusionMatrix::new(3).unwrap();
        assert!(m.add_frame(&[0], &[0, 1]).is_err());
    }
}
