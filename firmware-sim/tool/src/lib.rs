//! The host side of the s3m ECU image (firmware-sim/README.md): frame files from stereo PNGs,
//! `s3m infer`'s pictures from the image's result stream (with `s3m infer`'s own picture
//! code), byte-for-byte and tolerance comparisons, and small random models for tests. The
//! defmt log is decoded by `s3m-ecu-log` (firmware-sim/host), kept out of this package's
//! dependencies.

use image::{GrayImage, ImageBuffer, RgbImage};
use s3m_data::pictures::{disparity_picture, label_picture, overlay};
use s3m_data::results::kitti_disparity_image;
use s3m_data::weights::Header;
use s3m_firmware_sim::frame::{FrameHeader, HAS_DISPARITY, ResultRecord, records};
use std::fs;
use std::path::{Path, PathBuf};

pub type Result<T> = std::result::Result<T, String>;

fn io<T>(path: &Path, r: std::io::Result<T>) -> Result<T> {
    r.map_err(|e| format!("{}: {e}", path.display()))
}

/// The bytes of a frame file of a pair (same size).
pub fn frame_bytes(id: u32, left: &RgbImage, right: &RgbImage) -> Vec<u8> {
    let (w, h) = left.dimensions();
    let header = FrameHeader {
        width: w,
        height: h,
        id,
    };
    let mut b = header.encode().to_vec();
    b.extend_from_slice(left.as_raw());
    b.extend_from_slice(right.as_raw());
    b
}

/// One stereo pair found in a directory.
#[derive(Debug, Clone)]
pub struct Pair {
    pub name: String,
    pub left: PathBuf,
    pub right: PathBuf,
}

/// The pairs of `dir`: `image_2/` + `image_3/` (KITTI's layout, what `s3m synth` writes; also
/// under `training/`) or `left/` + `right/`, matched by file name, sorted.
pub fn find_pairs(dir: &Path) -> Result<Vec<Pair>> {
    let layouts = [("image_2", "image_3"), ("left", "right")];
    for base in [dir.to_path_buf(), dir.join("training")] {
        for (l, r) in layouts {
            let (ld, rd) = (base.join(l), base.join(r));
            if !(ld.is_dir() && rd.is_dir()) {
                continue;
            }
            let mut pairs = Vec::new();
            for e in io(&ld, fs::read_dir(&ld))? {
                let e = io(&ld, e)?;
                let name = e.file_name().to_string_lossy().into_owned();
                let right = rd.join(&name);
                if name.ends_with(".png") && right.is_file() {
                    pairs.push(Pair {
                        name: name.trim_end_matches(".png").to_string(),
                        left: e.path(),
                        right,
                    });
                }
            }
            pairs.sort_by(|a, b| a.name.cmp(&b.name));
            if !pairs.is_empty() {
                return Ok(pairs);
            }
        }
    }
    Err(format!(
        "{}: no stereo pairs (image_2/ + image_3/ or left/ + right/ PNGs of the same names)",
        dir.display()
    ))
}

/// `img`'s top-left `w` × `h` (the whole image where it is smaller).
pub fn crop(img: &RgbImage, w: u32, h: u32) -> RgbImage {
    image::imageops::crop_imm(img, 0, 0, w.min(img.width()), h.min(img.height())).to_image()
}

/// A prepared frame: its frame file and the (cropped) PNGs `s3m infer` gets.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub id: u32,
    pub name: String,
    pub frame: PathBuf,
    pub left: PathBuf,
    pub right: PathBuf,
}

/// Writes, for each pair (cropped to `size` if given), `out/<id>.s3mf`, `out/<id>_left.png`,
/// `out/<id>_right.png`, and `out/frames.txt` listing the frame files (paths relative to
/// `out`, where the image runs).
pub fn prepare(pairs: &[Pair], size: Option<(u32, u32)>, out: &Path) -> Result<Vec<Prepared>> {
    io(out, fs::create_dir_all(out))?;
    let mut list = String::new();
    let mut done = Vec::new();
    for (i, p) in pairs.iter().enumerate() {
        let id = i as u32;
        let read =
            |path: &Path| s3m_data::read_rgb(path).map_err(|e| format!("{}: {e}", path.display()));
        let (mut l, mut r) = (read(&p.left)?, read(&p.right)?);
        if let Some((w, h)) = size {
            (l, r) = (crop(&l, w, h), crop(&r, w, h));
        }
        let stem = format!("{id:06}");
        let frame = out.join(format!("{stem}.s3mf"));
        io(&frame, fs::write(&frame, frame_bytes(id, &l, &r)))?;
        let (lp, rp) = (
            out.join(format!("{stem}_left.png")),
            out.join(format!("{stem}_right.png")),
        );
        save(&l, &lp)?;
        save(&r, &rp)?;
        list.push_str(&format!("{stem}.s3mf\n"));
        done.push(Prepared {
            id,
            name: p.name.clone(),
            frame,
            left: lp,
            right: rp,
        });
    }
    let lst = out.join("frames.txt");
    io(&lst, fs::write(&lst, list))?;
    Ok(done)
}

