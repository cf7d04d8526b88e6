//! What a reader returns: a rectified stereo pair and whatever ground truth the dataset has.

/// A disparity map of the left view: positive disparity in pixels, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Disparity {
    pub width: u32,
    pub height: u32,
    /// Disparity per pixel; 0.0 where `valid` is false.
    pub values: Vec<f32>,
    /// Whether the pixel has ground truth (sparse maps such as KITTI's have many without).
    pub valid: Vec<bool>,
}

impl Disparity {
    /// Builds a map from one `Option` per pixel (`None` = no ground truth).
    pub(crate) fn from_pixels(
        width: u32,
        height: u32,
        pixels: impl Iterator<Item = Option<f32>>,
    ) -> Self {
        let (values, valid) = pixels.map(|d| (d.unwrap_or(0.0), d.is_some())).unzip();
        Disparity {
            width,
            height,
            values,
            valid,
        }
    }

    /// Disparity at (x, y), `None` where there is no ground truth or outside the map.
    pub fn get(&self, x: u32, y: u32) -> Option<f32> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let k = y as usize * self.width as usize + x as usize;
        self.valid[k].then(|| self.values[k])
    }

    /// Number of pixels with ground truth.
    pub fn valid_count(&self) -> usize {
        self.valid.iter().filter(|&&v| v).count()
    }
}

/// Per-pixel class ids in the dataset's label space; [`IGNORE`](s3m_core::classes::IGNORE) = no label.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Labels {
    pub width: u32,
    pub height: u32,
    pub ids: Vec<u8>,
}

/// The ground truth of one sample; each part is optional because datasets (and single frames
/// of them) ship only some of it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GroundTruth {
    pub disparity: Option<Disparity>,
    pub labels: Option<Labels>,
}

/// One rectified stereo pair with its ground truth; all parts have the same size.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Stable name of the sample within its set, e.g. `000000_10` or `Scene01/clone/00000`.
    pub id: String,
    pub left: image::RgbImage,
    pub right: image::RgbImage,
    pub gt: GroundTruth,
}
