//! `s3m infer`: runs the core on one rectified pair and writes the results as pictures, or on
//! a whole dataset and writes KITTI's result layout for `s3m score`.
//!
//! One pair (`--left L --right R`): `disparity.png` (KITTI PNG16, disparity·256),
//! `disparity_color.png`, `labels.png` (8-bit class ids of the model's label space),
//! `labels_color.png` (the file's class colours) and `overlay.png` (colour labels over the left
//! image), each only where the model's task produces it; prints the time of every stage.
//!
//! A set (`--data DIR --format kitti2015|vkitti2`): `OUT/disp_0/<name>.png` and
//! `OUT/semantic/<name>.png`, named by [`score::result_name`]. KITTI semantic predictions hold
//! Cityscapes label ids (what `s3m score` reads for KITTI 2015), so a model with the 19
//! Cityscapes train classes has its arg-max mapped through `cityscapes_label_id`; vKITTI2
//! predictions are vKITTI2 class ids. A model whose class table is not the set's label space
//! gets no `semantic/` (a warning says so), as its ids would mean other classes.

use crate::CliError;
use crate::inspect::{self, bytes_and_mib};
use crate::memory::scratch_for;
use crate::score::{fold_frames, label_space, result_name};
use crate::threads::Threads;
use clap::Args;
use image::{GrayImage, RgbImage};
use s3m_core::classes::{Class, cityscapes_label_id};
use s3m_core::config::PAD_MULTIPLE;
use s3m_core::exec::Executor;
use s3m_core::net::Outputs;
use s3m_core::{Image, Model, Observer, Stage};
use s3m_data::output::{output_folder, save_png};
use s3m_data::pictures::{disparity_picture, label_picture, overlay};
use s3m_data::results::kitti_disparity_image;
use s3m_data::weights::Header;
use s3m_data::{self as data, Format, Sample, StereoDataset};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
pub struct InferArgs {
    /// The weight file (`.safetensors`).
    #[arg(long)]
    pub model: PathBuf,
    /// Left image of one rectified pair.
    #[arg(long, required_unless_present = "data", requires = "right")]
    pub left: Option<PathBuf>,
    /// Right image of the pair.
    #[arg(long, required_unless_present = "data", requires = "left")]
    pub right: Option<PathBuf>,
    /// A whole dataset instead of one pair: writes OUT/disp_0/ and OUT/semantic/.
    #[arg(long, conflicts_with_all = ["left", "right"])]
    pub data: Option<PathBuf>,
    /// Format of --data: kitti2015 (the default) or vkitti2.
    #[arg(long)]
    pub format: Option<Format>,
    /// Output folder (created if absent).
    #[arg(long)]
    pub out: PathBuf,
    /// Frames of --data run at once, each on one thread with its own scratch (default 1).
    #[arg(long, value_parser = crate::args::at_least_one)]
    pub jobs: Option<usize>,
    /// Workers each frame's layers are split over (outputs bit-identical for any number).
    #[arg(long, default_value_t = 1, value_parser = crate::args::at_least_one)]
    pub threads: usize,
    /// Disparity (px) drawn at the warm end of disparity_color.png; default: the pair's maximum.
    #[arg(long, value_parser = crate::args::positive)]
    pub disparity_max: Option<f32>,
}

/// Times the core's stages: the instant each starts.
#[derive(Debug, Default)]
pub struct StageTimer {
    marks: Vec<(Stage, Instant)>,
}

impl Observer for StageTimer {
    fn stage(&mut self, stage: Stage) {
        self.marks.push((stage, Instant::now()));
    }
}

impl StageTimer {
    /// Each stage's duration, in the order they ran; the last one ends at `end`.
    pub fn durations(&self, end: Instant) -> Vec<(Stage, Duration)> {
        self.marks
            .iter()
            .enumerate()
            .map(|(i, &(stage, start))| {
                let stop = self.marks.get(i + 1).map_or(end, |m| m.1);
                (stage, stop.saturating_duration_since(start))
            })
            .collect()
    }
}