/// PNG exactly as `s3m infer` saves it.
pub fn save<P>(img: &ImageBuffer<P, Vec<P::Subpixel>>, path: &Path) -> Result<()>
where
    P: image::Pixel + image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
{
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// The disparity of a record as values.
pub fn disparity(rec: &ResultRecord) -> Option<Vec<f32>> {
    let n = rec.header.width as usize * rec.header.height as usize;
    (rec.header.flags & HAS_DISPARITY != 0).then(|| {
        (0..n)
            .map(|i| rec.disparity_at(i).unwrap_or(f32::NAN))
            .collect()
    })
}

/// Parses a whole results stream (an error names the byte where it breaks).
pub fn read_results(stream: &[u8]) -> Result<Vec<ResultRecord<'_>>> {
    records(stream)
        .map(|r| r.map_err(|at| format!("results stream malformed or cut at byte {at}")))
        .collect()
}

/// Writes the files `s3m infer --left L --right R --out DIR` writes for this result, with the
/// same code (`s3m infer` and `s3m_data::pictures`): disparity.png, disparity_color.png,
/// labels.png, labels_color.png, overlay.png. Returns the files written.
pub fn render(
    rec: &ResultRecord,
    model_bytes: &[u8],
    left: &RgbImage,
    out: &Path,
) -> Result<Vec<PathBuf>> {
    let header = Header::parse(model_bytes)?;
    let colors = header.color_table()?;
    let (w, h) = (rec.header.width, rec.header.height);
    io(out, fs::create_dir_all(out))?;
    let mut written = Vec::new();
    if let Some(d) = disparity(rec) {
        let path = out.join("disparity.png");
        save(&kitti_disparity_image(w, h, &d), &path)?;
        written.push(path);
        // `s3m infer`'s default --disparity-max: the pair's largest finite value (at least 1).
        let max = d
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(1.0f32, f32::max);
        let path = out.join("disparity_color.png");
        save(&disparity_picture(w, h, &d, None, max), &path)?;
        written.push(path);
    }
    if let Some(labels) = rec.labels {
        let path = out.join("labels.png");
        let gray = GrayImage::from_raw(w, h, labels.to_vec()).ok_or("label size")?;
        save(&gray, &path)?;
        written.push(path);
        let color = label_picture(w, h, labels, &colors);
        let path = out.join("labels_color.png");
        save(&color, &path)?;
        written.push(path);
        let path = out.join("overlay.png");
        save(&overlay(left, &color, 0.5), &path)?;
        written.push(path);
    }
    Ok(written)
}

/// Byte-for-byte comparison of the files of `a` with the same names in `b`: (name, equal).
/// Files of one side only count as different.
pub fn compare_dirs(a: &Path, b: &Path) -> Result<Vec<(String, bool)>> {
    let names = |d: &Path| -> Result<Vec<String>> {
        let mut v = Vec::new();
        for e in io(d, fs::read_dir(d))? {
            let e = io(d, e)?;
            if e.path().is_file() {
                v.push(e.file_name().to_string_lossy().into_owned());
            }
        }
        Ok(v)
    };
    let mut all = names(a)?;
    all.extend(names(b)?);
    all.sort();
    all.dedup();
    Ok(all
        .into_iter()
        .map(|n| {
            let (x, y) = (fs::read(a.join(&n)), fs::read(b.join(&n)));
            let same = matches!((x, y), (Ok(x), Ok(y)) if x == y);
            (n, same)
        })
        .collect())
}

/// How far two results of one frame are apart (decision 18's measures).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Divergence {
    /// max |a − b| of the disparity (px); NaN where the two have different shapes.
    pub disparity: f32,
    /// Share of pixels with equal labels.
    pub labels: f64,
}

impl Divergence {
    /// Decision 18's tolerances for f32: 1e-3 px, 99.9 % of labels.
    pub fn within_f32_contract(&self) -> bool {
        self.disparity <= 1e-3 && self.labels >= 0.999
    }
}

pub fn divergence(a: &ResultRecord, b: &ResultRecord) -> Divergence {
    let same_shape = a.header == b.header;
    let disparity = match (same_shape, disparity(a), disparity(b)) {
        (true, Some(x), Some(y)) => x
            .iter()
            .zip(&y)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0f32, |m, d| if d.is_nan() { f32::NAN } else { m.max(d) }),
        (true, None, None) => 0.0,
        _ => f32::NAN,
    };
    let labels = match (same_shape, a.labels, b.labels) {
        (true, Some(x), Some(y)) if !x.is_empty() => {
            x.iter().zip(y).filter(|(p, q)| p == q).count() as f64 / x.len() as f64
        }
        (true, None, None) => 1.0,
        _ => 0.0,
    };
    Divergence { disparity, labels }
}

/// Where `needle` first occurs in `hay`.
pub fn find_bytes(hay: &[u8], needle: &[u8]) -> Option<usize> {
    if needle.is_empty() {
        return None;
    }
    hay.windows(needle.len()).position(|w| w == needle)
}

/// Flips bit `bit` (LSB first within each byte) of `bytes`.
pub fn flip_bit(bytes: &mut [u8], bit: usize) -> Result<()> {
    let len = bytes.len();
    let b = bytes
        .get_mut(bit / 8)
        .ok_or(format!("bit {bit} is outside the {len} bytes"))?;
    *b ^= 1 << (bit % 8);
    Ok(())
}
