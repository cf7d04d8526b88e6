//! `s3m synth`: renders a sequence of frames in parallel and writes it in a dataset layout.

use super::camera::CameraEffects;
use super::frame::{SceneKind, render_variations};
use super::light::Variation;
use super::preview::write_preview;
use super::rig::Rig;
use super::things::ThingsConfig;
use super::write::{Layout, write_frame, write_vkitti2_text};
use crate::Error as CliError;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct SynthArgs {
    /// Output root of the dataset.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the scene sequence; each frame is an independent scene drawn from (seed, frame).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Number of frames.
    #[arg(long, default_value_t = 20)]
    pub frames: u32,
    /// Number of the first frame (render a long sequence in chunks).
    #[arg(long, default_value_t = 0)]
    pub start: u32,
    /// Dataset layout.
    #[arg(long, value_enum, default_value_t = Layout::Kitti2015)]
    pub layout: Layout,
    /// What the scenes show: streets (vKITTI2-like, every class) or things (FlyingThings3D-like
    /// random solids in their own random light, unlabeled, for learning to match).
    #[arg(long, value_enum, default_value_t = Scenes::Streets)]
    pub kind: Scenes,
    /// Things scenes: disparity (px, at --size) of the nearest point of the nearest solid.
    #[arg(long, default_value_t = ThingsConfig::default().max_disparity)]
    pub max_disparity: f64,
    /// Image size WxH; intrinsics not given explicitly are scaled to keep the field of view.
    #[arg(long, value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// clone, morning, sunset, overcast, fog, rain, a comma list of them, or all. vkitti2
    /// writes every variation of every frame; kitti2015 cycles through them over the frames.
    #[arg(long, default_value = "clone")]
    pub variation: String,
    /// vKITTI2 scene number (SceneNN).
    #[arg(long, default_value_t = 1)]
    pub scene: u32,
    /// Focal length along x (px).
    #[arg(long)]
    pub fx: Option<f64>,
    /// Focal length along y (px).
    #[arg(long)]
    pub fy: Option<f64>,
    /// Principal point x (px).
    #[arg(long)]
    pub cx: Option<f64>,
    /// Principal point y (px).
    #[arg(long)]
    pub cy: Option<f64>,
    /// Stereo baseline (m).
    #[arg(long)]
    pub baseline: Option<f64>,
    /// Height of the cameras above the road (m).
    #[arg(long)]
    pub camera_height: Option<f64>,
    /// Also write pictures to look at: left image, colour-mapped disparity, labels (OUT/preview).
    #[arg(long)]
    pub preview: bool,
    /// Put both views through a real rig's faults (synth::CameraEffects' default ranges):
    /// exposure, white balance and tone curve, vignetting, defocus and motion blur, sensor
    /// noise, JPEG; drawn per view where two cameras differ. Ground truth is unchanged.
    #[arg(long)]
    pub camera_effects: bool,
    /// The rig's vertical rectification error: the right view moved by up to this many pixels
    /// (0: none; at most 2).
    #[arg(long, default_value_t = 0.0, value_parser = parse_rectification)]
    pub rectification_error: f32,
}

/// `--kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Scenes {
    Streets,
    Things,
}

fn parse_rectification(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if (0.0..=2.0).contains(&v) => Ok(v),
        _ => Err(format!("{s:?} is not a vertical error between 0 and 2 px")),
    }
}

impl SynthArgs {
    /// The camera effects asked for, `None` for the renderer's perfect pictures.
    pub fn camera(&self) -> Option<CameraEffects> {
        let mut e = if self.camera_effects {
            CameraEffects::default()
        } else if self.rectification_error > 0.0 {
            CameraEffects::none()
        } else {
            return None;
        };
        e.rectification_error = self.rectification_error;
        Some(e)
    }

    /// The scenes asked for; errors name the flag that cannot be honoured.
    pub fn scene_kind(&self, variations: &[Variation]) -> Result<SceneKind, CliError> {
        if self.kind == Scenes::Streets {
            if self.layout == Layout::Flyingthings3d {
                return Err(
                    "synth: the flyingthings3d layout holds no labels; it takes --kind things"
                        .into(),
                );
            }
            return Ok(SceneKind::Streets);
        }
        let d = self.max_disparity;
        let limit = match self.layout {
            // KITTI's 16-bit disparity (d·256) saturates at 256 px.
            Layout::Kitti2015 => 255.0,
            _ => 4096.0,
        };
        if !(d.is_finite() && d >= 2.0 && d <= limit) {
            return Err(format!(
                "synth: --max-disparity {d} is not between 2 and {limit} px (the {:?} layout's limit)",
                self.layout
            )
            .into());
        }
        if variations != [Variation::Clone] {
            return Err("synth: things scenes draw their own light per frame; --variation takes only clone with --kind things".into());
        }
        Ok(SceneKind::Things(ThingsConfig {
            max_disparity: d,
            ..ThingsConfig::default()
        }))
    }

