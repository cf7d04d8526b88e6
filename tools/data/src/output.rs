//! Writing outputs so that nothing is ever half-written under its final name, and never over
//! the inputs.
//!
//! Every file s3m writes (pictures, result layouts, synthetic datasets, weight files,
//! checkpoints) goes to a temporary sibling first and is renamed into place: an interrupt, a
//! crash or a full disk leaves the old file or none, and two runs into one folder leave whole
//! files of one run or the other. Renaming also replaces the folder entry instead of writing
//! into the old file, so a file that was a hard link to something else is not changed.

use super::DataError;
use image::{ImageBuffer, ImageFormat, PixelWithColorType};
use std::fs;
use std::io::{Cursor, Write};
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` through a temporary sibling and a rename.
pub fn replace(path: &Path, bytes: &[u8]) -> Result<(), DataError> {
    write_via_temporary(path, bytes, false)
}

/// As [`replace`], with the data on disk before the rename (weight files and checkpoints:
/// after a power cut the file is the old one or the whole new one).
pub fn replace_durably(path: &Path, bytes: &[u8]) -> Result<(), DataError> {
    write_via_temporary(path, bytes, true)
}

fn write_via_temporary(path: &Path, bytes: &[u8], sync: bool) -> Result<(), DataError> {
    let name = path
        .file_name()
        .ok_or_else(|| DataError::output(path, "not a file name"))?;
    // Hidden, and unique per process, so that two runs never share one.
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".{}.tmp", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    let written = (|| {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        if sync {
            f.sync_all()?;
        }
        drop(f);
        fs::rename(&tmp, path)
    })();
    written.map_err(|e| {
        let _ = fs::remove_file(&tmp);
        DataError::io(path, e)
    })
}

/// PNG bytes of an 8-bit RGB, 8-bit gray or 16-bit gray image.
pub fn png_bytes<P>(img: &ImageBuffer<P, Vec<P::Subpixel>>) -> Result<Vec<u8>, image::ImageError>
where
    P: PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
{
    let mut bytes = Vec::new();
    img.write_to(&mut Cursor::new(&mut bytes), ImageFormat::Png)?;
    Ok(bytes)
}

/// Writes `img` as a PNG at `path` ([`replace`]).
pub fn save_png<P>(img: &ImageBuffer<P, Vec<P::Subpixel>>, path: &Path) -> Result<(), DataError>
where
    P: PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
{
    let bytes = png_bytes(img).map_err(|e| DataError::output(path, e.to_string()))?;
    replace(path, &bytes)
}

/// Makes `out` a writable folder before any work is done, so that a bad `--out` is reported
/// at once, not after the inference: refuses a file, a folder that cannot be written, and a
/// folder that is, holds or lies inside one of `inputs` (writing predictions into the
/// dataset's `training/` folder would overwrite its ground truth).
pub fn output_folder(out: &Path, inputs: &[&Path]) -> Result<(), DataError> {
    if out.exists() && !out.is_dir() {
        return Err(DataError::output(out, "is a file, not a folder"));
    }
    let out_abs = absolute(out)?;
    for input in inputs {
        let input_abs = absolute(input)?;
        if out_abs.starts_with(&input_abs) || input_abs.starts_with(&out_abs) {
            return Err(DataError::output(
                out,
                format!(
                    "overlaps the input {}: results would overwrite or mix with its files; \
                     choose a folder outside it",
                    input.display()
                ),
            ));
        }
    }
    fs::create_dir_all(out).map_err(|e| DataError::io(out, e))?;
    let probe = out.join(format!(".s3m-write-test.{}", std::process::id()));
    fs::write(&probe, b"")
        .and_then(|()| fs::remove_file(&probe))
        .map_err(|e| DataError::output(out, format!("cannot be written: {e}")))
}

/// Makes `path` a place a file can be written before any work is done: not a folder, its
/// folder created and writable (an export that calibrates for minutes must not fail at the
/// end for a missing folder).
pub fn output_file(path: &Path) -> Result<(), DataError> {
    if path.is_dir() {
        return Err(DataError::output(path, "is a folder, not a file name"));
    }
    match path.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(dir) => output_folder(dir, &[]),
        None => output_folder(Path::new("."), &[]),
    }
}

/// `path` made absolute with symbolic links resolved, also when (its tail) does not exist yet:
/// the deepest existing ancestor is canonicalised and the rest appended.
fn absolute(path: &Path) -> Result<PathBuf, DataError> {
    let path = std::path::absolute(path).map_err(|e| DataError::io(path, e))?;
    let mut existing = path.as_path();
    let mut rest = Vec::new();
    loop {
        match fs::canonicalize(existing) {
            Ok(base) => return Ok(rest.iter().rev().fold(base, |p, c| p.join(c))),
            Err(_) => match (existing.parent(), existing.file_name()) {
                (Some(parent), Some(name)) => {
                    rest.push(name.to_os_string());
                    existing = parent;
                }
                _ => return Ok(path.clone()),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replacing_leaves_a_hard_linked_original_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let original = dir.path().join("ground_truth.png");
        fs::write(&original, b"ground truth").unwrap();
        let out = dir.path().join("prediction.png");
        fs::hard_link(&original, &out).unwrap();
        replace(&out, b"prediction").unwrap();
        assert_eq!(fs::read(&original).unwrap(), b"ground truth");
        assert_eq!(fs::read(&out).unwrap(), b"prediction");
        let names: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 2, "no temporary file is left behind");
    }

    #[test]
    fn output_folders_that_overlap_an_input_or_are_files_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("training");
        fs::create_dir_all(data.join("semantic")).unwrap();
        for out in [
            data.clone(),
            data.join("semantic"),
            dir.path().to_path_buf(),
        ] {
            let e = output_folder(&out, &[&data]).unwrap_err().to_string();
            assert!(e.contains("overlaps the input"), "{e}");
        }
        // Through a relative path with `..`, and a folder that does not exist yet.
        let sneaky = data.join("new/../semantic/x");
        assert!(output_folder(&sneaky, &[&data]).is_err());
        let file = dir.path().join("file");
        fs::write(&file, b"").unwrap();
        let e = output_folder(&file, &[]).unwrap_err().to_string();
        assert!(e.contains("is a file, not a folder"), "{e}");
        let fresh = dir.path().join("results/a");
        output_folder(&fresh, &[&data]).unwrap();
        assert!(fresh.is_dir());
        assert_eq!(fs::read_dir(&fresh).unwrap().count(), 0);
    }
}