/// The core's view of an image.
pub fn core_image(img: &RgbImage) -> Image<'_> {
    Image {
        width: img.width() as usize,
        height: img.height() as usize,
        rgb: img.as_raw(),
    }
}

/// What one inference produced, at the input's size.
pub struct Prediction {
    pub width: u32,
    pub height: u32,
    pub disparity: Option<Vec<f32>>,
    pub labels: Option<Vec<u8>>,
}

/// Runs `model` on a pair with `scratch` (grown as needed, once the memory is known to be
/// there: [`scratch_for`]) and `observer`.
pub fn predict(
    model: &Model,
    left: &RgbImage,
    right: &RgbImage,
    scratch: &mut Vec<f32>,
    observer: &mut dyn Observer,
    exec: &dyn Executor,
) -> Result<Prediction, CliError> {
    let (w, h) = left.dimensions();
    let n = (w as usize) * (h as usize);
    let task = model.config().task;
    scratch_for(model, (w as usize, h as usize), scratch, exec)?;
    let mut disparity = task.has_stereo().then(|| vec![0.0f32; n]);
    let mut labels = task.has_semantics().then(|| vec![0u8; n]);
    let mut outputs = Outputs {
        disparity: disparity.as_deref_mut(),
        labels: labels.as_deref_mut(),
        logits: None,
    };
    model.infer_on(
        &core_image(left),
        &core_image(right),
        scratch,
        &mut outputs,
        observer,
        exec,
    )?;
    Ok(Prediction {
        width: w,
        height: h,
        disparity,
        labels,
    })
}

fn read_image(path: &Path) -> Result<RgbImage, CliError> {
    Ok(data::read_rgb(path)?)
}

pub fn run(args: &InferArgs) -> Result<(), CliError> {
    // Checked here: clap drops `requires = "data"` when --left (which conflicts with it) is given.
    if args.data.is_none() && (args.format.is_some() || args.jobs.is_some()) {
        return Err("infer: --format and --jobs apply to --data only".into());
    }
    if args.data.is_some() && args.disparity_max.is_some() {
        return Err("infer: --disparity-max applies to one pair (--left, --right) only".into());
    }
    let bytes = inspect::read_file(&args.model)?;
    let mut table = s3m_core::TensorTable::new();
    let model = inspect::load_model(&args.model, &bytes, &mut table)?;
    let header = Header::read(&args.model, &bytes)?;
    match (&args.data, &args.left, &args.right) {
        (Some(data), _, _) => run_set(args, &model, &header, data),
        (None, Some(left), Some(right)) => run_pair(args, &model, &header, left, right),
        _ => Err("infer: give --left and --right, or --data".into()),
    }
}

