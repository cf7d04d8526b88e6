//! The dataset layouts the renderer writes: exactly those of vKITTI2 and KITTI 2015, so the
//! readers of the real datasets read them. Every file is written under a temporary name and
//! renamed into place, so a crash never leaves a half-written file.

use super::frame::Frame;
use super::light::Variation;
use super::rig::Rig;
use crate::Error as CliError;
use image::codecs::jpeg::JpegEncoder;
use image::{GrayImage, ImageBuffer, Luma, RgbImage};
use s3m_core::classes::VKITTI2;
use s3m_data::output::{png_bytes, replace};
use s3m_data::pfm_bytes;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Which real dataset's layout to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Layout {
    /// `SceneNN/<variation>/frames/{rgb,depth,classSegmentation}/Camera_{0,1}/…`
    #[value(name = "vkitti2")]
    Vkitti2,
    /// `training/{image_2,image_3,disp_occ_0,disp_noc_0,semantic}/NNNNNN_10.png`
    #[value(name = "kitti2015")]
    Kitti2015,
    /// `frames_cleanpass/TRAIN/A/SSSS/{left,right}/FFFF.png` and
    /// `disparity/TRAIN/A/SSSS/{left,right}/FFFF.pfm`: frame n is sequence n / 10, frame
    /// 6 + n % 10, as FlyingThings3D numbers its ten frames a sequence (ours are independent
    /// scenes). No labels.
    #[value(name = "flyingthings3d")]
    Flyingthings3d,
}

/// JPEG quality of vKITTI2's RGB frames.
const JPEG_QUALITY: u8 = 95;

/// `x.round()` for 0.5 ≤ x, without a libm call (std only inlines it with SSE4.1): adding
/// 0.5 is exact there, and the cast truncates and saturates.
fn round_u16(x: f32) -> u16 {
    (x + 0.5) as u16
}

/// vKITTI2 depth value: z in whole centimetres, 65535 for sky and anything at or beyond 655.35 m.
fn depth_cm(z: f32) -> u16 {
    round_u16(z * 100.0)
}

/// KITTI disparity value: d·256 rounded, 0 for no ground truth; saturates (≥ 256 px) rather than
/// wrapping, which the scenes never reach at the default rig (nothing is nearer than 3 m).
fn disparity_u16(d: f32) -> u16 {
    if d > 0.0 { round_u16(d * 256.0) } else { 0 }
}

/// Writes one rendered frame of scene `scene`, frame number `index`, in `layout` under `out`.
/// For vKITTI2 this includes the frame's rows of the sequence's text files
/// ([`write_vkitti2_text`]), since its readers take the focal length and baseline from them.
pub fn write_frame(
    layout: Layout,
    out: &Path,
    scene: u32,
    index: u32,
    variation: Variation,
    rig: &Rig,
    frame: &Frame,
) -> Result<(), CliError> {
    if (frame.width, frame.height) != (rig.width, rig.height) {
        let (w, h) = (frame.width, frame.height);
        return Err(format!(
            "frame {index} is {w}x{h} but the rig is {}x{}",
            rig.width, rig.height
        )
        .into());
    }
    let (w, h) = (frame.width, frame.height);
    match layout {
        Layout::Vkitti2 => {
            let base = vkitti2_dir(out, scene, variation).join("frames");
            for (cam, rgb, depth) in [
                (0, &frame.left, &frame.depth_left),
                (1, &frame.right, &frame.depth_right),
            ] {
                let camera = format!("Camera_{cam}");
                save(
                    &base
                        .join("rgb")
                        .join(&camera)
                        .join(format!("rgb_{index:05}.jpg")),
                    jpeg(rgb)?,
                )?;
                let depth = gray16(w, h, depth.iter().map(|&z| depth_cm(z)));
                save(
                    &base
                        .join("depth")
                        .join(&camera)
                        .join(format!("depth_{index:05}.png")),
                    png(&depth)?,
                )?;
                let classes = RgbImage::from_vec(
                    w,
                    h,
                    frame
                        .vkitti2_labels(cam)
                        .iter()
                        .flat_map(|&c| VKITTI2[c as usize].color)
                        .collect(),
                )
                .expect("one colour per pixel");
                let name = format!("classgt_{index:05}.png");
                save(
                    &base.join("classSegmentation").join(&camera).join(name),
                    png(&classes)?,
                )?;
            }
            write_vkitti2_text(out, scene, variation, rig, &[index])?;
        }
        Layout::Kitti2015 => {
            let base = out.join("training");
            let name = format!("{index:06}_10.png");
            save(&base.join("image_2").join(&name), png(&frame.left)?)?;
            save(&base.join("image_3").join(&name), png(&frame.right)?)?;
            let occ = gray16(w, h, frame.disparity.iter().map(|&d| disparity_u16(d)));
            save(&base.join("disp_occ_0").join(&name), png(&occ)?)?;
            let noc = frame
                .disparity
                .iter()
                .zip(&frame.occluded)
                .map(|(&d, &o)| if o { 0 } else { disparity_u16(d) });
            save(
                &base.join("disp_noc_0").join(&name),
                png(&gray16(w, h, noc))?,
            )?;
            let labels =
                GrayImage::from_vec(w, h, frame.cityscapes_label_ids(0)).expect("one id per pixel");
            save(&base.join("semantic").join(&name), png(&labels)?)?;
        }
        Layout::Flyingthings3d => {
            let seq = format!("TRAIN/A/{:04}", index / 10);
            let name = format!("{:04}", 6 + index % 10);
            // The right view's disparity from its own depth, as the left's is (0: sky).
            let right: Vec<f32> = frame
                .depth_right
                .iter()
                .map(|&z| {
                    let z = f64::from(z);
                    if z.is_finite() {
                        rig.disparity(z) as f32
                    } else {
                        0.0
                    }
                })
                .collect();
            for (side, rgb, disparity) in [
                ("left", &frame.left, &frame.disparity),
                ("right", &frame.right, &right),
            ] {
                let frames = out.join("frames_cleanpass").join(&seq).join(side);
                save(&frames.join(format!("{name}.png")), png(rgb)?)?;
                let pfm = pfm_bytes(w, h, disparity);
                let dir = out.join("disparity").join(&seq).join(side);
                save(&dir.join(format!("{name}.pfm")), pfm)?;
            }
        }
    }
    Ok(())
}

