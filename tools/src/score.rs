//! `s3m score`: scores any matcher's output in KITTI's result layout against a ground-truth set.
//!
//! Predictions: `PRED/disp_0/<name>.png` (uint16 = disparity·256) and/or
//! `PRED/semantic/<name>.png` (8-bit label ids). `<name>` is the KITTI frame id
//! (`000000_10`) for KITTI 2015, and `{index:06}_10` in the reader's sorted order for vKITTI2.
//! KITTI semantic predictions hold Cityscapes label ids (mapped to the 19 train ids, as the
//! ground truth is); vKITTI2 ones hold vKITTI2 class ids. A modality whose folder is absent is
//! not scored; a frame missing inside a present folder is an error, so a matcher that skips
//! hard frames cannot score better for it.

use crate::CliError;
use clap::Args;
use rayon::prelude::*;
use s3m_core::classes::{Class, cityscapes_train_id};
use s3m_core::metrics::{
    ClassIou, ConfusionMatrix, MAX_DISPARITY, SegmentationMetrics, StereoAccumulator, StereoMetrics,
};
use s3m_data::output::{output_folder, save_png};
use s3m_data::pictures::error_picture;
use s3m_data::{self as data, Disparity, Format, Labels, StereoDataset};
use std::fmt::Display;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct ScoreArgs {
    /// Folder with `disp_0/` and/or `semantic/` predictions.
    #[arg(long)]
    pub pred: PathBuf,
    /// Ground-truth root (a KITTI 2015 `training/` folder or a vKITTI2 root).
    #[arg(long)]
    pub gt: PathBuf,
    /// Ground-truth format: kitti2015, vkitti2, or (disparity only) kitti2012, flyingthings3d,
    /// middlebury.
    #[arg(long, default_value = "kitti2015")]
    pub format: Format,
    /// Ground truth at or above this disparity is not counted (the paper's 192 px).
    #[arg(long, default_value_t = MAX_DISPARITY, value_parser = crate::args::positive)]
    pub max_disparity: f32,
    /// Print one JSON object instead of the tables.
    #[arg(long)]
    pub json: bool,
    /// Also each frame's own EPE, D1 and PEP>3, and their mean over frames (every frame
    /// weighs the same, however many ground-truth pixels it has).
    #[arg(long)]
    pub per_frame: bool,
    /// Also draw each frame's disparity errors, DIR/<name>.png, as KITTI's devkit does: blue
    /// well inside D1's outlier threshold (3 px and 5 %), yellow to red from it up, black
    /// without ground truth.
    #[arg(long, value_name = "DIR")]
    pub error_maps: Option<PathBuf>,
}

/// The pooled scores of a set; `None` where the modality was not scored.
pub struct Scores {
    pub frames: usize,
    pub stereo: Option<StereoMetrics>,
    pub segmentation: Option<(SegmentationMetrics, ConfusionMatrix)>,
    /// Names (and colours) of the matrix's label space.
    pub classes: Vec<Class>,
    /// Each frame's own stereo metrics, in frame order, where asked for (`--per-frame`);
    /// empty otherwise.
    pub per_frame: Vec<(String, StereoMetrics)>,
}

impl Scores {
    /// The mean over frames of each frame's EPE and D1 (every frame weighs the same, however
    /// many ground-truth pixels it has), where per-frame metrics were kept.
    pub fn frame_mean(&self) -> Option<(f64, f64)> {
        let n = self.per_frame.len();
        (n > 0).then(|| {
            let sum = |f: fn(&StereoMetrics) -> f64| {
                self.per_frame.iter().map(|(_, m)| f(m)).sum::<f64>() / n as f64
            };
            (sum(|m| m.epe), sum(|m| m.d1))
        })
    }
}

/// Name of frame `i` in KITTI's result layout.
pub fn result_name(format: Format, set: &dyn StereoDataset, i: usize) -> String {
    match format {
        Format::Kitti2015 | Format::Kitti2012 => set.id(i).to_string(),
        _ => format!("{i:06}_10"),
    }
}

/// Frame `name`'s error picture into `dir` (`--error-maps`).
pub fn error_map(
    dir: &Path,
    name: &str,
    pred: &[f32],
    gt: &Disparity,
    max: f32,
) -> Result<(), CliError> {
    let img = error_picture(gt.width, gt.height, pred, (&gt.values, &gt.valid), max);
    save_png(&img, &dir.join(format!("{name}.png")))?;
    Ok(())
}

