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
use s3m_trainer::data::{self, Format, StereoDataset};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct ScoreArgs {
    /// Folder with `disp_0/` and/or `semantic/` predictions.
    #[arg(long)]
    pub pred: PathBuf,
    /// Ground-truth root (a KITTI 2015 `training/` folder or a vKITTI2 root).
    #[arg(long)]
    pub gt: PathBuf,
    /// Ground-truth format: kitti2015 or vkitti2.
    #[arg(long, default_value = "kitti2015")]
    pub format: Format,
    /// Ground truth at or above this disparity is not counted (the paper's 192 px).
    #[arg(long, default_value_t = MAX_DISPARITY)]
    pub max_disparity: f32,
    /// Print one JSON object instead of the tables.
    #[arg(long)]
    pub json: bool,
}

/// The pooled scores of a set; `None` where the modality was not scored.
pub struct Scores {
    pub frames: usize,
    pub stereo: Option<StereoMetrics>,
    pub segmentation: Option<(SegmentationMetrics, ConfusionMatrix)>,
    pub classes: &'static [Class],
}

/// Name of frame `i` in KITTI's result layout.
pub fn result_name(format: Format, set: &dyn StereoDataset, i: usize) -> String {
    match format {
        Format::Kitti2015 | Format::Kitti2012 => set.id(i).to_string(),
        _ => format!("{i:06}_10"),
    }
}

/// Accumulators of one part of the set; `None` where the modality is not scored.
#[derive(Clone)]
struct Partial {
    stereo: Option<StereoAccumulator>,
    seg: Option<ConfusionMatrix>,
}

pub fn score(args: &ScoreArgs) -> Result<Scores, CliError> {
    let classes = match args.format {
        Format::Kitti2015 | Format::Vkitti2 => args.format.classes().unwrap_or(&[]),
        other => {
            return Err(format!(
                "score: --format {} is not supported (kitti2015 or vkitti2)",
                other.name()
            )
            .into());
        }
    };
    let set = data::open(args.format, &args.gt)?;
    let disp_dir = args.pred.join("disp_0");
    let sem_dir = args.pred.join("semantic");
    let (score_disp, score_sem) = (disp_dir.is_dir(), sem_dir.is_dir());
    if !score_disp && !score_sem {
        return Err(format!(
            "{}: neither disp_0/ nor semantic/ found: nothing to score",
            args.pred.display()
        )
        .into());
    }
    let empty = Partial {
        stereo: score_disp.then(|| StereoAccumulator::new(args.max_disparity)),
        seg: if score_sem {
            Some(ConfusionMatrix::new(classes.len())?)
        } else {
            None
        },
    };
    let progress = indicatif::ProgressBar::new(set.len() as u64);
    let total = (0..set.len())
        .into_par_iter()
        .map(|i| {
            let mut part = empty.clone();
            score_frame(args, set.as_ref(), i, &disp_dir, &sem_dir, &mut part)?;
            progress.inc(1);
            Ok(part)
        })
        .try_reduce(
            || empty.clone(),
            |mut a, b| -> Result<Partial, CliError> {
                if let (Some(x), Some(y)) = (a.stereo.as_mut(), b.stereo.as_ref()) {
                    x.merge(y);
                }
                if let (Some(x), Some(y)) = (a.seg.as_mut(), b.seg.as_ref()) {
                    x.merge(y)?;
                }
                Ok(a)
            },
        );
    progress.finish_and_clear();
    let total = total?;
    Ok(Scores {
        frames: set.len(),
        stereo: total.stereo.map(|a| a.metrics()),
        segmentation: total.seg.map(|m| (m.metrics(), m)),
        classes,
    })
}

fn score_frame(
    args: &ScoreArgs,
    set: &dyn StereoDataset,
    i: usize,
    disp_dir: &Path,
    sem_dir: &Path,
    part: &mut Partial,
) -> Result<(), CliError> {
    let gt = set.ground_truth(i)?;
    let name = result_name(args.format, set, i);
    if let (Some(acc), Some(gt_disp)) = (part.stereo.as_mut(), &gt.disparity) {
        let path = disp_dir.join(format!("{name}.png"));
        let pred = data::read_kitti_disparity(&path)?;
        check_size(
            &path,
            (pred.width, pred.height),
            (gt_disp.width, gt_disp.height),
        )?;
        acc.add_frame(&pred.values, &gt_disp.values, &gt_disp.valid)?;
    }
    if let (Some(matrix), Some(gt_labels)) = (part.seg.as_mut(), &gt.labels) {
        let path = sem_dir.join(format!("{name}.png"));
        let (w, h, mut ids) = data::read_png_u8_gray(&path)?;
        check_size(&path, (w, h), (gt_labels.width, gt_labels.height))?;
        if args.format == Format::Kitti2015 {
            ids.iter_mut().for_each(|id| *id = cityscapes_train_id(*id));
        }
        matrix.add_frame(&gt_labels.ids, &ids)?;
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
    o.into()
}

/// The paper-style tables.
pub fn print_tables(s: &Scores) {
    println!("{} frames", s.frames);
    if let Some(m) = &s.stereo {
        println!("{m}");
    }
    if let Some((m, matrix)) = &s.segmentation {
        println!("{m}");
        println!(
            "{}",
            ClassIou {
                matrix,
                classes: s.classes
            }
        );
    }
}

pub fn run(args: &ScoreArgs) -> Result<(), CliError> {
    let scores = score(args)?;
    if args.json {
        println!("{}", to_json(&scores));
    } else {
        print_tables(&scores);
    }
    Ok(())
}
