//! The paper-style tables, as `Display` (no allocation), shared by every command that prints
//! metrics (`s3m score`, `s3m eval`, `s3m-train eval`).

use super::{ConfusionMatrix, SegmentationMetrics, StereoMetrics};
use crate::classes::Class;
use core::fmt;

impl fmt::Display for StereoMetrics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "stereo ({} GT pixels)", self.pixels)?;
        writeln!(f, "  EPE     {:>8.4} px", self.epe)?;
        writeln!(f, "  PEP>1   {:>8.3} %", self.pep1)?;
        writeln!(f, "  PEP>3   {:>8.3} %", self.pep3)?;
        write!(f, "  D1-all  {:>8.3} %  (>3 px and >5 %)", self.d1)?;
        if self.non_finite_predictions > 0 {
            write!(
                f,
                "\n  warning: {} non-finite predictions counted as outliers",
                self.non_finite_predictions
            )?;
        }
        Ok(())
    }
}

impl fmt::Display for SegmentationMetrics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "segmentation ({} GT pixels)", self.pixels)?;
        writeln!(f, "  Acc     {:>8.3} %", self.acc)?;
        writeln!(f, "  mAcc    {:>8.3} %", self.macc)?;
        writeln!(f, "  mIoU    {:>8.3} %", self.miou)?;
        writeln!(f, "  fwIoU   {:>8.3} %", self.fwiou)?;
        writeln!(f, "                weighted   macro")?;
        writeln!(
            f,
            "  Pre     {:>8.3} % {:>8.3} %",
            self.precision_weighted, self.precision_macro
        )?;
        writeln!(
            f,
            "  Rec     {:>8.3} % {:>8.3} %",
            self.recall_weighted, self.recall_macro
        )?;
        writeln!(
            f,
            "  F1      {:>8.3} % {:>8.3} %",
            self.f1_weighted, self.f1_macro
        )?;
        write!(
            f,
            "  (weighted = by GT support; weighted Rec over one global matrix equals Acc)"
        )
    }
}

/// Per-class IoU of a confusion matrix, with the class names of its label space.
pub struct ClassIou<'a> {
    pub matrix: &'a ConfusionMatrix,
    pub classes: &'a [Class],
}

impl fmt::Display for ClassIou<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "per-class IoU")?;
        for c in 0..self.matrix.classes() {
            let name = self.classes.get(c).map_or("?", |k| k.name);
            match self.matrix.iou(c) {
                Some(iou) => write!(f, "\n  {name:<16} {:>8.3} %", 100.0 * iou)?,
                None => write!(f, "\n  {name:<16}      n/a  (absent)")?,
            }
        }
        Ok(())
    }
}
