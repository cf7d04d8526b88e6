//! `s3m-train`: the training side's command line.

use clap::{Args, Parser, Subcommand};
use s3m_data::{self as data, Format, Summary};
use s3m_trainer::config::{ModelConfig, Preset, Task};
use s3m_trainer::device::DeviceSpec;
use s3m_trainer::export::onnx::runtime::OnnxRuntime;
use s3m_trainer::export::onnx::{Activations, Size, Storage};
use s3m_trainer::export::{self as weights, Precision};
use s3m_trainer::loss::LossConfig;
use s3m_trainer::model::blocks::BatchStatistics;
use s3m_trainer::quant::calibrate::RangeMethod;
use s3m_trainer::quant::export::{Options, WeightClip};
use s3m_trainer::quant::int8_from_float;
use s3m_trainer::train::loader::LoaderConfig;
use s3m_trainer::train::precision::TrainPrecision;
use s3m_trainer::train::run::{
    OptimConfig, RunOptions, Start, TrainConfig, load_model, network_of, train,
};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "s3m-train",
    version,
    about = "S3M-Net training: datasets, training and export"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Read every sample of a dataset and summarise it (sizes, disparity coverage, labels).
    Data(DataArgs),
    /// Train a preset on a dataset, or continue a run with --resume.
    Train(TrainArgs),
    /// Evaluate a checkpoint on a dataset and print the paper's tables.
    Eval(EvalArgs),
    /// Parameters per component of a preset.
    Inspect(InspectArgs),
    /// Training throughput of a preset at a crop (steps/s, pixels/s); with --forward, `s3m
    /// bench`'s inference table with the trainer's Burn forward next to the core.
    Bench(BenchArgs),
    /// A randomly initialised preset as a weight file (f32, or int8 calibrated on synthetic
    /// pairs): models for tests that need no training.
    Random(RandomArgs),
    /// Public weights (a RAFT-Stereo checkpoint, an ImageNet ResNet for E^D) as a run at step
    /// 0, for train --init, export and eval (docs/public-weights.md).
    Import(ImportArgs),
    /// Write a checkpoint as an s3m weight file (safetensors, docs/weights-format.md).
    Export(ExportArgs),
    /// The integer reference's golden vectors of an int8 file (docs/int8-scheme.md).
    Golden(s3m_trainer::golden::GoldenArgs),
}

#[derive(Args)]
struct ImportArgs {
    /// The network the files are mapped onto: raft-realtime or raft-sceneflow for the
    /// official RAFT-Stereo models, any preset for an E^D file alone.
    #[arg(long)]
    preset: Preset,
    /// A RAFT-Stereo checkpoint (.pth) of the preset's geometry for the stereo branch.
    #[arg(long, required_unless_present = "ed_init")]
    raft_stereo: Option<PathBuf>,
    /// A torchvision ResNet state dict (resnet18 … resnet152) for E^D: E^D takes the file's
    /// geometry in place of the preset's, its RGB stem summed to one channel.
    #[arg(long)]
    ed_init: Option<PathBuf>,
    /// joint, stereo-only or segmentation-only.
    #[arg(long, default_value = "joint")]
    task: Task,
    /// The label layout the semantic head is for (kitti2015 and cityscapes-like sets: 19
    /// classes; vkitti2: 15); it names the classes of the run's exports.
    #[arg(long, default_value = "kitti2015")]
    format: Format,
    /// The seed of the weights no file gives (e.g. the semantic side).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The run folder to write (config.json and one checkpoint at step 0).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    device: DeviceArg,
}

