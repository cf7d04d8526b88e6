//! List files: one sample per line, `left right [disparity] [labels]`.
//!
//! Fields are separated by commas and/or whitespace (so paths cannot contain either); `#` lines
//! and blank lines are skipped; `-` leaves an optional field out (labels without disparity).
//! Relative paths are relative to the list file's folder. The disparity encoding follows the
//! extension (`.pfm` float, `.png` KITTI uint16/256); labels are 8-bit gray class ids used as
//! they are. Sample ids are the left path as written.

use super::DataError;
use super::files::{DisparityFile, Entry, FileSet, LabelFile};
use super::paths::require;
use super::text::{data_lines, read_text};
use std::path::Path;

/// The list-file reader.
pub struct ListFile;

impl ListFile {
    /// Reads the list and checks that every file it names exists.
    pub fn open(list: &Path) -> Result<FileSet, DataError> {
        let text = read_text(list)?;
        let base = list.parent().unwrap_or(Path::new(""));
        let mut entries = Vec::new();
        for (line, fields) in data_lines(&text) {
            let bad = |message: String| DataError::format(list, format!("line {line}: {message}"));
            if !(2..=4).contains(&fields.len()) || fields[..2].contains(&"-") {
                let found = fields.join(" ");
                return Err(bad(format!(
                    "expected `left right [disparity] [labels]`, found {found:?}"
                )));
            }
            let path = |i: usize, what| {
                require(base.join(fields[i]), what).map_err(|e| bad(e.to_string()))
            };
            let optional_path = |i: usize, what| match fields.get(i) {
                None | Some(&"-") => Ok(None),
                Some(_) => path(i, what).map(Some),
            };
            let disparity = match optional_path(2, "disparity")? {
                Some(p) if has_extension(&p, "pfm") => Some(DisparityFile::Pfm(p)),
                Some(p) if has_extension(&p, "png") => Some(DisparityFile::Kitti(p)),
                Some(p) => {
                    return Err(bad(format!(
                        "disparity {}: expected a .pfm or .png file",
                        p.display()
                    )));
                }
                None => None,
            };
            entries.push(Entry {
                id: fields[0].to_string(),
                left: path(0, "left image")?,
                right: path(1, "right image")?,
                disparity,
                labels: optional_path(3, "labels")?.map(LabelFile::Ids),
            });
        }
        FileSet::new(list, entries, || {
            format!(
                "no samples in list file {}: every line is blank or a # comment",
                list.display()
            )
        })
    }
}

fn has_extension(path: &Path, ext: &str) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case(ext))
}
