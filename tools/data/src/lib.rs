//! The files s3m reads and writes on the host. Stereo datasets in their real on-disk formats:
//! vKITTI2, KITTI 2015/2012, FlyingThings3D, Middlebury and list files (this page); weight-file
//! headers ([`weights`]); results in KITTI's layout ([`results`]), pictures ([`pictures`]), and how all of it is
//! written ([`output`]: atomically, never over the inputs).
//!
//! [`open`] scans a dataset folder once into a fixed, sorted list of samples; [`StereoDataset`]
//! then decodes one sample (or only its ground truth) at a time. Ground truth is returned in
//! one convention for all datasets: positive disparity in pixels with a validity mask, and class
//! ids of the dataset's label space ([`Format::classes`]) with [`IGNORE`](s3m_core::classes::IGNORE)
//! for unlabelled pixels. Every error names the file and what is wrong with it.

mod error;
mod files;
mod flyingthings;
mod format;
mod image_file;
mod kitti;
mod list;
mod middlebury;
pub mod output;
mod paths;
mod pfm;
pub mod pictures;
pub mod results;
mod sample;
mod summary;
mod text;
mod vkitti2;
pub mod weights;

pub use error::DataError;
pub use files::FileSet;
pub use flyingthings::{FlyingThings3d, Pass};
pub use format::{Format, UnknownFormat};
pub use image_file::{
    decode_kitti_disparity, decode_png_u8_gray, image_size, read_kitti_disparity, read_png_u8_gray,
    read_png_u16, read_rgb,
};
pub use kitti::{DisparityMap, Kitti2012, Kitti2015, open_kitti2015_noc};
pub use list::ListFile;
pub use middlebury::Middlebury;
pub use pfm::{decode_pfm_disparity, pfm_bytes, read_pfm, read_pfm_disparity};
pub use sample::{Disparity, GroundTruth, Labels, Sample};
pub use summary::Summary;
pub use vkitti2::{
    DEFAULT_BASELINE_M, DEFAULT_FOCAL_PX, Vkitti2, decode_depth_disparity, decode_vkitti2_labels,
};

use std::path::Path;

/// A scanned dataset: samples `0..len()` in a fixed order. Indices out of range panic, as
/// slice indexing does.
pub trait StereoDataset: Send + Sync {
    /// Number of samples (never 0: [`open`] fails on an empty folder).
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Stable name of sample `i`, e.g. `000000_10`.
    fn id(&self, i: usize) -> &str;
    /// Decodes sample `i`: both images and all ground truth, checked to be the same size.
    fn sample(&self, i: usize) -> Result<Sample, DataError>;
    /// Decodes only the ground truth of sample `i` (for scoring; the images are not read, so
    /// the parts are checked against each other only).
    fn ground_truth(&self, i: usize) -> Result<GroundTruth, DataError>;
    /// The folder (or list file) the set was opened from.
    fn root(&self) -> &Path;
}

/// Opens the dataset of `format` at `root` (a list file's path for [`Format::List`]) with the
/// default options of its reader.
pub fn open(format: Format, root: &Path) -> Result<Box<dyn StereoDataset>, DataError> {
    Ok(match format {
        Format::Vkitti2 => Box::new(Vkitti2::open(root)?),
        Format::Kitti2015 => Box::new(Kitti2015::open(root)?),
        Format::Kitti2012 => Box::new(Kitti2012::open(root)?),
        Format::FlyingThings3d => Box::new(FlyingThings3d::open(root)?),
        Format::Middlebury => Box::new(Middlebury::open(root)?),
        Format::List => Box::new(ListFile::open(root)?),
    })
}