#[derive(Args)]
struct ExportArgs {
    /// A run folder (its latest checkpoint) or one checkpoint folder.
    #[arg(long, required_unless_present = "float", conflicts_with = "float")]
    checkpoint: Option<PathBuf>,
    /// An f32 or f16 weight file: to quantise (--precision int8) or to write as ONNX.
    #[arg(long)]
    float: Option<PathBuf>,
    /// What to write: an s3m weight file, or the network as an ONNX graph (opset 17;
    /// docs/onnx.md) for one input size (--size).
    #[arg(long, value_enum, default_value = "weights")]
    format: ExportFormat,
    /// ONNX: the input size WxH the graph is written for.
    #[arg(long, value_parser = s3m::inspect::parse_size, conflicts_with = "dynamic")]
    size: Option<(usize, usize)>,
    /// ONNX: a graph for any input size (named dimensions height and width) instead of --size.
    #[arg(long)]
    dynamic: bool,
    /// ONNX --precision int8: the int8 file of --float, whose calibration the QDQ graph takes.
    #[arg(long, requires = "float")]
    quant: Option<PathBuf>,
    /// ONNX --precision int8: activations with zero point 0 (TensorRT takes no other; each
    /// map's range made symmetric, a bit coarser than the core's for one-sided maps).
    #[arg(long, requires = "quant")]
    symmetric: bool,
    /// f32, f16 (rounded to nearest-even) or int8 (s3m-int8/1, needs --calib); ONNX: how the
    /// weights are stored (f32 or f16; the graph computes in f32).
    #[arg(long, default_value = "f32")]
    precision: FilePrecision,
    /// int8: the calibration dataset (its frames' activation ranges set the scales).
    #[arg(long, required_if_eq("precision", "int8"))]
    calib: Option<PathBuf>,
    /// int8: the calibration dataset's format.
    #[arg(long, default_value = "kitti2015")]
    calib_format: Format,
    /// int8: how many calibration frames, spread evenly over the set.
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u64).range(1..))]
    calib_frames: u64,
    /// int8: activation ranges, minmax or percentile:P (each tail's P-th percentile).
    #[arg(long, default_value = "minmax")]
    ranges: RangeMethod,
    /// int8: per-channel weight clip, max or mse.
    #[arg(long, default_value = "max")]
    weights: WeightClip,
    /// Update iterations the exported network runs at test time (the file's
    /// update.test_iters; default: the run's). --checkpoint exports only.
    #[arg(long, conflicts_with = "float")]
    iters: Option<usize>,
    /// The weight file to write (replaced atomically if it exists).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    device: DeviceArg,
}

/// What `export` writes.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ExportFormat {
    Weights,
    Onnx,
}

/// A weight file's precision on the command line.
#[derive(Clone, Copy, PartialEq, Eq)]
enum FilePrecision {
    Float(Precision),
    Int8,
}

impl std::str::FromStr for FilePrecision {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "int8" => Ok(FilePrecision::Int8),
            _ => s
                .parse()
                .map(FilePrecision::Float)
                .map_err(|_| format!("unknown precision `{s}` (f32, f16 or int8)")),
        }
    }
}

/// `--device`, for every command that builds the network.
#[derive(Args)]
struct DeviceArg {
    /// The Burn device: flex (default), ndarray, cubecl-cpu, tch-cpu, tch-cuda:N, cuda:N,
    /// rocm:N, wgpu or vulkan; each but flex needs its cargo feature.
    #[arg(long, default_value = "flex")]
    device: DeviceSpec,
}

impl DeviceArg {
    fn device(&self) -> Result<burn::tensor::Device, Failure> {
        Ok(self.device.device()?)
    }
}

#[derive(Args)]
struct RandomArgs {
    #[arg(long, default_value = "tiny")]
    preset: Preset,
    /// The seed of the weights (and of the int8 calibration pairs).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Quantise to int8 (min/max ranges on two synthetic pairs, max weight clip).
    #[arg(long)]
    int8: bool,
    /// The weight file to write.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
struct BenchArgs {
    /// Inference instead of training: the core's forward (f32/f16 --model, int8 --quant)
    /// against the trainer's Burn forward with the same weights, and MACs per size.
    #[arg(long, requires = "model", conflicts_with_all = ["preset", "crop", "batch", "steps", "task"])]
    forward: bool,
    /// --forward: the float weight file.
    #[arg(long, requires = "forward")]
    model: Option<PathBuf>,
    /// --forward: input size WxH; repeat for several sizes.
    #[arg(long = "size", requires = "forward", value_parser = s3m::inspect::parse_size, default_values = ["1248x384", "640x192"])]
    sizes: Vec<(usize, usize)>,
    /// --forward: timed runs per engine and size, after one warm-up run.
    #[arg(long, requires = "forward", default_value_t = 3)]
    runs: usize,
    /// --forward: an int8 file of the same network (one more row, the core's integer path).
    #[arg(long, requires = "forward")]
    quant: Option<PathBuf>,
    /// --forward: one more row, ONNX Runtime (one thread) on the file's ONNX export (and with
    /// --quant one for its QDQ export), through the python of --onnx-python.
    #[arg(long, requires = "forward")]
    onnx: bool,
    /// --onnx: a python with onnx and onnxruntime (bash scripts/onnxruntime.sh makes it).
    #[arg(long, requires = "onnx", default_value_os_t = s3m::onnx::default_python())]
    onnx_python: PathBuf,
    #[arg(long, required_unless_present = "forward")]
    preset: Option<Preset>,
    #[arg(long, value_parser = parse_size, default_value = "320x640")]
    crop: [usize; 2],
    #[arg(long, default_value_t = 1)]
    batch: usize,
    /// Timed steps (after one warm-up step).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..))]
    steps: u64,
    #[arg(long, default_value_t = 19)]
    classes: usize,
    /// joint, stereo-only or segmentation-only.
    #[arg(long, default_value = "joint")]
    task: Task,
    /// Training: the devices to time side by side, one row each (repeat the flag); `all` is
    /// one device of every backend this build has (GPU backends' first GPU, LibTorch's CPU).
    #[arg(long = "device", conflicts_with = "forward", default_value = "flex")]
    devices: Vec<BenchDevice>,
    /// Training: the compute precisions to time on each device (repeat the flag).
    #[arg(long = "precision", conflicts_with = "forward", default_value = "f32")]
    precisions: Vec<TrainPrecision>,
}

/// A `bench --device` value.
#[derive(Clone, Copy)]
enum BenchDevice {
    One(DeviceSpec),
    All,
}

impl std::str::FromStr for BenchDevice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "all" => Ok(Self::All),
            _ => s.parse().map(Self::One),
        }
    }
}