/// Writes vKITTI2's `colors.txt`, `intrinsic.txt` and `extrinsic.txt` of one scene and
/// variation. Rows of `frames` replace those already there, other frames' rows are kept and
/// all are sorted, so frames written in any order, by parallel threads or in chunks, end up in
/// complete tables. Within a process the read-merge-write is serialised; separate processes
/// writing one sequence at once should each rerun this over their frames when done (as
/// `s3m synth` does).
pub fn write_vkitti2_text(
    out: &Path,
    scene: u32,
    variation: Variation,
    rig: &Rig,
    frames: &[u32],
) -> Result<(), CliError> {
    static MERGING: Mutex<()> = Mutex::new(());
    let _serial = MERGING
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    let dir = vkitti2_dir(out, scene, variation);
    let colors: String = VKITTI2
        .iter()
        .map(|c| format!("{} {} {} {}\n", c.name, c.color[0], c.color[1], c.color[2]))
        .collect();
    save(
        &dir.join("colors.txt"),
        format!("Category r g b\n{colors}").into_bytes(),
    )?;
    let intrinsic =
        |f: u32, cam: u32| format!("{f} {cam} {} {} {} {}", rig.fx, rig.fy, rig.cx, rig.cy);
    merge_table(
        &dir.join("intrinsic.txt"),
        "frame cameraID K[0,0] K[1,1] K[0,2] K[1,2]",
        frames,
        intrinsic,
    )?;
    // World = left camera frame: camera 1 sits at x = +B, so world-to-camera moves x by −B.
    let extrinsic = |f: u32, cam: u32| {
        let t = if cam == 0 { 0.0 } else { -rig.baseline };
        format!("{f} {cam} 1 0 0 {t} 0 1 0 0 0 0 1 0 0 0 0 1")
    };
    let header = "frame cameraID r1,1 r1,2 r1,3 t1 r2,1 r2,2 r2,3 t2 r3,1 r3,2 r3,3 t3 0 0 0 1";
    merge_table(&dir.join("extrinsic.txt"), header, frames, extrinsic)
}

fn vkitti2_dir(out: &Path, scene: u32, variation: Variation) -> PathBuf {
    out.join(format!("Scene{scene:02}")).join(variation.name())
}

/// A per-frame-and-camera table: existing rows of other frames kept, ours (re)written, sorted.
fn merge_table(
    path: &Path,
    header: &str,
    frames: &[u32],
    row: impl Fn(u32, u32) -> String,
) -> Result<(), CliError> {
    let mut rows: Vec<((u32, u32), String)> = Vec::new();
    match fs::read_to_string(path) {
        Ok(text) => {
            for line in text.lines().skip(1) {
                let mut keys = line.split_whitespace().map(str::parse::<u32>);
                match (keys.next(), keys.next()) {
                    (Some(Ok(f)), Some(Ok(cam))) if !frames.contains(&f) => {
                        rows.push(((f, cam), line.to_string()))
                    }
                    (Some(Ok(_)), Some(Ok(_))) => {}
                    _ => return Err(format!("{}: unreadable row {line:?}", path.display()).into()),
                }
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(format!("{}: {e}", path.display()).into()),
    }
    rows.extend(
        frames
            .iter()
            .flat_map(|&f| [0, 1].map(|cam| ((f, cam), row(f, cam)))),
    );
    rows.sort_by_key(|r| r.0);
    let body: String = rows.iter().map(|(_, line)| format!("{line}\n")).collect();
    save(path, format!("{header}\n{body}").into_bytes())
}

fn gray16(w: u32, h: u32, values: impl Iterator<Item = u16>) -> ImageBuffer<Luma<u16>, Vec<u16>> {
    ImageBuffer::from_vec(w, h, values.collect()).expect("one value per pixel")
}

/// PNG bytes of an 8-bit RGB, 8-bit grey or 16-bit grey image.
fn png<P: image::PixelWithColorType>(
    img: &ImageBuffer<P, Vec<P::Subpixel>>,
) -> Result<Vec<u8>, CliError>
where
    [P::Subpixel]: image::EncodableLayout,
{
    Ok(png_bytes(img)?)
}

fn jpeg(img: &RgbImage) -> Result<Vec<u8>, CliError> {
    let mut bytes = Vec::new();
    JpegEncoder::new_with_quality(&mut bytes, JPEG_QUALITY).encode_image(img)?;
    Ok(bytes)
}

/// Writes `bytes` to `path` atomically ([`replace`]), creating the folder; errors name the path.
pub fn save(path: &Path, bytes: Vec<u8>) -> Result<(), CliError> {
    if let Some(dir) = path.parent() {
        fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    Ok(replace(path, &bytes)?)
}
