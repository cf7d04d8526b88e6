//! SceneFlow FlyingThings3D: `frames_{cleanpass,finalpass}/<split>/<letter>/<seq>/{left,right}/<frame>.png`
//! with dense `disparity/<split>/<letter>/<seq>/left/<frame>.pfm`.

use super::DataError;
use super::files::{DisparityFile, Entry, FileSet};
use super::paths::{file_name, files_ending, find_dirs, folder_id, ground_truth, require, stem};
use std::path::Path;

/// Which rendering of the frames to read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pass {
    Clean,
    Final,
}

impl Pass {
    fn folder(self) -> &'static str {
        match self {
            Pass::Clean => "frames_cleanpass",
            Pass::Final => "frames_finalpass",
        }
    }
}

/// The FlyingThings3D reader. Sample ids are `TRAIN/A/0000/0006`.
pub struct FlyingThings3d;

impl FlyingThings3d {
    /// Reads the clean pass, or the final pass where only that is unpacked.
    pub fn open(root: &Path) -> Result<FileSet, DataError> {
        let pass = if root.join(Pass::Clean.folder()).is_dir() {
            Pass::Clean
        } else {
            Pass::Final
        };
        Self::open_with(root, pass)
    }

    pub fn open_with(root: &Path, pass: Pass) -> Result<FileSet, DataError> {
        let frames = root.join(pass.folder());
        let disparity = root.join("disparity");
        // Sequence folders are at <split>/<letter>/<seq>; a root with one split also works.
        let mut entries = Vec::new();
        if frames.is_dir() {
            for seq in find_dirs(&frames, 3, &|d| d.join("left").is_dir())? {
                let rel = seq.strip_prefix(&frames).unwrap_or(&seq);
                let seq_id = folder_id(&frames, &seq);
                let seq_disparity = disparity.join(rel).join("left");
                let has_disparity = seq_disparity.is_dir();
                for left in files_ending(&seq.join("left"), ".png")? {
                    let frame = stem(&left);
                    let pfm = seq_disparity.join(format!("{frame}.pfm"));
                    entries.push(Entry {
                        id: format!("{seq_id}/{frame}"),
                        right: require(seq.join("right").join(file_name(&left)), "right image")?,
                        disparity: ground_truth(has_disparity, pfm, "disparity (ground truth)")?
                            .map(DisparityFile::Pfm),
                        labels: None,
                        left,
                    });
                }
            }
        }
        FileSet::new(root, entries, || {
            let (r, f) = (root.display(), pass.folder());
            format!(
                "no FlyingThings3D pairs under {r}: expected {r}/{f}/<split>/<letter>/<seq>/left/*.png"
            )
        })
    }
}
