//! The dataset every layout scans into: per sample, its files and how to decode them. Sizes
//! are checked here, once for all layouts.

use super::vkitti2::{ColorTable, read_depth_disparity};
use super::{
    DataError, Disparity, GroundTruth, Labels, Sample, StereoDataset, read_kitti_disparity,
    read_pfm_disparity, read_png_u8_gray, read_rgb,
};
use s3m_core::classes::cityscapes_train_id;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A scanned dataset: the files of each sample, in a fixed order. Files are decoded only when a
/// sample is asked for.
#[derive(Debug)]
pub struct FileSet {
    root: PathBuf,
    entries: Vec<Entry>,
}

/// The files of one sample.
#[derive(Debug)]
pub(crate) struct Entry {
    pub id: String,
    pub left: PathBuf,
    pub right: PathBuf,
    pub disparity: Option<DisparityFile>,
    pub labels: Option<LabelFile>,
}

/// A disparity ground-truth file and its encoding.
#[derive(Debug)]
pub(crate) enum DisparityFile {
    /// KITTI: uint16 PNG of disparity·256.
    Kitti(PathBuf),
    /// Float disparity (FlyingThings3D, Middlebury).
    Pfm(PathBuf),
    /// vKITTI2 depth in centimetres; disparity = `focal_baseline_cm` / depth.
    Vkitti2Depth {
        path: PathBuf,
        focal_baseline_cm: f32,
    },
}

/// A semantic ground-truth file and its encoding.
#[derive(Debug)]
pub(crate) enum LabelFile {
    /// 8-bit gray class ids, used as they are.
    Ids(PathBuf),
    /// 8-bit gray Cityscapes label ids, mapped to the 19 train ids.
    Cityscapes(PathBuf),
    /// vKITTI2 RGB colour-coded classes.
    Vkitti2Colors {
        path: PathBuf,
        table: Arc<ColorTable>,
    },
}

impl FileSet {
    /// A set of `entries`, or [`DataError::Empty`] with `empty_message` when there are none.
    pub(crate) fn new(
        root: &Path,
        entries: Vec<Entry>,
        empty_message: impl FnOnce() -> String,
    ) -> Result<Self, DataError> {
        if entries.is_empty() {
            return Err(DataError::Empty {
                path: root.into(),
                message: empty_message(),
            });
        }
        Ok(FileSet {
            root: root.into(),
            entries,
        })
    }
}

impl StereoDataset for FileSet {
    fn len(&self) -> usize {
        self.entries.len()
    }

    fn id(&self, i: usize) -> &str {
        &self.entries[i].id
    }

    fn sample(&self, i: usize) -> Result<Sample, DataError> {
        let e = &self.entries[i];
        let left = read_rgb(&e.left)?;
        let right = read_rgb(&e.right)?;
        let mut size = Some(left.dimensions());
        check_size(&e.right, &mut size, right.dimensions())?;
        let gt = read_ground_truth(e, size)?;
        Ok(Sample {
            id: e.id.clone(),
            left,
            right,
            gt,
        })
    }

    fn ground_truth(&self, i: usize) -> Result<GroundTruth, DataError> {
        read_ground_truth(&self.entries[i], None)
    }

    fn root(&self) -> &Path {
        &self.root
    }
}

/// Reads the ground truth of `e`, checking every part against `size` (the left image's), or
/// against each other when the images are not read.
fn read_ground_truth(e: &Entry, mut size: Option<(u32, u32)>) -> Result<GroundTruth, DataError> {
    let disparity = match &e.disparity {
        Some(file) => {
            let d = file.read()?;
            check_size(file.path(), &mut size, (d.width, d.height))?;
            Some(d)
        }
        None => None,
    };
    let labels = match &e.labels {
        Some(file) => {
            let l = file.read()?;
            check_size(file.path(), &mut size, (l.width, l.height))?;
            Some(l)
        }
        None => None,
    };
    Ok(GroundTruth { disparity, labels })
}

/// Checks `found` against `expected`, or makes it the expectation when there is none yet.
fn check_size(
    path: &Path,
    expected: &mut Option<(u32, u32)>,
    found: (u32, u32),
) -> Result<(), DataError> {
    match *expected {
        Some(e) if e != found => Err(DataError::SizeMismatch {
            path: path.into(),
            expected: e,
            found,
        }),
        Some(_) => Ok(()),
        None => {
            *expected = Some(found);
            Ok(())
        }
    }
}

impl DisparityFile {
    fn path(&self) -> &Path {
        match self {
            DisparityFile::Kitti(p)
            | DisparityFile::Pfm(p)
            | DisparityFile::Vkitti2Depth { path: p, .. } => p,
        }
    }

    fn read(&self) -> Result<Disparity, DataError> {
        match self {
            DisparityFile::Kitti(p) => read_kitti_disparity(p),
            DisparityFile::Pfm(p) => read_pfm_disparity(p),
            DisparityFile::Vkitti2Depth {
                path,
                focal_baseline_cm,
            } => read_depth_disparity(path, *focal_baseline_cm),
        }
    }
}

impl LabelFile {
    fn path(&self) -> &Path {
        match self {
            LabelFile::Ids(p)
            | LabelFile::Cityscapes(p)
            | LabelFile::Vkitti2Colors { path: p, .. } => p,
        }
    }

    fn read(&self) -> Result<Labels, DataError> {
        let gray = |p: &Path, map: fn(u8) -> u8| {
            let (width, height, mut ids) = read_png_u8_gray(p)?;
            ids.iter_mut().for_each(|id| *id = map(*id));
            Ok(Labels { width, height, ids })
        };
        match self {
            LabelFile::Ids(p) => gray(p, |id| id),
            LabelFile::Cityscapes(p) => gray(p, cityscapes_train_id),
            LabelFile::Vkitti2Colors { path, table } => table.read_labels(path),
        }
    }
}