/// `HxW`, both multiples of nothing in particular (checked where it matters).
fn parse_size(s: &str) -> Result<[usize; 2], String> {
    let (h, w) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("`{s}` is not HxW"))?;
    let n = |v: &str| {
        v.trim()
            .parse::<usize>()
            .map_err(|_| format!("`{s}` is not HxW"))
    };
    Ok([n(h)?, n(w)?])
}

#[derive(Args)]
struct TrainArgs {
    /// Network preset: paper, edge, tiny, raft-realtime or raft-sceneflow; with --init and
    /// no --preset, the network of the --init run.
    #[arg(long, required_unless_present_any = ["resume", "init"])]
    preset: Option<Preset>,
    /// Dataset root.
    #[arg(long, required_unless_present = "resume")]
    data: Option<PathBuf>,
    /// Dataset layout (vkitti2, kitti2015, …); it fixes the number of classes.
    #[arg(long, required_unless_present = "resume")]
    format: Option<Format>,
    #[arg(long, default_value_t = 1000)]
    steps: usize,
    /// Training crop HxW, multiples of 32 (decision 13).
    #[arg(long, value_parser = parse_size, default_value = "320x640")]
    crop: [usize; 2],
    /// Samples per forward pass.
    #[arg(long, default_value_t = 1)]
    batch: usize,
    /// Forward passes whose gradients one optimiser step sums: a step sees batch × accumulate
    /// samples.
    #[arg(long, default_value_t = 1)]
    accumulate: usize,
    /// Activations and their gradients in f32, bf16 or f16 (master weights f32; f16 with
    /// dynamic loss scaling); README "Mixed precision" says which backend computes which.
    #[arg(long, default_value = "f32")]
    precision: TrainPrecision,
    /// Threads decoding and augmenting the samples ahead of the step (any number trains on
    /// the same samples).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u64).range(1..=64))]
    loader_workers: u64,
    /// Run folder: config.json, log.jsonl, checkpoints/.
    #[arg(long, required_unless_present = "resume")]
    out: Option<PathBuf>,
    /// Continue the run in this folder from its latest checkpoint (its stored config is used).
    #[arg(long, conflicts_with_all = ["preset", "data", "format", "out", "init"])]
    resume: Option<PathBuf>,
    /// joint, stereo-only or segmentation-only (the paper's comparisons); default joint, or
    /// the --init run's without --preset.
    #[arg(long)]
    task: Option<Task>,
    /// SCG weight α (0: plain cross-entropy and L1, the "w/o SCG" ablation).
    #[arg(long, default_value_t = 0.1)]
    alpha: f32,
    /// Maximum learning rate of the one-cycle schedule.
    #[arg(long, default_value_t = 2e-4)]
    lr: f64,
    /// Batch norms that learn statistics from each batch: matching (the matching head's) or
    /// fixed (none: RAFT-Stereo's frozen BN everywhere).
    #[arg(long, default_value = "matching")]
    batch_statistics: BatchStatistics,
    /// Start from these weights (a run folder's latest checkpoint or a checkpoint folder) with
    /// a fresh optimiser and schedule, e.g. a model pre-trained on scripts/shift-set.py pairs
    /// or public weights written by `s3m-train import`.
    #[arg(long)]
    init: Option<PathBuf>,
    /// Start the disparity encoder E^D from a torchvision ResNet state dict (resnet18 …
    /// resnet152, e.g. ImageNet weights): E^D takes the file's geometry in place of the
    /// preset's, its RGB stem summed to one channel; loaded after --init.
    #[arg(long, conflicts_with = "resume")]
    ed_init: Option<PathBuf>,
    /// Start the stereo branch from a RAFT-Stereo checkpoint (.pth) of the preset's geometry,
    /// e.g. the official raftstereo-realtime.pth with --preset raft-realtime, or
    /// raftstereo-sceneflow.pth with --preset raft-sceneflow;
    /// loaded after --init. docs/public-weights.md.
    #[arg(long, conflicts_with = "resume")]
    raft_stereo: Option<PathBuf>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long, default_value_t = 100)]
    val_every: usize,
    #[arg(long, default_value_t = 20)]
    val_frames: usize,
    #[arg(long, default_value_t = 0.1)]
    val_fraction: f64,
    #[arg(long, default_value_t = 100)]
    checkpoint_every: usize,
    /// A run may resume on another device than it started on.
    #[command(flatten)]
    device: DeviceArg,
    /// Data parallel over several devices of one backend, e.g. cuda:0,cuda:1: each takes a
    /// shard of every batch (so --batch must be at least their number); the first keeps the
    /// optimiser and validates.
    #[arg(long, value_delimiter = ',', conflicts_with = "device")]
    devices: Vec<DeviceSpec>,
}

