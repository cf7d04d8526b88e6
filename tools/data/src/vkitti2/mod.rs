//! Virtual KITTI 2: `SceneXX/<variation>/frames/{rgb,depth,classSegmentation}/Camera_{0,1}/`
//! with the text ground truth (`colors.txt`, `intrinsic.txt`, `extrinsic.txt`) next to `frames/`.
//!
//! The root may be the dataset folder, one scene or one variation. Depth and class maps are
//! optional per frame (only camera 0's are read: the left view). Folder names are matched
//! ignoring case, as copies of the dataset differ.

mod colors;
mod depth;

pub(crate) use colors::ColorTable;
pub use colors::decode_vkitti2_labels;
pub(crate) use depth::read_depth_disparity;
pub use depth::{DEFAULT_BASELINE_M, DEFAULT_FOCAL_PX, decode_depth_disparity};

use super::DataError;
use super::files::{DisparityFile, Entry, FileSet, LabelFile};
use super::paths::{child_ci, file_name, files_ending, find_dirs, require, stem};
use std::path::Path;
use std::sync::Arc;

/// The vKITTI2 reader.
pub struct Vkitti2;

impl Vkitti2 {
    /// Scans every variation folder at or up to two levels below `root`. Sample ids are
    /// `Scene01/clone/00000`.
    pub fn open(root: &Path) -> Result<FileSet, DataError> {
        let is_variation = |d: &Path| child_ci(d, "frames").is_some_and(|f| f.is_dir());
        let default_colors = Arc::new(ColorTable::vkitti2());
        let mut entries = Vec::new();
        for dir in find_dirs(root, 2, &is_variation)? {
            scan_variation(&dir, &default_colors, &mut entries)?;
        }
        FileSet::new(root, entries, || {
            let r = root.display();
            format!(
                "no vKITTI2 pairs under {r}: expected {r}[/SceneXX[/<variation>]]/frames/rgb/Camera_0/rgb_*.jpg"
            )
        })
    }
}

fn scan_variation(
    dir: &Path,
    default_colors: &Arc<ColorTable>,
    entries: &mut Vec<Entry>,
) -> Result<(), DataError> {
    let Some(frames) = child_ci(dir, "frames") else {
        return Ok(());
    };
    let camera = |modality: &str, camera: &str| {
        child_ci(&frames, modality).and_then(|m| child_ci(&m, camera))
    };
    let Some(left_dir) = camera("rgb", "Camera_0") else {
        return Ok(()); // e.g. only the depth tarball unpacked here
    };
    let right_dir = camera("rgb", "Camera_1").unwrap_or_else(|| frames.join("rgb/Camera_1"));
    let depth = match camera("depth", "Camera_0") {
        Some(d) => Some((d, depth::focal_baseline_cm(dir)?)),
        None => None,
    };
    let classes = match camera("classSegmentation", "Camera_0") {
        Some(c) => Some((c, colors(dir, default_colors)?)),
        None => None,
    };
    // The id names the scene and variation even when the root is the variation folder itself.
    let abs = std::fs::canonicalize(dir).map_err(|e| DataError::io(dir, e))?;
    let scene_variation = format!(
        "{}/{}",
        abs.parent().map(file_name).unwrap_or_default(),
        file_name(&abs)
    );
    for left in files_ending(&left_dir, ".jpg")? {
        let Some(frame) = stem(&left).strip_prefix("rgb_").map(str::to_string) else {
            continue;
        };
        let right = require(right_dir.join(file_name(&left)), "right image (Camera_1)")?;
        let disparity = match &depth {
            Some((d, fb)) => Some(DisparityFile::Vkitti2Depth {
                path: require(d.join(format!("depth_{frame}.png")), "depth (ground truth)")?,
                focal_baseline_cm: *fb,
            }),
            None => None,
        };
        let labels = match &classes {
            Some((c, table)) => Some(LabelFile::Vkitti2Colors {
                path: require(
                    c.join(format!("classgt_{frame}.png")),
                    "class labels (ground truth)",
                )?,
                table: table.clone(),
            }),
            None => None,
        };
        entries.push(Entry {
            id: format!("{scene_variation}/{frame}"),
            left,
            right,
            disparity,
            labels,
        });
    }
    Ok(())
}

/// The variation's `colors.txt`, or the documented table when there is none.
fn colors(dir: &Path, default: &Arc<ColorTable>) -> Result<Arc<ColorTable>, DataError> {
    match child_ci(dir, "colors.txt") {
        Some(path) => Ok(Arc::new(ColorTable::read(&path)?)),
        None => Ok(default.clone()),
    }
}
