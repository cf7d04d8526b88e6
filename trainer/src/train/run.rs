//! The training loop. Everything a step does is a function of (seed, step), so a run resumed
//! from a checkpoint replays exactly what the uninterrupted run would have done. Burn's CPU
//! random generator is global to the process, so one process trains one run at a time.

use super::checkpoint::{self, State};
use super::clip::clip_global_norm;
use super::evaluate::evaluate;
use super::loader::{LoaderConfig, Prefetch};
use super::precision::{self, LossScale, TrainPrecision};
use super::schedule::OneCycle;
use super::step::passes;
use crate::augment::{AugmentConfig, augment};
use crate::config::{ModelConfig, PAD_MULTIPLE, Task};
use crate::import;
use crate::loss::LossConfig;
use crate::model::blocks::BatchStatistics;
use crate::model::network::S3mNet;
use burn::module::Module;
use burn::optim::AdamWConfig;
use burn::tensor::Device;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use s3m_data::{self as data, Format, Sample, StereoDataset};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::fs::{self, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// AdamW and its schedule (decision 11).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimConfig {
    pub lr: f64,
    pub weight_decay: f32,
    pub epsilon: f32,
    /// Global gradient-norm limit.
    pub clip: f64,
    /// Warm-up share of the one-cycle schedule.
    pub pct_start: f64,
}

impl Default for OptimConfig {
    fn default() -> Self {
        Self {
            lr: 2e-4,
            weight_decay: 1e-5,
            epsilon: 1e-8,
            clip: 1.0,
            pct_start: 0.01,
        }
    }
}

/// A whole training run; stored as `RUN/config.json` so `--resume` needs nothing else.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    pub model: ModelConfig,
    pub loss: LossConfig,
    /// `None` trains on the images as they are (padded to 32 by the network; with batch > 1
    /// the set must be one size).
    pub augment: Option<AugmentConfig>,
    pub optim: OptimConfig,
    /// Which batch norms learn statistics while training. Runs stored before this field
    /// existed trained with fixed statistics and resume that way.
    #[serde(default = "fixed_statistics")]
    pub batch_statistics: BatchStatistics,
    /// Start from the weights of this checkpoint folder (for example a model pre-trained on a
    /// pure-matching set, as RAFT-Stereo starts KITTI from SceneFlow); the optimiser and the
    /// schedule start fresh. Its network must equal `model`. A run folder given on the command
    /// line is stored as its latest checkpoint, so the run stays reproducible.
    #[serde(default)]
    pub init: Option<PathBuf>,
    /// The stereo branch from this RAFT-Stereo checkpoint (of `model`'s geometry, e.g. the
    /// `raft-realtime` or `raft-sceneflow` preset; [`crate::import::raft_stereo`]), loaded
    /// after `init`. Read
    /// at the start of a new run only.
    #[serde(default)]
    pub raft_stereo: Option<PathBuf>,
    /// E^D from this torchvision ResNet state dict (decision 3; [`crate::import::resnet`]),
    /// loaded after `init`; `model`'s E^D must have the file's geometry (`s3m-train train
    /// --ed-init` gives it that). Read at the start of a new run only.
    #[serde(default)]
    pub ed_init: Option<PathBuf>,
    pub steps: usize,
    /// Samples per forward pass (the batch norms that learn statistics see this many).
    pub batch: usize,
    /// Forward passes whose gradients are summed (each loss weighted 1/accumulate) before one
    /// optimiser step: a step sees batch × accumulate samples. Runs stored before this field
    /// existed took one.
    #[serde(default = "one")]
    pub accumulate: usize,
    /// The type of activations and their gradients (`train::precision`); master weights stay
    /// f32. Runs stored before this field existed trained in f32.
    #[serde(default)]
    pub precision: TrainPrecision,
    pub seed: u64,
    pub data: PathBuf,
    pub format: Format,
    /// Share of the set (its last samples in sorted order) held out for validation.
    pub val_fraction: f64,
    /// Validate every this many steps (0: never) on at most `val_frames` held-out frames.
    pub val_every: usize,
    pub val_frames: usize,
    pub checkpoint_every: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("{0}")]
    Config(String),
    #[error(transparent)]
    Data(#[from] data::DataError),
    #[error(transparent)]
    Checkpoint(#[from] checkpoint::CheckpointError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// One logged training step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepLog {
    pub step: usize,
    pub loss: f64,
    pub loss_segmentation: f64,
    pub loss_stereo: f64,
    pub grad_norm: f64,
    pub lr: f64,
    /// EPE (px) and mIoU (%) of this step's batch, where it has that ground truth.
    pub epe: Option<f64>,
    pub miou: Option<f64>,
    /// f16 training: the loss scale this step's backward used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_scale: Option<f64>,
    /// The step's gradients were not finite and the optimiser skipped it (f16: an overflow,
    /// and the loss scale halves; otherwise a diverged step, which would poison every weight).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub skipped: bool,
}

/// A new run with its configuration, or the continuation of the run in the output folder
/// from its latest checkpoint with the configuration stored there.
#[derive(Debug, Clone, Copy)]
pub enum Start<'a> {
    New(&'a TrainConfig),
    Resume,
}

/// How one call of [`train`] runs.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Stop after this many steps of this call (tests simulate a killed run with it).
    pub stop_after: Option<usize>,
    pub progress: bool,
    /// Decoding and augmentation threads (they do not change what is trained on).
    pub loader: LoaderConfig,
    /// Devices besides `train`'s own that each take a shard of every batch (data parallel:
    /// train::step); empty, the one device does all.
    pub replicas: Vec<Device>,
}