#[derive(Args)]
struct EvalArgs {
    /// A run folder (its latest checkpoint) or one checkpoint folder.
    #[arg(long)]
    checkpoint: PathBuf,
    #[arg(long)]
    data: PathBuf,
    #[arg(long)]
    format: Format,
    /// Evaluate only the first N samples.
    #[arg(long)]
    limit: Option<usize>,
    #[command(flatten)]
    device: DeviceArg,
}

#[derive(Args)]
struct InspectArgs {
    #[arg(long)]
    preset: Preset,
    #[arg(long, default_value_t = 19)]
    classes: usize,
    #[arg(long, default_value = "joint")]
    task: Task,
    /// Input size HxW for the MAC count (padded to a multiple of 32, as the network does).
    #[arg(long, value_parser = parse_size, default_value = "375x1242")]
    size: [usize; 2],
    #[command(flatten)]
    device: DeviceArg,
}

#[derive(Args)]
struct DataArgs {
    /// Dataset layout: vkitti2, kitti2015, kitti2012, flyingthings3d, middlebury or list.
    #[arg(long)]
    format: Format,
    /// Dataset root (for `list`: the list file).
    #[arg(long)]
    data: PathBuf,
    /// Read only the first N samples.
    #[arg(long)]
    limit: Option<usize>,
}

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Data(args) => run_data(&args),
        Command::Train(args) => report(run_train(&args)),
        Command::Eval(args) => report(run_eval(&args)),
        Command::Inspect(args) => report(run_inspect(&args)),
        Command::Import(args) => report(run_import(&args)),
        Command::Export(args) => report(run_export(&args)),
        Command::Golden(args) => report(s3m_trainer::golden::run(&args)),
        Command::Random(args) => report(run_random(&args)),
        Command::Bench(args) if args.forward => report(run_forward_bench(&args)),
        Command::Bench(BenchArgs { preset: None, .. }) => report(Err(
            "bench: --preset (training) or --forward --model (inference)".into(),
        )),
        Command::Bench(
            args @ BenchArgs {
                preset: Some(preset),
                ..
            },
        ) => report(run_train_bench(&args, preset)),
    }
}

type Failure = Box<dyn std::error::Error>;

