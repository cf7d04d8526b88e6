//! Line-oriented text files: vKITTI2's `colors.txt`, `intrinsic.txt`, `extrinsic.txt` and list files.

use super::DataError;
use std::path::Path;

pub(crate) fn read_text(path: &Path) -> Result<String, DataError> {
    std::fs::read_to_string(path).map_err(|e| DataError::io(path, e))
}

/// The lines that carry data, as (1-based line number, fields): lines starting with `#` and
/// lines without fields are skipped; fields are separated by whitespace and/or commas.
pub(crate) fn data_lines(text: &str) -> impl Iterator<Item = (usize, Vec<&str>)> {
    text.lines().enumerate().filter_map(|(i, line)| {
        if line.trim_start().starts_with('#') {
            return None;
        }
        let fields: Vec<_> = line
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|f| !f.is_empty())
            .collect();
        (!fields.is_empty()).then_some((i + 1, fields))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_lines_number_lines_and_split_on_commas_and_whitespace() {
        let text = "# header comment\n\n  a, b\tc ,d\n , ,\n  # indented comment\nlast";
        let lines: Vec<_> = data_lines(text).collect();
        assert_eq!(lines, [(3, vec!["a", "b", "c", "d"]), (6, vec!["last"])]);
    }

    #[test]
    fn field_errors_name_file_line_and_field() {
        let path = Path::new("/x/intrinsic.txt");
        let fields = ["0", "zero"];
        assert_eq!(field::<u32>(path, 4, &fields, 0, "frame").unwrap(), 0);
        let bad = field::<u32>(path, 4, &fields, 1, "cameraID")
            .unwrap_err()
            .to_string();
        assert_eq!(
            bad,
            "/x/intrinsic.txt: line 4: cameraID (field 2) is \"zero\""
        );
        let missing = field::<f32>(path, 4, &fields, 2, "K[0,0]")
            .unwrap_err()
            .to_string();
        assert_eq!(
            missing,
            "/x/intrinsic.txt: line 4: K[0,0] (field 3) is missing"
        );
    }
}
