//! The dataset every layout scans into: per sample, its files and how to decode them. Sizes
//! are checked here, once for all layouts.

use super::vkitti2::{ColorTable, read_depth_disparity};
use super::{
    DataError, Disparity, GroundTruth, Labels, Sample, StereoDataset, image_size,
    read_kitti_disparity, read_pfm_disparity, read_png_u8_gray, read_rgb,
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
        check_size(&e.right, left.dimensions(), right.dimensions())?;
        let gt = read_ground_truth(e, left.dimensions())?;
        Ok(Sample {
            id: e.id.clone(),
            left,
            right,
            gt,
        })
    }

    fn ground_truth(&self, i: usize) -> Result<GroundTruth, DataError> {
        // The left image's header sets the size, so a wrong-sized map is the one blamed.
        let e = &self.entries[i];
        read_ground_truth(e, image_size(&e.left)?)
    }

    fn root(&self) -> &Path {
        &self.root
    }
}

/// Reads the ground truth of `e`, checking every part against `size` (the left image's).
fn read_ground_truth(e: &Entry, size: (u32, u32)) -> Result<GroundTruth, DataError> {
    let disparity = match &e.disparity {
        Some(file) => {
            let d = file.read()?;
            check_size(file.path(), size, (d.width, d.height))?;
            Some(d)
        }
        None => None,
    };
    let labels = match &e.labels {
        Some(file) => {
            let l = file.read()?;
            check_size(file.path(), size, (l.width, l.height))?;
            Some(l)
        }
        None => None,
    };
    Ok(GroundTruth { disparity, labels })
}

/// Checks the size `found` of the file at `path` against the left image's.
fn check_size(path: &Path, expected: (u32, u32), found: (u32, u32)) -> Result<(), DataError> {
    if expected == found {
        Ok(())
    } else {
        Err(DataError::SizeMismatch {
            path: path.into(),
            expected,
            found,
        })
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
