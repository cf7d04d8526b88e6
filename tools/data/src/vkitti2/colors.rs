//! vKITTI2 class colours → class ids.
//!
//! Ids are indices into [`VKITTI2`] looked up by class *name*, so they stay the same whatever
//! order a copy's `colors.txt` lists the classes in; `Undefined` becomes [`IGNORE`].

use crate::image_file::{decode_rgb, read_file};
use crate::text::{data_lines, field, read_text};
use crate::{DataError, Labels};
use s3m_core::classes::{IGNORE, VKITTI2, VKITTI2_UNDEFINED};
use std::path::Path;

/// Colour → id table of one vKITTI2 variation folder.
#[derive(Debug)]
pub(crate) struct ColorTable {
    entries: Vec<([u8; 3], u8)>,
    /// Where the table came from, for error messages.
    source: String,
}

impl ColorTable {
    /// The table of the dataset's documentation ([`VKITTI2`]), used when `colors.txt` is absent.
    pub(crate) fn vkitti2() -> Self {
        let entries = VKITTI2
            .iter()
            .enumerate()
            .map(|(i, c)| (c.color, train_id(i)))
            .collect();
        ColorTable {
            entries,
            source: "the vKITTI2 colour table".into(),
        }
    }

    /// Reads a `colors.txt`: a header line `Category r g b`, then `Name r g b` per class.
    pub(crate) fn read(path: &Path) -> Result<Self, DataError> {
        let text = read_text(path)?;
        let mut entries = Vec::new();
        for (line, fields) in data_lines(&text).skip(1) {
            let name = fields[0];
            let Some(i) = VKITTI2
                .iter()
                .position(|c| c.name.eq_ignore_ascii_case(name))
            else {
                let known: Vec<_> = VKITTI2.iter().map(|c| c.name).collect();
                let message = format!(
                    "line {line}: unknown class {name:?} (vKITTI2 has {})",
                    known.join(", ")
                );
                return Err(DataError::format(path, message));
            };
            let rgb = |k, what| field::<u8>(path, line, &fields, k, what);
            entries.push((
                [rgb(1, "red")?, rgb(2, "green")?, rgb(3, "blue")?],
                train_id(i),
            ));
        }
        if entries.is_empty() {
            return Err(DataError::format(path, "no classes after the header line"));
        }
        Ok(ColorTable {
            entries,
            source: path.display().to_string(),
        })
    }

    /// Reads a colour-coded `classgt_*.png` into ids; a colour without a class is an error.
    pub(crate) fn read_labels(&self, path: &Path) -> Result<Labels, DataError> {
        self.decode_labels(path, &read_file(path)?)
    }

    /// [`ColorTable::read_labels`] of bytes already read from `path`.
    fn decode_labels(&self, path: &Path, bytes: &[u8]) -> Result<Labels, DataError> {
        let img = decode_rgb(path, bytes)?;
        let mut ids = Vec::with_capacity(img.len() / 3);
        for (x, y, p) in img.enumerate_pixels() {
            let Some(&(_, id)) = self.entries.iter().find(|(c, _)| *c == p.0) else {
                let [r, g, b] = p.0;
                let message = format!(
                    "unknown class colour ({r}, {g}, {b}) at pixel ({x}, {y}): not in {}",
                    self.source
                );
                return Err(DataError::format(path, message));
            };
            ids.push(id);
        }
        Ok(Labels {
            width: img.width(),
            height: img.height(),
            ids,
        })
    }
}

/// A `classSegmentation` PNG of bytes already read from `path` (which only names them in
/// errors) as ids, by the documented colours (those of a variation without `colors.txt`).
pub fn decode_vkitti2_labels(path: &Path, bytes: &[u8]) -> Result<Labels, DataError> {
    ColorTable::vkitti2().decode_labels(path, bytes)
}

/// The id a class of [`VKITTI2`] is trained as.
fn train_id(index: usize) -> u8 {
    if index == VKITTI2_UNDEFINED as usize {
        IGNORE
    } else {
        index as u8
    }
}