/// The exit status of a command; output lost to a write error fails it too (a reader that
/// went away, as in `| head`, does not: s3m::out).
fn report(result: Result<(), Failure>) -> ExitCode {
    let result = result.and_then(|()| {
        s3m::out::finish().map_err(|e| format!("writing standard output: {e}").into())
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run_random(a: &RandomArgs) -> Result<(), Failure> {
    let bytes = weights::random_model(a.preset, a.seed, a.int8)?;
    weights::write_atomic(&a.out, &bytes)?;
    s3m::outln!("wrote {} ({} bytes)", a.out.display(), bytes.len());
    Ok(())
}

fn run_forward_bench(a: &BenchArgs) -> Result<(), Failure> {
    let Some(model) = a.model.clone() else {
        return Err("bench --forward needs --model".into());
    };
    let args = s3m::bench::BenchArgs {
        model,
        sizes: a.sizes.clone(),
        runs: a.runs,
        quant: a.quant.clone(),
        onnx: Vec::new(),
        onnx_python: a.onnx_python.clone(),
        threads: vec![1],
    };
    s3m::bench::run_with(&args, |bytes, header| {
        let mut extra = s3m_trainer::forward::bench_extra(bytes, header)?;
        if a.onnx {
            let python = &a.onnx_python;
            let ort = OnnxRuntime::new(python.clone(), bytes.to_vec(), None);
            extra.engines.push(Box::new(ort));
            if let Some(q) = &a.quant {
                let int8 = std::fs::read(q).map_err(|e| format!("{}: {e}", q.display()))?;
                let ort = OnnxRuntime::new(python.clone(), bytes.to_vec(), Some(int8));
                extra.engines.push(Box::new(ort));
            }
        }
        Ok(extra)
    })
    .map_err(|e| -> Failure { e })
}

/// One row per device, all in this process, so the rows compare.
fn run_train_bench(a: &BenchArgs, preset: Preset) -> Result<(), Failure> {
    let mut cfg = preset.config(a.classes);
    cfg.task = a.task;
    let mut devices: Vec<DeviceSpec> = Vec::new();
    for d in &a.devices {
        let named = match d {
            BenchDevice::One(spec) => vec![*spec],
            BenchDevice::All => DeviceSpec::compiled_in(),
        };
        for spec in named {
            if !devices.contains(&spec) {
                devices.push(spec);
            }
        }
    }
    s3m::outln!(
        "{preset} {} training at {}x{}, batch {}, {} steps after one warm-up step, {} CPU threads",
        a.task,
        a.crop[0],
        a.crop[1],
        a.batch,
        a.steps,
        rayon::current_num_threads()
    );
    for spec in devices {
        if !spec.trains() {
            s3m::outln!("  {spec:<12} does not train (no bilinear backward in burn-ndarray 0.22)");
            continue;
        }
        let device = spec.device()?;
        for &precision in &a.precisions {
            if let Err(e) = s3m_trainer::train::precision::check(precision, &device) {
                s3m::outln!("  {spec:<12} {precision:<4} {e}");
                continue;
            }
            let t = s3m_trainer::train::bench::train_throughput(
                &cfg,
                a.crop,
                a.batch,
                a.steps as usize,
                precision,
                &device,
            );
            let peak = t.peak_bytes.map_or("-".into(), |b| {
                format!("{:.0} MiB", b as f64 / (1 << 20) as f64)
            });
            s3m::outln!(
                "  {spec:<12} {precision:<4} {:.3} s/step, {:.3} steps/s, {:.0} pixels/s; forward {:.3} s, loss {:.3} s, backward+clip {:.3} s, AdamW {:.3} s; peak memory {peak} ({})",
                t.seconds_per_step,
                t.steps_per_second,
                t.pixels_per_second,
                t.phases[0],
                t.phases[1],
                t.phases[2],
                t.phases[3],
                t.peak_source,
            );
        }
    }
    Ok(())
}

/// The training devices: --devices (data parallel) or --device; the first is the main one.
fn training_devices(a: &TrainArgs) -> Result<Vec<burn::tensor::Device>, Failure> {
    let specs = if a.devices.is_empty() {
        vec![a.device.device]
    } else {
        a.devices.clone()
    };
    if let Some(d) = specs.iter().find(|d| !d.trains()) {
        return Err(format!("device {d}: burn-ndarray 0.22 cannot train this network (no bilinear backward); use flex or a GPU backend").into());
    }
    if let Some(d) = specs.iter().find(|d| d.feature() != specs[0].feature()) {
        return Err(format!(
            "--devices: {d} is not on the backend of {}; data parallel runs on one backend",
            specs[0]
        )
        .into());
    }
    specs.iter().map(|d| Ok(d.device()?)).collect()
}

fn run_train(a: &TrainArgs) -> Result<(), Failure> {
    let mut devices = training_devices(a)?;
    let device = devices.remove(0);
    let opts = RunOptions {
        replicas: devices,
        stop_after: None,
        progress: true,
        loader: LoaderConfig {
            workers: a.loader_workers as usize,
            ..LoaderConfig::default()
        },
    };
    let t0 = std::time::Instant::now();
    if let Some(run) = &a.resume {
        let done = train(Start::Resume, run, &opts, &device)?;
        trained(run, &done, t0);
        return Ok(());
    }
    // clap makes these present without --resume.
    let (Some(out), Some(data), Some(format)) = (a.out.clone(), a.data.clone(), a.format) else {
        return Err("--data, --format and --out are required for a new run".into());
    };
    let model = match (a.preset, &a.init) {
        (Some(preset), _) => network(preset, format, a.task, a.ed_init.as_deref())?,
        (None, Some(init)) => {
            let mut model = network_of(init)?;
            if let Some(task) = a.task {
                model.task = task;
            }
            model
        }
        (None, None) => return Err("--preset or --init is required for a new run".into()),
    };
    let cfg = TrainConfig {
        model,
        loss: LossConfig {
            alpha: a.alpha,
            ..LossConfig::default()
        },
        augment: Some(s3m_trainer::augment::AugmentConfig::for_crop(a.crop)),
        optim: OptimConfig {
            lr: a.lr,
            ..OptimConfig::default()
        },
        batch_statistics: a.batch_statistics,
        init: a.init.clone(),
        raft_stereo: a.raft_stereo.clone(),
        ed_init: a.ed_init.clone(),
        steps: a.steps,
        batch: a.batch,
        accumulate: a.accumulate,
        precision: a.precision,
        seed: a.seed,
        data,
        format,
        val_fraction: a.val_fraction,
        val_every: a.val_every,
        val_frames: a.val_frames,
        checkpoint_every: a.checkpoint_every,
    };
    let done = train(Start::New(&cfg), &out, &opts, &device)?;
    trained(&out, &done, t0);
    Ok(())
}

/// The run's closing line on stdout: the progress bar shows only on a terminal, and a run
/// under nohup or a script still says what it did.
fn trained(
    run: &std::path::Path,
    done: &[s3m_trainer::train::run::StepLog],
    t0: std::time::Instant,
) {
    let (Some(first), Some(last)) = (done.first(), done.last()) else {
        s3m::outln!("{}: already trained to its last step", run.display());
        return;
    };
    let s = t0.elapsed().as_secs_f64();
    s3m::outln!(
        "trained steps {}..{} in {s:.1} s ({:.2} s a step), last loss {:.4} -> {}",
        first.step,
        last.step,
        s / done.len() as f64,
        last.loss,
        run.display()
    );
}

/// `preset`'s network for `format`'s classes and `task` (default joint), with E^D in the
/// geometry of the ResNet file `ed_init`.
fn network(
    preset: Preset,
    format: Format,
    task: Option<Task>,
    ed_init: Option<&std::path::Path>,
) -> Result<ModelConfig, Failure> {
    let classes = format.classes().map_or(19, <[_]>::len);
    let mut model = preset.config(classes);
    model.task = task.unwrap_or(Task::Joint);
    if let Some(path) = ed_init {
        let ckpt = s3m_trainer::import::Checkpoint::open(path)?;
        let e = s3m_trainer::import::resnet::geometry(&ckpt)?;
        s3m::outln!(
            "E^D: {} from {} (the preset's is {})",
            s3m_trainer::import::resnet::name(&e),
            path.display(),
            s3m_trainer::import::resnet::name(&model.ffa.disparity_encoder)
        );
        model.ffa.disparity_encoder = e;
    }
    Ok(model)
}

fn run_import(a: &ImportArgs) -> Result<(), Failure> {
    let import = s3m_trainer::import::run::Import {
        model: network(a.preset, a.format, Some(a.task), a.ed_init.as_deref())?,
        format: a.format,
        seed: a.seed,
        raft_stereo: a.raft_stereo.clone(),
        ed_init: a.ed_init.clone(),
    };
    let dir = s3m_trainer::import::run::write(&import, &a.out, &a.device.device()?)?;
    let from: Vec<String> = [&a.raft_stereo, &a.ed_init]
        .into_iter()
        .flatten()
        .map(|p| p.display().to_string())
        .collect();
    s3m::outln!(
        "wrote {} ({} {}, {} classes) from {}",
        dir.display(),
        a.preset,
        a.task,
        import.model.classes,
        from.join(" and ")
    );
    Ok(())
}

fn run_eval(a: &EvalArgs) -> Result<(), Failure> {
    let device = a.device.device()?;
    let (model, _) = load_model(&a.checkpoint, &device)?;
    let set = data::open(a.format, &a.data)?;
    let n = a.limit.map_or(set.len(), |l| l.min(set.len()));
    let frames: Vec<usize> = (0..n).collect();
    let ev = s3m_trainer::train::evaluate::evaluate(&model, set.as_ref(), &frames, &device)?;
    s3m::outln!("{} frames of {}", ev.frames, a.data.display());
    if let Some(m) = ev.stereo {
        s3m::outln!("{m}");
    }
    if let Some((m, matrix)) = &ev.segmentation {
        let classes = a.format.classes().unwrap_or(&[]);
        s3m::outln!("{m}\n{}", s3m_core::metrics::ClassIou { matrix, classes });
    }
    Ok(())
}

fn run_export(a: &ExportArgs) -> Result<(), Failure> {
    s3m_data::output::output_file(&a.out)?;
    if let Some(f) = &a.float {
        if a.precision != FilePrecision::Int8 && a.format != ExportFormat::Onnx {
            return Err(format!(
                "{}: --float is for --precision int8 or --format onnx",
                f.display()
            )
            .into());
        }
        let bytes = std::fs::read(f).map_err(|e| format!("{}: {e}", f.display()))?;
        if a.format == ExportFormat::Onnx {
            return export_onnx(a, &bytes, &f.display().to_string());
        }
        // Refused before calibrating, as inspect and infer refuse it.
        s3m_core::Model::new(&bytes, &mut s3m_core::TensorTable::new())
            .map_err(|e| format!("{}: not a weight file the core accepts: {e}", f.display()))?;
        return export_int8(a, &bytes, &f.display().to_string());
    }
    let checkpoint = a
        .checkpoint
        .as_ref()
        .ok_or("--checkpoint or --float is required")?;
    if !checkpoint.is_dir() {
        return Err(format!("{}: no such run or checkpoint folder", checkpoint.display()).into());
    }
    let (mut model, cfg) = load_model(checkpoint, &a.device.device()?)?;
    if let Some(iters) = a.iters {
        model = model
            .with_test_iters(iters)
            .map_err(|e| format!("--iters {iters}: {e}"))?;
    }
    let classes = weights::class_table(cfg.format, model.config())
        .map_err(|e| format!("{}: {e}", checkpoint.display()))?;
    if a.format == ExportFormat::Onnx {
        let float = weights::export(&model, classes, Precision::F32);
        return export_onnx(a, &float, &checkpoint.display().to_string());
    }
    let precision = match a.precision {
        FilePrecision::Float(p) => p,
        FilePrecision::Int8 => {
            let float = weights::export(&model, classes, Precision::F32);
            return export_int8(a, &float, &checkpoint.display().to_string());
        }
    };
    let w = weights::export_file(&model, classes, precision, &a.out)?;
    s3m::outln!(
        "wrote {}: {} tensors, {} bytes, {} ({} {} classes), checksum crc32:{:08x}",
        w.path.display(),
        w.tensors,
        w.bytes,
        precision,
        classes.len(),
        cfg.format,
        w.checksum
    );
    Ok(())
}

/// Writes the network of the float file `float` (named `from` in messages) as ONNX.
fn export_onnx(a: &ExportArgs, float: &[u8], from: &str) -> Result<(), Failure> {
    let int8 = match (&a.quant, a.precision) {
        (Some(q), FilePrecision::Int8) => {
            Some(std::fs::read(q).map_err(|e| format!("{}: {e}", q.display()))?)
        }
        (None, FilePrecision::Int8) => {
            return Err(
                "--format onnx --precision int8 needs --float and its int8 file as --quant".into(),
            );
        }
        (Some(_), _) => return Err("--quant is for --precision int8".into()),
        (None, _) => None,
    };
    let activations = match a.symmetric {
        true => Activations::Symmetric,
        false => Activations::Calibrated,
    };
    let storage = match (&int8, a.precision) {
        (Some(q), _) => Storage::Int8(q, activations),
        (None, FilePrecision::Float(p)) => Storage::Float(p),
        (None, FilePrecision::Int8) => return Err("no int8 file".into()),
    };
    let (size, sides) = match (a.size, a.dynamic) {
        (Some((width, height)), false) => {
            (Size::Fixed { height, width }, format!("{width}x{height}"))
        }
        (None, true) => (Size::Dynamic, "any size".to_string()),
        _ => return Err("--format onnx needs --size WxH or --dynamic".into()),
    };
    let m = s3m_trainer::export::onnx::export(float, size, storage)
        .map_err(|e| format!("{from}: {e}"))?;
    weights::write_atomic(&a.out, &m.bytes)?;
    s3m::outln!(
        "wrote {}: ONNX opset {}, {sides}, {}, {} nodes, {} initializers, {} bytes",
        a.out.display(),
        s3m_trainer::export::onnx::OPSET,
        match storage {
            Storage::Float(p) => format!("{p} weights"),
            Storage::Int8(_, Activations::Calibrated) => "int8 QDQ".into(),
            Storage::Int8(_, Activations::Symmetric) => "int8 QDQ, symmetric activations".into(),
        },
        m.nodes,
        m.initializers,
        m.bytes.len()
    );
    Ok(())
}

/// Calibrates `float` (named `from` in messages) on --calib and writes the int8 file.
fn export_int8(a: &ExportArgs, float: &[u8], from: &str) -> Result<(), Failure> {
    let calib = a
        .calib
        .as_ref()
        .ok_or("--precision int8 needs --calib DIR")?;
    let set = data::open(a.calib_format, calib)?;
    let opts = Options {
        ranges: a.ranges,
        weights: a.weights,
        source: format!("{} ({})", calib.display(), a.calib_format),
    };
    let frames = a.calib_frames as usize;
    let bar = indicatif::ProgressBar::new(frames.min(set.len()) as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "calibrating {bar:30} {pos}/{len} frames, {elapsed}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let exported = int8_from_float(float, set.as_ref(), frames, &opts, |done, _| {
        bar.set_position(done as u64)
    })
    .map_err(|e| format!("{from}: {e}"))?;
    bar.finish_and_clear();
    weights::write_atomic(&a.out, &exported.bytes)?;
    s3m::outln!(
        "wrote {}: int8 ({}), {} tensors, {} bytes, calibrated on {} frames of {}, checksum crc32:{:08x}",
        a.out.display(),
        s3m_trainer::quant::export::INTEGER_SCHEME,
        exported.tensors,
        exported.bytes.len(),
        frames.min(set.len()),
        calib.display(),
        exported.checksum
    );
    Ok(())
}

fn run_inspect(a: &InspectArgs) -> Result<(), Failure> {
    let mut cfg = a.preset.config(a.classes);
    cfg.task = a.task;
    let device = a.device.device()?;
    let model = s3m_trainer::model::network::S3mNet::new(&cfg, &device)?;
    let (rows, total) = s3m_trainer::inspect::parameters(&model);
    s3m::outln!(
        "{} ({:?}, {} classes): trainable parameters",
        a.preset,
        a.task,
        a.classes
    );
    for (name, n) in rows {
        s3m::outln!("  {name:<24} {n:>12}");
    }
    s3m::outln!("  {:<24} {total:>12}", "total");
    let [h, w] = a.size;
    let m = s3m_trainer::inspect::macs(&cfg, h, w, &device)?;
    let g = |n: u64| n as f64 / 1e9;
    s3m::outln!(
        "MACs at {h}x{w} (padded {}x{}), {} test iterations: {:.2} G  ({:.2} G per iteration, correlation volume {:.2} G)",
        m.padded[0],
        m.padded[1],
        cfg.update.test_iters,
        g(m.total),
        g(m.per_iteration),
        g(m.correlation)
    );
    Ok(())
}

/// Reads the samples, reporting each unreadable one and going on, so that one run lists every
/// broken file of a set; fails if any was unreadable.
fn run_data(args: &DataArgs) -> ExitCode {
    let set = match data::open(args.format, &args.data) {
        Ok(set) => set,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let n = args.limit.map_or(set.len(), |l| l.min(set.len()));
    let mut summary = Summary::new(args.format.classes());
    let mut failed = 0;
    for i in 0..n {
        match set.sample(i) {
            Ok(s) => summary.add(&s),
            Err(e) => {
                eprintln!("error: sample {}: {e}", set.id(i));
                failed += 1;
            }
        }
    }
    let report = format!(
        "{} set {}: {} samples, {n} read, {failed} unreadable\n{summary}",
        args.format,
        args.data.display(),
        set.len()
    );
    s3m::out!("{report}");
    if let Err(e) = s3m::out::finish() {
        eprintln!("error: cannot write the summary: {e}");
        return ExitCode::FAILURE;
    }
    if failed > 0 {
        eprintln!("error: {failed} of {n} samples could not be read");
        return ExitCode::FAILURE;
    }
    ExitCode::SUCCESS
}
