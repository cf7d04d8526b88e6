//! Middlebury (MiddEval3 style): scene folders holding `im0.png`, `im1.png` and optionally
//! `disp0GT.pfm` (`disp0.pfm` in the full 2014 scenes), with inf where there is no ground truth.

use super::DataError;
use super::files::{DisparityFile, Entry, FileSet};
use super::paths::{find_dirs, folder_id, optional, require};
use std::path::Path;

/// The Middlebury reader. Sample ids are the scene folder's path, e.g. `trainingQ/Adirondack`.
pub struct Middlebury;

impl Middlebury {
    /// Scans the root and the folders up to two levels below it (`trainingQ/Adirondack/`).
    pub fn open(root: &Path) -> Result<FileSet, DataError> {
        let mut entries = Vec::new();
        for scene in find_dirs(root, 2, &|d| d.join("im0.png").is_file())? {
            let disparity =
                optional(scene.join("disp0GT.pfm")).or_else(|| optional(scene.join("disp0.pfm")));
            entries.push(Entry {
                id: folder_id(root, &scene),
                left: scene.join("im0.png"),
                right: require(scene.join("im1.png"), "right image")?,
                disparity: disparity.map(DisparityFile::Pfm),
                labels: None,
            });
        }
        FileSet::new(root, entries, || {
            let r = root.display();
            format!(
                "no Middlebury scenes under {r}: expected {r}[/<set>]/<scene>/im0.png and im1.png"
            )
        })
    }
}