/// The label space of a format's ground truth (empty for the stereo-only KITTI 2012,
/// FlyingThings3D and Middlebury), or why `command` does not take the format: a list file
/// names pairs without a layout for results.
pub fn label_space(command: &str, format: Format) -> Result<&'static [Class], CliError> {
    match format {
        Format::List => Err(format!(
            "{command}: --format list is not supported (kitti2015, vkitti2, kitti2012, flyingthings3d or middlebury)"
        )
        .into()),
        other => Ok(other.classes().unwrap_or(&[])),
    }
}

/// The metric accumulators of (a part of) a set; `None` where the modality is not scored.
/// The confusion matrix (33 KiB) lives on the heap: rayon's fold inlines the per-frame work
/// into every level of its split tree, and a copy or two of the matrix per level made those
/// frames 229 KiB each, so `--jobs 2` overflowed a worker's 2 MiB stack now and then.
#[derive(Clone)]
pub struct Accumulators {
    pub stereo: Option<StereoAccumulator>,
    pub seg: Option<Box<ConfusionMatrix>>,
    /// Each frame's own stereo metrics by frame index, where kept, and their disparity limit.
    frames: Option<(f32, Vec<(usize, StereoMetrics)>)>,
}

impl Accumulators {
    /// Empty accumulators: stereo below `max_disparity` where given (and each frame's own too
    /// where `per_frame`), a confusion matrix of `classes` classes where given.
    pub fn new(
        max_disparity: Option<f32>,
        classes: Option<usize>,
        per_frame: bool,
    ) -> Result<Self, CliError> {
        Ok(Accumulators {
            stereo: max_disparity.map(StereoAccumulator::new),
            seg: classes.map(ConfusionMatrix::new).transpose()?.map(Box::new),
            frames: max_disparity
                .filter(|_| per_frame)
                .map(|max| (max, Vec::new())),
        })
    }

    /// Adds frame `i`'s disparity `pred` against `gt`, where stereo is scored; `what` (the
    /// file or frame) names an error.
    pub fn add_disparity(
        &mut self,
        what: &dyn Display,
        i: usize,
        pred: &[f32],
        gt: &Disparity,
    ) -> Result<(), CliError> {
        let frames = self.frames.as_mut();
        add_to(self.stereo.as_mut(), what, |a| {
            a.add_frame(pred, &gt.values, &gt.valid)?;
            if let Some((max, frames)) = frames {
                let mut own = StereoAccumulator::new(*max);
                own.add_frame(pred, &gt.values, &gt.valid)?;
                frames.push((i, own.metrics()));
            }
            Ok(())
        })
    }

    /// Adds a frame's label ids `pred` (in the ground truth's label space) against `gt`,
    /// where segmentation is scored.
    pub fn add_labels(
        &mut self,
        what: &dyn Display,
        pred: &[u8],
        gt: &Labels,
    ) -> Result<(), CliError> {
        add_to(self.seg.as_deref_mut(), what, |m| {
            Ok(m.add_frame(&gt.ids, pred)?)
        })
    }

    /// Pools `other` (of the same modalities and label space) into these.
    pub fn merge(mut self, other: Self) -> Result<Self, CliError> {
        if let (Some(x), Some(y)) = (self.stereo.as_mut(), other.stereo.as_ref()) {
            x.merge(y);
        }
        if let (Some(x), Some(y)) = (self.seg.as_mut(), other.seg.as_ref()) {
            x.merge(y)?;
        }
        if let (Some((_, x)), Some((_, y))) = (self.frames.as_mut(), other.frames) {
            x.extend(y);
        }
        Ok(self)
    }

    /// The scores of the first `frames` frames of `set`, the matrix's classes named by
    /// `classes`. A modality that counted no ground-truth pixel (no usable disparity below the
    /// limit, every label `ignore`) is left out with a warning: its metrics were never
    /// computed, and a 0.0 would read as a perfect or a failed matcher; so is a frame without
    /// one from the per-frame rows.
    pub fn scores(self, frames: usize, classes: Vec<Class>, set: &dyn StereoDataset) -> Scores {
        let root = set.root().display();
        let mut per_frame = self.frames.map(|(_, f)| f).unwrap_or_default();
        per_frame.sort_by_key(|&(i, _)| i);
        let per_frame = per_frame
            .into_iter()
            .filter(|(_, m)| m.pixels > 0)
            .map(|(i, m)| (set.id(i).to_string(), m))
            .collect();
        let stereo = self.stereo.map(|a| a.metrics());
        if stereo.as_ref().is_some_and(|m| m.pixels == 0) {
            eprintln!("warning: {root}: no ground-truth disparity counted: stereo not scored");
        }
        if self.seg.as_ref().is_some_and(|m| m.total() == 0) {
            eprintln!("warning: {root}: no ground-truth labels counted: segmentation not scored");
        }
        Scores {
            frames,
            stereo: stereo.filter(|m| m.pixels > 0),
            segmentation: self
                .seg
                .filter(|m| m.total() > 0)
                .map(|m| (m.metrics(), *m)),
            classes,
            per_frame,
        }
    }
}

