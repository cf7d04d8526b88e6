//! Line-oriented text files: vKITTI2's `colors.txt`, `intrinsic.txt`, `extrinsic.txt` and list files.

use super::DataError;
use std::path::Path;

pub(crate) fn read_text(path: &Path) -> Result<String, DataError> {
    std::fs::read_to_string(path).map_err(|e| DataError::io(path, e))
}

/// The lines that carry data, as (1-based line number, fields): blank lines and lines starting
/// with `#` are skipped; fields are separated by whitespace and/or commas.
pub(crate) fn data_lines(text: &str) -> impl Iterator<Item = (usize, Vec<&str>)> {
    text.lines().enumerate().filter_map(|(i, line)| {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            return None;
        }
        let fields = line
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|f| !f.is_empty())
            .collect();
        Some((i + 1, fields))
    })
}

/// Parses field `i` of line `line` of `path` as a `T`, naming the line and field when it fails.
pub(crate) fn field<T: std::str::FromStr>(
    path: &Path,
    line: usize,
    fields: &[&str],
    i: usize,
    what: &str,
) -> Result<T, DataError> {
    let bad = |found: &str| {
        DataError::format(
            path,
            format!("line {line}: {what} (field {}) is {found}", i + 1),
        )
    };
    let f = fields.get(i).ok_or_else(|| bad("missing"))?;
    f.parse().map_err(|_| bad(&format!("{f:?}")))
}
