//! Totals over the samples of a set: what `s3m-train data` prints to check a dataset copy.

use super::Sample;
use s3m_core::classes::{Class, IGNORE};
use std::collections::BTreeMap;
use std::fmt;

/// Sample count, image sizes, disparity coverage and range, and the label histogram of the
/// samples added so far.
#[derive(Debug, Clone)]
pub struct Summary {
    /// Names for label ids; `None` prints bare ids.
    pub classes: Option<&'static [Class]>,
    pub samples: usize,
    /// Number of samples per (width, height).
    pub sizes: BTreeMap<(u32, u32), usize>,
    pub disparity_samples: usize,
    /// Pixels of the samples with disparity, and how many of them have ground truth.
    pub disparity_pixels: u64,
    pub disparity_valid: u64,
    /// Smallest and largest valid disparity.
    pub disparity_range: Option<(f32, f32)>,
    pub label_samples: usize,
    /// Pixels per label id.
    pub histogram: Box<[u64; 256]>,
}

impl Summary {
    pub fn new(classes: Option<&'static [Class]>) -> Self {
        Summary {
            classes,
            samples: 0,
            sizes: BTreeMap::new(),
            disparity_samples: 0,
            disparity_pixels: 0,
            disparity_valid: 0,
            disparity_range: None,
            label_samples: 0,
            histogram: Box::new([0; 256]),
        }
    }

    pub fn add(&mut self, sample: &Sample) {
        self.samples += 1;
        *self.sizes.entry(sample.left.dimensions()).or_default() += 1;
        if let Some(d) = &sample.gt.disparity {
            self.disparity_samples += 1;
            self.disparity_pixels += d.values.len() as u64;
            for (&v, _) in d.values.iter().zip(&d.valid).filter(|(_, ok)| **ok) {
                self.disparity_valid += 1;
                let (lo, hi) = self.disparity_range.unwrap_or((v, v));
                self.disparity_range = Some((lo.min(v), hi.max(v)));
            }
        }
        if let Some(l) = &sample.gt.labels {
            self.label_samples += 1;
            for &id in &l.ids {
                self.histogram[id as usize] += 1;
            }
        }
    }

    fn class_name(&self, id: usize) -> Option<&'static str> {
        if id == IGNORE as usize {
            return Some("(ignore)");
        }
        self.classes.and_then(|c| c.get(id)).map(|c| c.name)
    }
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "samples     {}", self.samples)?;
        for ((w, h), n) in &self.sizes {
            writeln!(f, "image size  {w}x{h} in {n} of {} samples", self.samples)?;
        }
        write!(
            f,
            "disparity   {} of {} samples",
            self.disparity_samples, self.samples
        )?;
        if self.disparity_samples > 0 {
            let (valid, pixels) = (self.disparity_valid, self.disparity_pixels);
            write!(
                f,
                "; {valid} of {pixels} pixels valid ({:.2} %)",
                percent(valid, pixels)
            )?;
            if let Some((lo, hi)) = self.disparity_range {
                write!(f, "; range {lo:.3} to {hi:.3} px")?;
            }
        }
        writeln!(f)?;
        writeln!(
            f,
            "labels      {} of {} samples",
            self.label_samples, self.samples
        )?;
        if self.label_samples > 0 {
            let total: u64 = self.histogram.iter().sum();
            writeln!(
                f,
                "  {:>3}  {:<20} {:>12} {:>8}",
                "id", "class", "pixels", "%"
            )?;
            let class_count = self.classes.map_or(0, <[Class]>::len);
            for (id, &n) in self.histogram.iter().enumerate() {
                // Every class of the label space is listed (a missing class is worth seeing),
                // other ids only where they occur.
                if n == 0 && id >= class_count {
                    continue;
                }
                let name = self.class_name(id).unwrap_or(if self.classes.is_some() {
                    "(not a class)"
                } else {
                    ""
                });
                writeln!(
                    f,
                    "  {id:>3}  {name:<20} {n:>12} {:>8.2}",
                    percent(n, total)
                )?;
            }
        }
        Ok(())
    }
}

fn percent(part: u64, whole: u64) -> f64 {
    if whole == 0 {
        0.0
    } else {
        100.0 * part as f64 / whole as f64
    }
}