/// Runs `add` on an accumulator that is there; its error is named by `what`.
fn add_to<T>(
    acc: Option<&mut T>,
    what: &dyn Display,
    add: impl FnOnce(&mut T) -> Result<(), CliError>,
) -> Result<(), CliError> {
    acc.map_or(Ok(()), add)
        .map_err(|e| format!("{what}: {e}").into())
}

/// Folds frames `0..frames` in parallel (on the current rayon pool) with a progress bar:
/// `frame(state, acc, i)` adds frame `i` to a fresh `identity()` with the `init()` state of
/// its rayon job (a scratch buffer, say), and `merge` pools the results. The first error
/// stops the fold and is returned.
pub fn fold_frames<S, A>(
    frames: usize,
    init: impl Fn() -> S + Sync + Send,
    identity: impl Fn() -> A + Sync + Send,
    frame: impl Fn(&mut S, &mut A, usize) -> Result<(), CliError> + Sync + Send,
    merge: impl Fn(A, A) -> Result<A, CliError> + Sync + Send,
) -> Result<A, CliError>
where
    A: Send,
{
    let progress = indicatif::ProgressBar::new(frames as u64);
    let total = (0..frames)
        .into_par_iter()
        .map_init(init, |state, i| {
            let mut acc = identity();
            frame(state, &mut acc, i)?;
            progress.inc(1);
            Ok(acc)
        })
        .try_reduce(&identity, merge);
    progress.finish_and_clear();
    total
}

pub fn score(args: &ScoreArgs) -> Result<Scores, CliError> {
    let classes = label_space("score", args.format)?;
    let set = data::open(args.format, &args.gt)?;
    let disp_dir = args.pred.join("disp_0");
    let sem_dir = args.pred.join("semantic");
    // Beside the predictions (PRED/errors) is fine; among them, or in the ground truth, not.
    if let Some(dir) = &args.error_maps {
        output_folder(dir, &[&args.gt, &disp_dir, &sem_dir])?;
    }
    // A stereo-only set has no labels to score semantic/ against.
    let (score_disp, score_sem) = (disp_dir.is_dir(), sem_dir.is_dir() && !classes.is_empty());
    if !score_disp && !score_sem {
        return Err(format!(
            "{}: neither disp_0/ nor semantic/ found: nothing to score",
            args.pred.display()
        )
        .into());
    }
    let empty = Accumulators::new(
        score_disp.then_some(args.max_disparity),
        score_sem.then_some(classes.len()),
        args.per_frame,
    )?;
    let total = fold_frames(
        set.len(),
        || (),
        || empty.clone(),
        |(), part, i| score_frame(args, set.as_ref(), i, &disp_dir, &sem_dir, part),
        Accumulators::merge,
    )?;
    let scores = total.scores(set.len(), classes.to_vec(), set.as_ref());
    if scores.stereo.is_none() && scores.segmentation.is_none() {
        return Err(format!(
            "{}: no ground truth for the predictions in {}: nothing scored",
            args.gt.display(),
            args.pred.display()
        )
        .into());
    }
    Ok(scores)
}

fn score_frame(
    args: &ScoreArgs,
    set: &dyn StereoDataset,
    i: usize,
    disp_dir: &Path,
    sem_dir: &Path,
    part: &mut Accumulators,
) -> Result<(), CliError> {
    let gt = set.ground_truth(i)?;
    let name = result_name(args.format, set, i);
    if let (Some(_), Some(gt_disp)) = (&part.stereo, &gt.disparity) {
        let path = disp_dir.join(format!("{name}.png"));
        let pred = data::read_kitti_disparity(&path)?;
        check_size(
            &path,
            (pred.width, pred.height),
            (gt_disp.width, gt_disp.height),
        )?;
        part.add_disparity(&path.display(), i, &pred.values, gt_disp)?;
        if let Some(dir) = &args.error_maps {
            error_map(dir, &name, &pred.values, gt_disp, args.max_disparity)?;
        }
    }
    if let (Some(_), Some(gt_labels)) = (&part.seg, &gt.labels) {
        let path = sem_dir.join(format!("{name}.png"));
        let (w, h, mut ids) = data::read_png_u8_gray(&path)?;
        check_size(&path, (w, h), (gt_labels.width, gt_labels.height))?;
        if args.format == Format::Kitti2015 {
            ids.iter_mut().for_each(|id| *id = cityscapes_train_id(*id));
        }
        part.add_labels(&path.display(), &ids, gt_labels)?;
    }
    Ok(())
}

