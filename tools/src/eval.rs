//! `s3m eval`: runs the core over a whole dataset and scores it against the reader's ground
//! truth directly (nothing is written), with the metrics and tables of `s3m score`.
//!
//! The model's disparity is scored as the core returns it (f32, no KITTI PNG16 quantisation or
//! clamping, as training validation does), over the valid ground-truth pixels below
//! `--max-disparity`. Its arg-max labels are ids of its own label space (the file's `classes`),
//! compared with the reader's ids of the set's training label space (KITTI 2015: the 19
//! Cityscapes train ids; vKITTI2: its 15 classes; 255 ignored) in one confusion matrix over the
//! set. A model with another number of classes than the set is an error; one with the same
//! number but other names gets a warning, and its own names in the tables.

use crate::CliError;
use crate::infer::{SetTiming, over_set, semantic_mapping};
use crate::inspect;
use crate::score::{Accumulators, Scores, error_map, label_space, print_scores, result_name};
use clap::Args;
use s3m_core::classes::Class;
use s3m_core::exec::Serial;
use s3m_core::metrics::MAX_DISPARITY;
use s3m_data::output::output_folder;
use s3m_data::weights::Header;
use s3m_data::{self as data, Format};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// The weight file (`.safetensors`).
    #[arg(long)]
    pub model: PathBuf,
    /// Dataset root (a KITTI 2015 `training/` folder or a vKITTI2 root).
    #[arg(long)]
    pub data: PathBuf,
    /// Format of --data: kitti2015, vkitti2, or (disparity only) kitti2012, flyingthings3d,
    /// middlebury.
    #[arg(long, default_value = "kitti2015")]
    pub format: Format,
    /// Ground truth at or above this disparity is not counted (the paper's 192 px).
    #[arg(long, default_value_t = MAX_DISPARITY, value_parser = crate::args::positive)]
    pub max_disparity: f32,
    /// Print one JSON object (the keys of `s3m score --json`) instead of the tables.
    #[arg(long)]
    pub json: bool,
    /// Only the first N samples, in the reader's order.
    #[arg(long, value_parser = crate::args::at_least_one)]
    pub limit: Option<usize>,
    /// Frames run at once, each on one thread with its own scratch (default 1).
    #[arg(long, value_parser = crate::args::at_least_one)]
    pub jobs: Option<usize>,
    /// Also each frame's own EPE, D1 and PEP>3, and their mean over frames (every frame
    /// weighs the same, however many ground-truth pixels it has).
    #[arg(long)]
    pub per_frame: bool,
    /// Also draw each frame's disparity errors, DIR/<name>.png (`s3m score --error-maps`).
    #[arg(long, value_name = "DIR")]
    pub error_maps: Option<PathBuf>,
}

/// The class table of a semantic model's label space: its own names and colours (the set's
/// static names where they agree). An error names the file when the model has another number
/// of classes than the set's `space`.
fn model_classes(
    path: &Path,
    format: Format,
    space: &'static [Class],
    classes: Vec<(String, [u8; 3])>,
) -> Result<Vec<Class>, CliError> {
    if let Err(why) = semantic_mapping(format, &classes) {
        if classes.len() != space.len() {
            return Err(format!(
                "{}: {why}: its labels cannot be compared with the ground truth",
                path.display()
            )
            .into());
        }
        eprintln!(
            "warning: {}: {why}; ids are compared as they are",
            path.display()
        );
    }
    Ok(classes
        .into_iter()
        .zip(space)
        .map(|((name, color), known)| Class {
            name: match name == known.name {
                true => known.name,
                // A few bytes once per run, for the core's `&'static` class tables.
                false => Box::leak(name.into_boxed_str()),
            },
            color,
        })
        .collect())
}

/// Runs the model over the set and pools the metrics.
pub fn evaluate(args: &EvalArgs) -> Result<(Scores, SetTiming), CliError> {
    let space = label_space("eval", args.format)?;
    let bytes = inspect::read_file(&args.model)?;
    let mut table = s3m_core::TensorTable::new();
    let model = inspect::load_model(&args.model, &bytes, &mut table)?;
    let header = Header::read(&args.model, &bytes)?;
    let task = model.config().task;
    // A stereo-only set (no label space) scores the disparity alone.
    let semantic = task.has_semantics() && !space.is_empty();
    let classes = match semantic {
        true => {
            let classes = header
                .classes()
                .map_err(|e| format!("{}: {e}", args.model.display()))?;
            model_classes(&args.model, args.format, space, classes)?
        }
        false => Vec::new(),
    };
    let set = data::open(args.format, &args.data)?;
    if let Some(dir) = &args.error_maps {
        output_folder(dir, &[&args.data])?;
    }
    let frames = args.limit.map_or(set.len(), |n| n.min(set.len()));
    let empty = Accumulators::new(
        task.has_stereo().then_some(args.max_disparity),
        semantic.then_some(classes.len()),
        args.per_frame,
    )?;
    let (total, timing) = over_set(
        &model,
        set.as_ref(),
        frames,
        (args.jobs, &Serial),
        || empty.clone(),
        |acc: &mut Accumulators, i, sample, pred| {
            let frame = || format!("{}: frame {}", set.root().display(), set.id(i));
            if let (Some(d), Some(gt)) = (&pred.disparity, &sample.gt.disparity) {
                acc.add_disparity(&frame(), i, d, gt)?;
                if let Some(dir) = &args.error_maps {
                    let name = result_name(args.format, set.as_ref(), i);
                    error_map(dir, &name, d, gt, args.max_disparity)?;
                }
            }
            if let (Some(ids), Some(gt)) = (&pred.labels, &sample.gt.labels) {
                acc.add_labels(&frame(), ids, gt)?;
            }
            Ok(())
        },
        Accumulators::merge,
    )?;
    // A modality the set has no ground truth for is not scored (as in training validation).
    Ok((total.scores(frames, classes, set.as_ref()), timing))
}

pub fn run(args: &EvalArgs) -> Result<(), CliError> {
    let (scores, timing) = evaluate(args)?;
    print_scores(&scores, args.json);
    // stdout stays one JSON object with --json.
    match args.json {
        true => eprintln!("{timing}"),
        false => outln!("{timing}"),
    }
    Ok(())
}