    /// vKITTI2's rig, resized and overridden as asked.
    pub fn rig(&self) -> Result<Rig, CliError> {
        let mut rig = Rig::default();
        if let Some((w, h)) = self.size {
            rig = rig.resized(w, h);
        }
        let set = |field: &mut f64, value: Option<f64>| *field = value.unwrap_or(*field);
        set(&mut rig.fx, self.fx);
        set(&mut rig.fy, self.fy);
        set(&mut rig.cx, self.cx);
        set(&mut rig.cy, self.cy);
        set(&mut rig.baseline, self.baseline);
        set(&mut rig.camera_height, self.camera_height);
        rig.check().map_err(|e| format!("synth: {e}"))?;
        Ok(rig)
    }
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("size {s:?} is not WxH with positive whole numbers (e.g. 1242x375)");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    match (w.trim().parse::<u32>(), h.trim().parse::<u32>()) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => Err(bad()),
    }
}

fn parse_variations(s: &str) -> Result<Vec<Variation>, CliError> {
    if s == "all" {
        return Ok(Variation::ALL.to_vec());
    }
    let mut list = Vec::new();
    for name in s.split(',') {
        let v = name
            .trim()
            .parse::<Variation>()
            .map_err(|e| format!("--variation: {e}"))?;
        if !list.contains(&v) {
            list.push(v);
        }
    }
    Ok(list)
}

/// What `s3m synth` did: frames, pairs, size, time, threads, folder.
pub struct Rendered {
    frames: usize,
    pairs: usize,
    size: (u32, u32),
    seconds: f64,
    threads: usize,
    out: PathBuf,
}

impl std::fmt::Display for Rendered {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "synth: {} frames ({} stereo pairs, {}x{}) in {:.1} s: {:.2} frames/s on {} threads -> {}",
            self.frames,
            self.pairs,
            self.size.0,
            self.size.1,
            self.seconds,
            self.frames as f64 / self.seconds.max(1e-9),
            self.threads,
            self.out.display()
        )
    }
}

/// Renders the frames `args` asks for; the caller prints what was done.
pub fn run(args: &SynthArgs) -> Result<Rendered, CliError> {
    let rig = args.rig()?;
    let variations = parse_variations(&args.variation)?;
    let kind = args.scene_kind(&variations)?;
    let camera = args.camera();
    let end = args
        .start
        .checked_add(args.frames)
        .ok_or("synth: --start + --frames is too large")?;
    let indices: Vec<u32> = (args.start..end).collect();
    let shaded = |index: u32| match args.layout {
        Layout::Vkitti2 => variations.clone(),
        Layout::Kitti2015 | Layout::Flyingthings3d => {
            vec![variations[index as usize % variations.len()]]
        }
    };
    let bar = ProgressBar::new(indices.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} frames, {elapsed} (eta {eta})")
            .expect("valid template"),
    );
    let started = Instant::now();
    indices
        .par_iter()
        .try_for_each(|&index| -> Result<(), CliError> {
            let these = shaded(index);
            let scene = kind.scene(&rig, args.seed, index);
            for (mut frame, &variation) in render_variations(&scene, &rig, &these)
                .into_iter()
                .zip(&these)
            {
                if let Some(camera) = &camera {
                    let v = Variation::ALL
                        .iter()
                        .position(|&x| x == variation)
                        .unwrap_or(0);
                    camera
                        .apply(
                            [&mut frame.left, &mut frame.right],
                            args.seed,
                            index,
                            v as u64,
                        )
                        .map_err(|e| format!("camera effects of frame {index}: {e}"))?;
                }
                let frame = &frame;
                write_frame(
                    args.layout,
                    &args.out,
                    args.scene,
                    index,
                    variation,
                    &rig,
                    frame,
                )?;
                if args.preview {
                    let name = match args.layout {
                        Layout::Vkitti2 => {
                            format!("Scene{:02}_{variation}_{index:05}.png", args.scene)
                        }
                        Layout::Kitti2015 => format!("{index:06}_10.png"),
                        Layout::Flyingthings3d => format!("{index:06}.png"),
                    };
                    write_preview(&args.out.join("preview").join(name), frame)?;
                }
            }
            bar.inc(1);
            Ok(())
        })?;
    if args.layout == Layout::Vkitti2 {
        // Once more over all frames: complete even if another process wrote the same files.
        for &v in &variations {
            write_vkitti2_text(&args.out, args.scene, v, &rig, &indices)?;
        }
    }
    bar.finish_and_clear();
    Ok(Rendered {
        frames: indices.len(),
        pairs: indices.iter().map(|&i| shaded(i).len()).sum(),
        size: (rig.width, rig.height),
        seconds: started.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
        out: args.out.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_variation_lists_parse() {
        assert_eq!(parse_size("621x188"), Ok((621, 188)));
        assert!(parse_size("0x10").is_err());
        assert!(parse_size("12").is_err());
        assert_eq!(parse_variations("all").unwrap(), Variation::ALL.to_vec());
        assert_eq!(
            parse_variations("fog, rain,fog").unwrap(),
            vec![Variation::Fog, Variation::Rain]
        );
        assert!(
            parse_variations("snow")
                .unwrap_err()
                .to_string()
                .contains("snow")
        );
    }
}