fn one() -> usize {
    1
}

fn fixed_statistics() -> BatchStatistics {
    BatchStatistics::Fixed
}

impl TrainConfig {
    /// Everything that can be checked before the first step, with what to change.
    pub fn check(&self, set: &dyn StereoDataset) -> Result<(), TrainError> {
        let bad = |m: String| Err(TrainError::Config(m));
        self.model
            .validate()
            .map_err(|e| TrainError::Config(e.to_string()))?;
        self.loss
            .validate()
            .map_err(|e| TrainError::Config(e.to_string()))?;
        if let Some(a) = &self.augment
            && a.crop.iter().any(|&c| c == 0 || c % PAD_MULTIPLE != 0)
        {
            let fix = a
                .crop
                .map(|c| c.div_ceil(PAD_MULTIPLE).max(1) * PAD_MULTIPLE);
            return bad(format!(
                "crop {}x{} is not a multiple of {PAD_MULTIPLE}: the decoder's levels would not meet; use e.g. --crop {}x{}",
                a.crop[0], a.crop[1], fix[0], fix[1]
            ));
        }
        if self.steps == 0 || self.batch == 0 || self.accumulate == 0 {
            return bad("--steps, --batch and --accumulate must be at least 1".into());
        }
        if set.is_empty() {
            return bad(format!("{}: the set is empty", set.root().display()));
        }
        if self.model.task != Task::StereoOnly
            && let Some(classes) = self.format.classes()
            && classes.len() != self.model.classes
        {
            return bad(format!(
                "the model has {} classes but {} data has {}; set classes to {}",
                self.model.classes,
                self.format.name(),
                classes.len(),
                classes.len()
            ));
        }
        if self.model.task == Task::StereoOnly && set.ground_truth(0)?.disparity.is_none() {
            return bad(format!(
                "{}: no disparity ground truth for a stereo-only model",
                set.root().display()
            ));
        }
        Ok(())
    }

    /// Indices of the training and validation samples.
    pub fn split(&self, n: usize) -> (Vec<usize>, Vec<usize>) {
        let held = if n < 2 {
            0
        } else {
            ((n as f64 * self.val_fraction).ceil() as usize).clamp(1, n - 1)
        };
        let train: Vec<usize> = (0..n - held).collect();
        let val: Vec<usize> = if held == 0 {
            train.clone()
        } else {
            (n - held..n).collect()
        };
        (train, val)
    }
}

