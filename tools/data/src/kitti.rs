//! KITTI Stereo 2015 (with KITTI Semantics labels for the same frames) and KITTI Stereo 2012.
//!
//! Only the `_10` frames are pairs with ground truth (`_11` is the next frame, for flow). The
//! root is the folder holding the image folders, or its parent holding `training/`.

use super::files::{DisparityFile, Entry, FileSet, LabelFile};
use super::paths::{file_name, files_ending, ground_truth, require, stem};
use super::{DataError, StereoDataset};
use std::path::Path;

/// Which of KITTI's disparity maps is the ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DisparityMap {
    /// All pixels with LiDAR ground truth (`disp_occ_0`, `disp_occ`): the benchmark's default.
    #[default]
    Occ,
    /// Only pixels visible in both views (`disp_noc_0`, `disp_noc`).
    Noc,
}

/// The KITTI Stereo 2015 reader; semantic labels are read from `semantic/` when present.
pub struct Kitti2015;

/// The KITTI Stereo 2012 reader (no semantics).
pub struct Kitti2012;

impl Kitti2015 {
    pub fn open(root: &Path) -> Result<FileSet, DataError> {
        Self::open_with(root, DisparityMap::Occ)
    }

    pub fn open_with(root: &Path, map: DisparityMap) -> Result<FileSet, DataError> {
        scan(&KITTI2015, root, map)
    }
}

impl Kitti2012 {
    pub fn open(root: &Path) -> Result<FileSet, DataError> {
        Self::open_with(root, DisparityMap::Occ)
    }

    pub fn open_with(root: &Path, map: DisparityMap) -> Result<FileSet, DataError> {
        scan(&KITTI2012, root, map)
    }
}

/// KITTI 2015 with the non-occluded disparity maps.
pub fn open_kitti2015_noc(root: &Path) -> Result<Box<dyn StereoDataset>, DataError> {
    Ok(Box::new(Kitti2015::open_with(root, DisparityMap::Noc)?))
}

/// Folder names of a KITTI stereo benchmark.
struct Layout {
    name: &'static str,
    left: &'static str,
    right: &'static str,
    occ: &'static str,
    noc: &'static str,
    semantic: Option<&'static str>,
}

const KITTI2015: Layout = Layout {
    name: "KITTI 2015",
    left: "image_2",
    right: "image_3",
    occ: "disp_occ_0",
    noc: "disp_noc_0",
    semantic: Some("semantic"),
};

const KITTI2012: Layout = Layout {
    name: "KITTI 2012",
    left: "colored_0",
    right: "colored_1",
    occ: "disp_occ",
    noc: "disp_noc",
    semantic: None,
};

fn scan(layout: &Layout, root: &Path, map: DisparityMap) -> Result<FileSet, DataError> {
    let empty = || {
        let (r, left) = (root.display(), layout.left);
        format!(
            "no {} pairs under {r}: expected {r}/{left}/*_10.png or {r}/training/{left}/*_10.png",
            layout.name
        )
    };
    let Some(base) = [root.to_path_buf(), root.join("training")]
        .into_iter()
        .find(|b| b.join(layout.left).is_dir())
    else {
        return Err(DataError::Empty {
            path: root.into(),
            message: empty(),
        });
    };
    let lefts = files_ending(&base.join(layout.left), "_10.png")?;
    let right_dir = base.join(layout.right);
    if !lefts.is_empty() && !right_dir.is_dir() {
        let message = format!(
            "no {} pairs under {}: {} is missing, so there are left images only (as in a KITTI semantics folder)",
            layout.name,
            root.display(),
            right_dir.display()
        );
        return Err(DataError::Empty {
            path: root.into(),
            message,
        });
    }
    let disp_dir = base.join(match map {
        DisparityMap::Occ => layout.occ,
        DisparityMap::Noc => layout.noc,
    });
    let sem_dir = layout.semantic.map(|s| base.join(s));
    let has_sem = sem_dir.as_ref().is_some_and(|d| d.is_dir());
    let mut entries = Vec::with_capacity(lefts.len());
    for left in lefts {
        let name = file_name(&left);
        let right = require(right_dir.join(&name), "right image")?;
        let disparity = ground_truth(
            disp_dir.is_dir(),
            disp_dir.join(&name),
            "ground-truth disparity",
        )?;
        let labels = match &sem_dir {
            Some(d) => ground_truth(has_sem, d.join(&name), "ground-truth labels")?,
            None => None,
        };
        entries.push(Entry {
            id: stem(&left),
            right,
            disparity: disparity.map(DisparityFile::Kitti),
            labels: labels.map(LabelFile::Cityscapes),
            left,
        });
    }
    FileSet::new(root, entries, empty)
}