fn run_pair(
    args: &InferArgs,
    model: &Model,
    header: &Header,
    left_path: &Path,
    right_path: &Path,
) -> Result<(), CliError> {
    let left = read_image(left_path)?;
    let right = read_image(right_path)?;
    if left.dimensions() != right.dimensions() {
        return Err(format!(
            "{}: {}x{}, but {} is {}x{}",
            right_path.display(),
            right.width(),
            right.height(),
            left_path.display(),
            left.width(),
            left.height()
        )
        .into());
    }
    let colors = header
        .color_table()
        .map_err(|e| format!("{}: {e}", args.model.display()))?;
    output_folder(&args.out, &[])?;
    let (w, h) = left.dimensions();
    if w.min(h) < PAD_MULTIPLE as u32 {
        eprintln!(
            "warning: {}: {w}x{h} is smaller than the network's coarsest stride ({PAD_MULTIPLE} px): \
             the input is mostly padding and the results mean little",
            left_path.display()
        );
    }
    let threads = Threads::new(args.threads)?;
    let scratch_bytes = model
        .scratch_bytes_on(h as usize, w as usize, &threads)
        .map_err(|e| format!("{}: {e}", left_path.display()))?;
    let mut scratch = Vec::new();
    let mut timer = StageTimer::default();
    let start = Instant::now();
    let pred = predict(model, &left, &right, &mut scratch, &mut timer, &threads)
        .map_err(|e| format!("{}: {e}", left_path.display()))?;
    let end = Instant::now();

    let mut written = Vec::new();
    if let Some(d) = &pred.disparity {
        let path = args.out.join("disparity.png");
        save_png(&kitti_disparity_image(w, h, d), &path)?;
        written.push(path);
        let max = args.disparity_max.unwrap_or_else(|| {
            d.iter()
                .copied()
                .filter(|v| v.is_finite())
                .fold(1.0f32, f32::max)
        });
        let path = args.out.join("disparity_color.png");
        save_png(&disparity_picture(w, h, d, None, max), &path)?;
        written.push(path);
    }
    if let Some(labels) = &pred.labels {
        let path = args.out.join("labels.png");
        let gray = GrayImage::from_raw(w, h, labels.clone()).expect("one id per pixel");
        save_png(&gray, &path)?;
        written.push(path);
        let color = label_picture(w, h, labels, &colors);
        let path = args.out.join("labels_color.png");
        save_png(&color, &path)?;
        written.push(path);
        let path = args.out.join("overlay.png");
        save_png(&overlay(&left, &color, 0.5), &path)?;
        written.push(path);
    }

    outln!(
        "{}: {}x{}, {}",
        args.model.display(),
        w,
        h,
        model.config().task
    );
    outln!("  stage          ms");
    for (stage, d) in timer.durations(end) {
        outln!("  {:<12} {:>8.2}", format!("{stage:?}"), ms(d));
    }
    outln!("  {:<12} {:>8.2}", "total", ms(end - start));
    outln!("scratch: {}", bytes_and_mib(scratch_bytes));
    for path in written {
        outln!("wrote {}", path.display());
    }
    Ok(())
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// How a model's class ids become the ids of a set's semantic predictions, or why they cannot.
pub(crate) fn semantic_mapping(
    format: Format,
    classes: &[(String, [u8; 3])],
) -> Result<fn(u8) -> u8, String> {
    let table: &[Class] = format.classes().unwrap_or(&[]);
    let same = table.len() == classes.len()
        && table
            .iter()
            .zip(classes)
            .all(|(t, (name, _))| t.name == name);
    if !same {
        let names: Vec<&str> = classes.iter().map(|c| c.0.as_str()).take(3).collect();
        return Err(format!(
            "the model's {} classes ({}, …) are not the {} classes of {format} ({}, …)",
            classes.len(),
            names.join(", "),
            table.len(),
            table
                .iter()
                .take(3)
                .map(|c| c.name)
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    Ok(match format {
        // Cityscapes train id → label id (an arg-max of 19 classes always has one).
        Format::Kitti2015 => |id| cityscapes_label_id(id).unwrap_or(0),
        _ => |id| id,
    })
}

/// How long a run over a set took.
#[derive(Debug, Clone, Copy)]
pub struct SetTiming {
    pub frames: usize,
    pub jobs: usize,
    pub seconds: f64,
}

impl std::fmt::Display for SetTiming {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.frames as f64;
        write!(
            f,
            "{} frames in {:.1} s ({:.2} s per frame, {:.2} frames/s, {} jobs)",
            self.frames,
            self.seconds,
            self.seconds / n,
            n / self.seconds,
            self.jobs
        )
    }
}

/// Runs `model` on samples `0..frames` of `set` with a progress bar, `jobs` (default 1, at
/// most `frames`) at once, each with its own scratch and its layers on `exec`'s workers:
/// `frame(acc, i, sample, prediction)` adds
/// sample `i` to a fresh `identity()`, and `merge` pools them. Returns the pooled value and
/// the time it all took (reading the samples included).
pub fn over_set<A: Send>(
    model: &Model,
    set: &dyn StereoDataset,
    frames: usize,
    (jobs, exec): (Option<usize>, &(dyn Executor + Sync)),
    identity: impl Fn() -> A + Sync + Send,
    frame: impl Fn(&mut A, usize, &Sample, &Prediction) -> Result<(), CliError> + Sync + Send,
    merge: impl Fn(A, A) -> Result<A, CliError> + Sync + Send,
) -> Result<(A, SetTiming), CliError> {
    // More threads than frames would only wait (`--jobs 20000` started 20000 of them).
    let jobs = jobs.unwrap_or(1).clamp(1, frames.max(1));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| format!("{} jobs: {e}", jobs))?;
    let start = Instant::now();
    let total = pool.install(|| {
        fold_frames(
            frames,
            Vec::new,
            identity,
            |scratch, acc, i| {
                let sample = set.sample(i)?;
                let pred = predict(model, &sample.left, &sample.right, scratch, &mut (), exec)
                    .map_err(|e| format!("{}: frame {}: {e}", set.root().display(), set.id(i)))?;
                frame(acc, i, &sample, &pred)
            },
            merge,
        )
    })?;
    let timing = SetTiming {
        frames,
        jobs,
        seconds: start.elapsed().as_secs_f64(),
    };
    Ok((total, timing))
}

fn run_set(args: &InferArgs, model: &Model, header: &Header, root: &Path) -> Result<(), CliError> {
    let format = args.format.unwrap_or(Format::Kitti2015);
    let space = label_space("infer", format)?;
    let set = data::open(format, root)?;
    let task = model.config().task;
    let classes = header
        .classes()
        .map_err(|e| format!("{}: {e}", args.model.display()))?;
    let mapping = match task.has_semantics() {
        true if space.is_empty() => {
            eprintln!(
                "note: semantic/ not written: {format} has no class labels to score it against"
            );
            None
        }
        true => match semantic_mapping(format, &classes) {
            Ok(m) => Some(m),
            Err(why) => {
                eprintln!(
                    "warning: {}: semantic/ not written: {why}",
                    args.model.display()
                );
                None
            }
        },
        false => None,
    };
    let disp_dir = args.out.join("disp_0");
    let sem_dir = args.out.join("semantic");
    output_folder(&args.out, &[root])?;
    if task.has_stereo() {
        output_folder(&disp_dir, &[root])?;
    }
    if mapping.is_some() {
        output_folder(&sem_dir, &[root])?;
    }
    let threads = Threads::new(args.threads)?;
    let ((), timing) = over_set(
        model,
        set.as_ref(),
        set.len(),
        (args.jobs, &threads),
        || (),
        |(), i, _, pred| {
            let name = result_name(format, set.as_ref(), i);
            let (w, h) = (pred.width, pred.height);
            if let Some(d) = &pred.disparity {
                let path = disp_dir.join(format!("{name}.png"));
                save_png(&kitti_disparity_image(w, h, d), &path)?;
            }
            if let (Some(labels), Some(map)) = (&pred.labels, mapping) {
                let ids = labels.iter().map(|&l| map(l)).collect();
                let gray = GrayImage::from_raw(w, h, ids).expect("one id per pixel");
                save_png(&gray, &sem_dir.join(format!("{name}.png")))?;
            }
            Ok(())
        },
        |(), ()| Ok(()),
    )?;
    outln!("{timing}");
    for (dir, wrote) in [
        (&disp_dir, task.has_stereo()),
        (&sem_dir, mapping.is_some()),
    ] {
        if wrote {
            outln!("wrote {}", dir.display());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn semantic_ids_follow_the_label_space() {
        let table = |t: &[Class]| {
            t.iter()
                .map(|c| (c.name.to_string(), c.color))
                .collect::<Vec<_>>()
        };
        let city = table(&s3m_core::classes::CITYSCAPES_TRAIN);
        let vk = table(&s3m_core::classes::VKITTI2);
        let m = semantic_mapping(Format::Kitti2015, &city).unwrap();
        assert_eq!(m(0), 7, "road: train id 0, label id 7");
        assert_eq!(m(18), 33, "bicycle");
        assert_eq!(semantic_mapping(Format::Vkitti2, &vk).unwrap()(5), 5);
        let e = semantic_mapping(Format::Kitti2015, &vk).unwrap_err();
        assert!(e.contains("15 classes") && e.contains("19 classes"), "{e}");
        assert!(semantic_mapping(Format::Vkitti2, &city).is_err());
    }
}