fn check_size(path: &Path, found: (u32, u32), expected: (u32, u32)) -> Result<(), CliError> {
    if found == expected {
        Ok(())
    } else {
        Err(format!(
            "{}: prediction is {}x{}, ground truth is {}x{}",
            path.display(),
            found.0,
            found.1,
            expected.0,
            expected.1
        )
        .into())
    }
}

/// One JSON object whose keys are the metric names (rates in percent, EPE in px).
pub fn to_json(s: &Scores) -> serde_json::Value {
    let mut o = serde_json::Map::new();
    o.insert("frames".into(), s.frames.into());
    if let Some(m) = &s.stereo {
        for (k, v) in [
            ("epe", m.epe),
            ("pep1", m.pep1),
            ("pep3", m.pep3),
            ("d1", m.d1),
        ] {
            o.insert(k.into(), v.into());
        }
        o.insert("stereo_pixels".into(), m.pixels.into());
    }
    if let Some((m, matrix)) = &s.segmentation {
        for (k, v) in [
            ("acc", m.acc),
            ("macc", m.macc),
            ("miou", m.miou),
            ("fwiou", m.fwiou),
            ("precision", m.precision_weighted),
            ("recall", m.recall_weighted),
            ("f1", m.f1_weighted),
            ("precision_macro", m.precision_macro),
            ("recall_macro", m.recall_macro),
            ("f1_macro", m.f1_macro),
        ] {
            o.insert(k.into(), v.into());
        }
        o.insert("seg_pixels".into(), m.pixels.into());
        let iou: serde_json::Map<_, _> = (0..matrix.classes())
            .filter_map(|c| {
                Some((
                    s.classes.get(c)?.name.to_string(),
                    (100.0 * matrix.iou(c)?).into(),
                ))
            })
            .collect();
        o.insert("iou".into(), iou.into());
    }
    if let Some((epe, d1)) = s.frame_mean() {
        let rows: Vec<serde_json::Value> = s
            .per_frame
            .iter()
            .map(|(name, m)| serde_json::json!({"frame": name, "epe": m.epe, "d1": m.d1, "pep3": m.pep3, "stereo_pixels": m.pixels}))
            .collect();
        o.insert("per_frame".into(), rows.into());
        o.insert(
            "frame_mean".into(),
            serde_json::json!({"epe": epe, "d1": d1}),
        );
    }
    o.into()
}

/// The paper-style tables, as `s3m score`, `s3m eval` and `s3m parity` print them (and
/// docs/results.md quotes them: tests/tests/results.rs compares the text).
pub struct Tables<'a>(pub &'a Scores);

impl Display for Tables<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = self.0;
        writeln!(f, "{} frames", s.frames)?;
        if let Some(m) = &s.stereo {
            writeln!(f, "{m}")?;
        }
        if let Some((m, matrix)) = &s.segmentation {
            writeln!(f, "{m}")?;
            let classes = &s.classes;
            writeln!(f, "{}", ClassIou { matrix, classes })?;
        }
        if let Some((epe, d1)) = s.frame_mean() {
            writeln!(f, "per frame (stereo)")?;
            writeln!(
                f,
                "  {:<40} {:>9} {:>8} {:>8} {:>9}",
                "frame", "EPE px", "D1 %", "PEP>3 %", "pixels"
            )?;
            for (name, m) in &s.per_frame {
                writeln!(
                    f,
                    "  {name:<40} {:>9.3} {:>8.2} {:>8.2} {:>9}",
                    m.epe, m.d1, m.pep3, m.pixels
                )?;
            }
            writeln!(f, "  {:<40} {epe:>9.3} {d1:>8.2}", "mean of frames")?;
        }
        Ok(())
    }
}

/// Prints one JSON object ([`to_json`]) or the tables ([`print_tables`]).
pub fn print_scores(s: &Scores, json: bool) {
    if json {
        outln!("{}", to_json(s));
    } else {
        out!("{}", Tables(s));
    }
}

pub fn run(args: &ScoreArgs) -> Result<(), CliError> {
    print_scores(&score(args)?, args.json);
    Ok(())
}
