//! Folder scanning shared by the dataset layouts: sorted listings (so sample order is
//! deterministic), case-insensitive names and the checks that a sample's files exist.

use super::DataError;
use std::path::{Path, PathBuf};

/// The entries of `dir`, sorted by name.
pub(crate) fn list_dir(dir: &Path) -> Result<Vec<PathBuf>, DataError> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| DataError::io(dir, e))? {
        out.push(entry.map_err(|e| DataError::io(dir, e))?.path());
    }
    out.sort();
    Ok(out)
}

/// The files in `dir` whose name ends with `suffix` (ASCII case-insensitively), sorted.
pub(crate) fn files_ending(dir: &Path, suffix: &str) -> Result<Vec<PathBuf>, DataError> {
    let suffix = suffix.to_ascii_lowercase();
    let mut files = list_dir(dir)?;
    files.retain(|p| p.is_file() && file_name(p).to_ascii_lowercase().ends_with(&suffix));
    Ok(files)
}

/// `dir/name`, or the entry of `dir` whose name equals `name` ignoring ASCII case (copies of
/// vKITTI2 differ in capitalisation); `None` when neither exists.
pub(crate) fn child_ci(dir: &Path, name: &str) -> Option<PathBuf> {
    let exact = dir.join(name);
    if exact.exists() {
        return Some(exact);
    }
    list_dir(dir)
        .ok()?
        .into_iter()
        .find(|p| file_name(p).eq_ignore_ascii_case(name))
}

/// `path` when it is a file, else a [`DataError::Missing`] saying what it should have been.
pub(crate) fn require(path: PathBuf, what: &'static str) -> Result<PathBuf, DataError> {
    if path.is_file() {
        Ok(path)
    } else {
        Err(DataError::Missing { path, what })
    }
}

/// `path` when it is a file (optional ground truth, e.g. Middlebury's test scenes have none).
pub(crate) fn optional(path: PathBuf) -> Option<PathBuf> {
    path.is_file().then_some(path)
}

/// A frame's ground-truth file in a folder of them: `None` when the folder (`present`) is not
/// there, the file when it is, and [`DataError::Missing`] when the folder lacks this frame's
/// file. A set with ground truth for some frames only would be scored over those alone while
/// reporting all of them.
pub(crate) fn ground_truth(
    present: bool,
    path: PathBuf,
    what: &'static str,
) -> Result<Option<PathBuf>, DataError> {
    present.then(|| require(path, what)).transpose()
}

/// The folders at depth 0 to `max_depth` under `root` (root itself is depth 0) for which
/// `is_match` holds, in sorted order; a match is not searched further.
pub(crate) fn find_dirs(
    root: &Path,
    max_depth: usize,
    is_match: &dyn Fn(&Path) -> bool,
) -> Result<Vec<PathBuf>, DataError> {
    if is_match(root) {
        return Ok(vec![root.to_path_buf()]);
    }
    let mut found = Vec::new();
    if max_depth > 0 && root.is_dir() {
        for dir in list_dir(root)?.into_iter().filter(|p| p.is_dir()) {
            found.extend(find_dirs(&dir, max_depth - 1, is_match)?);
        }
    }
    Ok(found)
}

/// Id of a sample folder: its path below `root` with `/` separators, or its own name when it
/// is `root` itself.
pub(crate) fn folder_id(root: &Path, dir: &Path) -> String {
    match dir.strip_prefix(root) {
        Ok(rel) if !rel.as_os_str().is_empty() => rel
            .iter()
            .map(|c| c.to_string_lossy())
            .collect::<Vec<_>>()
            .join("/"),
        _ => own_name(dir),
    }
}

/// The last component of the absolute form of `dir` (so `.` names the current folder).
pub(crate) fn own_name(dir: &Path) -> String {
    let abs = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    file_name(&abs)
}

/// The file name of `path` as text (lossy for non-UTF-8 names).
pub(crate) fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The file name without its extension.
pub(crate) fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}