/// The sample indices of micro-batch `u`: epoch-wise shuffles drawn from the seed.
fn batch_indices(train: &[usize], batch: usize, seed: u64, u: usize) -> Vec<usize> {
    (0..batch)
        .map(|b| {
            let k = u * batch + b;
            let (epoch, pos) = (k / train.len(), k % train.len());
            let mut order = train.to_vec();
            order.shuffle(&mut ChaCha8Rng::seed_from_u64(
                seed ^ (epoch as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            ));
            order[pos]
        })
        .collect()
}

/// The samples of micro-batch `u` (the `m`-th forward pass of step `s` is `u = s·accumulate +
/// m`), decoded and augmented: a function of the seed and `u` only.
fn micro_batch(
    cfg: &TrainConfig,
    set: &dyn StereoDataset,
    train: &[usize],
    u: usize,
) -> Result<Vec<Sample>, data::DataError> {
    batch_indices(train, cfg.batch, cfg.seed, u)
        .into_iter()
        .enumerate()
        .map(|(b, i)| {
            let s = set.sample(i)?;
            Ok(match &cfg.augment {
                Some(a) => {
                    let mut rng = ChaCha8Rng::seed_from_u64(
                        cfg.seed.wrapping_add((u * cfg.batch + b) as u64),
                    );
                    augment(&s, a, &mut rng)
                }
                None => s,
            })
        })
        .collect()
}

/// Trains (or continues) the run in `out`; returns the steps done by this call.
pub fn train(
    start: Start,
    out: &Path,
    opts: &RunOptions,
    device: &Device,
) -> Result<Vec<StepLog>, TrainError> {
    let resume = matches!(start, Start::Resume);
    let mut cfg = match start {
        Start::New(cfg) => cfg.clone(),
        Start::Resume => read_config(out)?,
    };
    if resume && cfg.steps == 0 {
        return Err(TrainError::Config(format!(
            "{} holds imported weights (s3m-train import), not a run to continue; train from them with --init {0}",
            out.display()
        )));
    }
    let set = data::open(cfg.format, &cfg.data)?;
    cfg.check(set.as_ref())?;
    let imports = match resume {
        false => Some(Imports::open(&mut cfg)?),
        true => None,
    };
    precision::check(cfg.precision, device).map_err(TrainError::Config)?;
    if !resume {
        create_run(out, &cfg)?;
    }
    device.seed(cfg.seed);
    let train_device = device.clone().autodiff();
    let devices: Vec<Device> = std::iter::once(train_device.clone())
        .chain(opts.replicas.iter().map(|d| d.clone().autodiff()))
        .collect();
    if devices.len() > cfg.batch {
        return Err(TrainError::Config(format!(
            "--batch {} is smaller than the {} devices: each device needs a sample of every batch",
            cfg.batch,
            devices.len()
        )));
    }
    let mut model = S3mNet::new(&cfg.model, &train_device)
        .map_err(|e| TrainError::Config(e.to_string()))?
        .with_batch_statistics(cfg.batch_statistics);
    let mut optim = AdamWConfig::new()
        .with_epsilon(cfg.optim.epsilon)
        .with_weight_decay(cfg.optim.weight_decay)
        .init();
    let (mut start, mut scale) = (0, LossScale::new(cfg.precision));
    match (checkpoint::latest(out)?.filter(|_| resume), imports) {
        (Some(dir), _) => {
            let (m, o, state) = checkpoint::load(&dir, model, optim)?;
            (model, optim, start) = (m, o, state.step);
            scale = state.loss_scale.unwrap_or(scale);
        }
        (None, Some(imports)) => model = imports.load(model, &cfg)?,
        (None, None) => {}
    }
    let log_path = out.join("log.jsonl");
    truncate_log(&log_path, start)?;
    let mut log = OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(io(&log_path))?;
    let (train_idx, val_idx) = cfg.split(set.len());
    let schedule = OneCycle::for_run(cfg.optim.lr, cfg.steps, cfg.optim.pct_start);
    let end = opts
        .stop_after
        .map_or(cfg.steps, |n| (start + n).min(cfg.steps));
    let bar = progress_bar(opts.progress, start, cfg.steps);
    let mut done = Vec::new();
    let t0 = Instant::now();
    let micro = cfg.accumulate;
    let make = |u: usize| micro_batch(&cfg, set.as_ref(), &train_idx, u);
    std::thread::scope(|scope| -> Result<(), TrainError> {
        let mut loader = Prefetch::spawn(scope, start * micro..end * micro, opts.loader, &make);
        for step in start..end {
            let lr = schedule.lr(step);
            let micro_batches = (0..micro).map(|_| {
                loader
                    .next_item()
                    .ok_or_else(|| TrainError::Config("the data loader stopped".into()))?
                    .map_err(TrainError::from)
            });
            let p = passes(&model, &devices, micro_batches, &cfg, scale.scale)?;
            let mut entry = StepLog {
                step: step + 1,
                loss: p.losses[0],
                loss_segmentation: p.losses[1],
                loss_stereo: p.losses[2],
                grad_norm: 0.0,
                lr,
                epe: p.epe,
                miou: p.miou,
                loss_scale: scale.recorded().map(|s| s.scale),
                skipped: false,
            };
            if let Some(mut grads) = p.grads {
                entry.grad_norm = clip_global_norm(&model, &mut grads, cfg.optim.clip, scale.scale);
                entry.skipped = !scale.update(entry.grad_norm.is_finite());
                if !entry.skipped {
                    model = optim.step(lr, model, grads);
                }
            }
            writeln!(log, "{}", serde_json::to_string(&entry).unwrap_or_default())
                .map_err(io(&log_path))?;
            if let Some(bar) = &bar {
                let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
                bar.set_message(format!(
                    "loss {:.4}  EPE {}  mIoU {}",
                    entry.loss,
                    show(entry.epe),
                    show(entry.miou)
                ));
                bar.inc(1);
            }
            done.push(entry);
            let finished = step + 1;
            if cfg.val_every > 0 && finished % cfg.val_every == 0 {
                let frames: Vec<usize> = val_idx
                    .iter()
                    .copied()
                    .take(cfg.val_frames.max(1))
                    .collect();
                let ev = evaluate(&model.valid(), set.as_ref(), &frames, device)?;
                let mut line = json!({ "step": finished, "split": "val", "frames": ev.frames });
                if let Some(m) = ev.stereo {
                    line["epe"] = m.epe.into();
                    line["pep1"] = m.pep1.into();
                    line["pep3"] = m.pep3.into();
                    line["d1"] = m.d1.into();
                }
                if let Some((m, _)) = ev.segmentation {
                    line["acc"] = m.acc.into();
                    line["miou"] = m.miou.into();
                }
                writeln!(log, "{line}").map_err(io(&log_path))?;
                if let Some(bar) = &bar {
                    bar.println(format!("validation at step {finished}: {line}"));
                }
            }
            if finished == cfg.steps
                || (cfg.checkpoint_every > 0 && finished % cfg.checkpoint_every == 0)
            {
                let loss_scale = scale.recorded();
                checkpoint::save(
                    out,
                    &model,
                    &optim,
                    &State {
                        step: finished,
                        loss_scale,
                    },
                )?;
            }
        }
        Ok(())
    })?;
    if let Some(bar) = bar {
        bar.finish_with_message(format!(
            "{} steps in {:.1} s",
            done.len(),
            t0.elapsed().as_secs_f64()
        ));
    }
    Ok(done)
}

/// The configuration a run stored when it started.
fn read_config(run: &Path) -> Result<TrainConfig, TrainError> {
    let path = run.join("config.json");
    let text = fs::read_to_string(&path).map_err(io(&path))?;
    serde_json::from_str(&text).map_err(|e| TrainError::Config(format!("{}: {e}", path.display())))
}

/// Drops log lines of steps after `step` (a killed run's steps past its last checkpoint are
/// redone on resume, and logged again).
fn truncate_log(path: &Path, step: usize) -> Result<(), TrainError> {
    let Ok(file) = fs::File::open(path) else {
        return Ok(());
    };
    let kept: Vec<String> = BufReader::new(file)
        .lines()
        .map_while(Result::ok)
        .filter(|l| {
            serde_json::from_str::<serde_json::Value>(l)
                .ok()
                .and_then(|v| v["step"].as_u64())
                .is_some_and(|s| s as usize <= step)
        })
        .collect();
    let text = kept.iter().map(|l| format!("{l}\n")).collect::<String>();
    checkpoint::write_atomic(path, text.as_bytes()).map_err(TrainError::from)
}

fn progress_bar(show: bool, start: usize, steps: usize) -> Option<indicatif::ProgressBar> {
    show.then(|| {
        let bar = indicatif::ProgressBar::new(steps as u64).with_position(start as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} steps  {elapsed_precise} (eta {eta})  {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    })
}

/// A new run's files, opened and checked before its folder is made: its `init` checkpoint
/// (stored as the folder it names) and the public weights it imports.
pub(crate) struct Imports {
    raft_stereo: Option<import::Checkpoint>,
    ed_init: Option<import::Checkpoint>,
}

impl Imports {
    pub(crate) fn open(cfg: &mut TrainConfig) -> Result<Self, TrainError> {
        if let Some(init) = &cfg.init {
            cfg.init = Some(same_network(init, &cfg.model)?);
        }
        let ed_init = match &cfg.ed_init {
            Some(path) => {
                Some(import::resnet::open_for(path, &cfg.model).map_err(TrainError::Config)?)
            }
            None => None,
        };
        let raft_stereo = match &cfg.raft_stereo {
            Some(path) => Some(import::Checkpoint::open(path).map_err(TrainError::Config)?),
            None => None,
        };
        Ok(Self {
            raft_stereo,
            ed_init,
        })
    }

    /// `model` with the start's weights: `init`'s, then the RAFT-Stereo and ResNet files'.
    pub(crate) fn load(self, mut model: S3mNet, cfg: &TrainConfig) -> Result<S3mNet, TrainError> {
        if let Some(init) = &cfg.init {
            model = load_weights(model, init)?;
        }
        if let Some(ckpt) = &self.raft_stereo {
            model = import::raft_stereo::load(model, ckpt).map_err(TrainError::Config)?;
        }
        if let Some(ckpt) = &self.ed_init {
            model = import::resnet::load_into(model, ckpt).map_err(TrainError::Config)?;
        }
        Ok(model)
    }
}

/// Makes the folder of a new run in `out` and stores `cfg` there; refuses a folder that
/// already holds one.
pub(crate) fn create_run(out: &Path, cfg: &TrainConfig) -> Result<(), TrainError> {
    if checkpoint::latest(out)?.is_some() {
        return Err(TrainError::Config(format!(
            "{} already holds a run; continue it with --resume, or choose another --out",
            out.display()
        )));
    }
    fs::create_dir_all(out).map_err(io(out))?;
    let json = serde_json::to_vec_pretty(cfg).map_err(|e| TrainError::Config(e.to_string()))?;
    checkpoint::write_atomic(&out.join("config.json"), &json)?;
    Ok(())
}

/// A run folder (its latest checkpoint) or a checkpoint folder: the checkpoint and its run's
/// config.
fn checkpoint_of(path: &Path) -> Result<(PathBuf, TrainConfig), TrainError> {
    if path.join("config.json").is_file() {
        let dir = checkpoint::latest(path)?.ok_or_else(|| {
            TrainError::Config(format!("{}: the run has no checkpoint yet", path.display()))
        })?;
        return Ok((dir, read_config(path)?));
    }
    if !path.join("state.json").is_file() {
        return Err(TrainError::Config(format!(
            "{}: neither a training run (no config.json) nor a checkpoint folder (no state.json)",
            path.display()
        )));
    }
    let run = path
        .parent()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .unwrap_or_default();
    Ok((path.to_path_buf(), read_config(&run)?))
}

/// The network of the run or checkpoint folder `path` (for a run started from it).
pub fn network_of(path: &Path) -> Result<ModelConfig, TrainError> {
    Ok(checkpoint_of(path)?.1.model)
}

/// The checkpoint that `path` names, if its run built the network `cfg`.
fn same_network(path: &Path, cfg: &ModelConfig) -> Result<PathBuf, TrainError> {
    let (dir, theirs) = checkpoint_of(path)?;
    let theirs = theirs.model;
    if &theirs != cfg {
        return Err(TrainError::Config(format!(
            "{}: its network ({} {}) is not this run's ({} {}); a start needs the same preset, task, classes and knobs",
            dir.display(),
            theirs.preset,
            theirs.task,
            cfg.preset,
            cfg.task
        )));
    }
    Ok(dir)
}

/// `model` with the weights of checkpoint folder `dir`.
fn load_weights(model: S3mNet, dir: &Path) -> Result<S3mNet, TrainError> {
    let model_path = dir.join("model.bpk");
    model
        .try_load_file(&model_path)
        .map_err(|e| TrainError::Config(format!("{}: {e}", model_path.display())))
}

/// Loads the weights of a run's latest checkpoint (or a checkpoint folder) for evaluation.
pub fn load_model(path: &Path, device: &Device) -> Result<(S3mNet, TrainConfig), TrainError> {
    let (dir, cfg) = checkpoint_of(path)?;
    let model = S3mNet::new(&cfg.model, device).map_err(|e| TrainError::Config(e.to_string()))?;
    Ok((load_weights(model, &dir)?, cfg))
}
