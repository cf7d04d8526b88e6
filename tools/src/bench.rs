//! `s3m bench`: inference speed of a weight file on one thread — frames per second, latency
//! p50/p99 — with its MACs, model bytes and scratch bytes: the core's forward against the
//! trainer's Burn forward with the same weights and, with `--quant`, the core's int8 path, on
//! a synthetic textured pair at each `--size` (default 1248×384 and 640×192).
//!
//! Every implementation is an [`Engine`]; one row of the table per engine and size. The first
//! engine is the reference: the others' ratio and max |disparity difference| are relative to
//! it. A new precision (int8) or implementation is one more `Engine` in [`engines`].

use crate::CliError;
use crate::infer::predict;
use crate::inspect::{self, bytes_and_mib, parse_size};
use crate::load::load_weights;
use burn::tensor::{Device, Tensor, TensorData};
use clap::Args;
use image::RgbImage;
use s3m_core::Model;
use s3m_trainer::model::network::{Mode, S3mNet};
use s3m_trainer::train::batch::normalise;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// The weight file (`.safetensors`).
    #[arg(long)]
    pub model: PathBuf,
    /// Input size WxH; repeat for several sizes.
    #[arg(long = "size", value_parser = parse_size, default_values = ["1248x384", "640x192"])]
    pub sizes: Vec<(usize, usize)>,
    /// Timed runs per engine and size, after one warm-up run.
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Time the core only (Burn is far slower on large inputs).
    #[arg(long)]
    pub skip_burn: bool,
    /// An int8 file of the same network: one more row, the core's integer path.
    #[arg(long)]
    pub quant: Option<PathBuf>,
}

/// One implementation of the network's inference on a pair.
pub trait Engine {
    /// The row's label, e.g. `core f32`.
    fn name(&self) -> String;
    /// Runs one inference; the disparity (px, row-major) where the model predicts one.
    fn run(&mut self, left: &RgbImage, right: &RgbImage) -> Result<Option<Vec<f32>>, CliError>;
}

/// The core's forward pass of a float or int8 file (single-threaded by construction).
pub struct Core<'m, 'a> {
    pub model: &'m Model<'a>,
    pub scratch: Vec<f32>,
}

impl Engine for Core<'_, '_> {
    fn name(&self) -> String {
        format!("core {}", self.model.file().precision().name())
    }

    fn run(&mut self, left: &RgbImage, right: &RgbImage) -> Result<Option<Vec<f32>>, CliError> {
        let pred = predict(self.model, left, right, &mut self.scratch, &mut ())?;
        Ok(pred.disparity)
    }
}

/// The trainer's Burn forward (test mode), inside a one-thread rayon pool: burn-flex sizes
/// its parallel work by `rayon::current_num_threads()`, which is 1 there.
pub struct BurnF32 {
    pub net: S3mNet,
    pub device: Device,
    pub pool: rayon::ThreadPool,
}

impl BurnF32 {
    /// The network of the file's config with the file's weights.
    pub fn new(bytes: &[u8], header: &inspect::Header) -> Result<Self, CliError> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
        let device = s3m_trainer::cpu_device();
        let cfg = header.model_config()?;
        let net = pool.install(|| -> Result<S3mNet, CliError> {
            let net = S3mNet::new(&cfg, &device).map_err(|e| e.to_string())?;
            Ok(load_weights(net, bytes)?)
        })?;
        Ok(Self { net, device, pool })
    }
}

impl Engine for BurnF32 {
    fn name(&self) -> String {
        "burn f32".into()
    }

    fn run(&mut self, left: &RgbImage, right: &RgbImage) -> Result<Option<Vec<f32>>, CliError> {
        let (w, h) = (left.width() as usize, left.height() as usize);
        let (net, device) = (&self.net, &self.device);
        self.pool.install(|| {
            let tensor = |img: &RgbImage| {
                Tensor::<4>::from_data(TensorData::new(normalise(img), [1, 3, h, w]), device)
            };
            let out = net.forward(tensor(left), tensor(right), Mode::Test);
            out.disparity()
                .map(|d| {
                    d.clone()
                        .into_data()
                        .try_to_vec::<f32>()
                        .map_err(|e| format!("burn: {e:?}").into())
                })
                .transpose()
        })
    }
}

/// The engines of a file, the reference first.
fn engines<'m, 'a>(
    model: &'m Model<'a>,
    quant: Option<&'m Model<'a>>,
    bytes: &[u8],
    header: &inspect::Header,
    args: &BenchArgs,
) -> Result<Vec<Box<dyn Engine + 'm>>, CliError> {
    let core = |model| -> Box<dyn Engine + 'm> {
        Box::new(Core {
            model,
            scratch: Vec::new(),
        })
    };
    let mut list = vec![core(model)];
    if !args.skip_burn {
        list.push(Box::new(BurnF32::new(bytes, header)?));
    }
    list.extend(quant.map(core));
    Ok(list)
}

/// One engine at one size.
pub struct Row {
    pub engine: String,
    /// The timed runs (the warm-up excluded).
    pub times: Vec<Duration>,
    pub disparity: Option<Vec<f32>>,
}

impl Row {
    pub fn min(&self) -> Duration {
        self.times.iter().copied().min().unwrap_or_default()
    }

    pub fn median(&self) -> Duration {
        let mut t = self.times.clone();
        t.sort();
        match t.len() {
            0 => Duration::ZERO,
            n if n % 2 == 1 => t[n / 2],
            n => (t[n / 2 - 1] + t[n / 2]) / 2,
        }
    }

    /// The nearest-rank percentile `p` (0–100) of the runs: with few runs p99 is the slowest.
    pub fn percentile(&self, p: f64) -> Duration {
        let mut t = self.times.clone();
        t.sort();
        let rank = ((p / 100.0 * t.len() as f64).ceil() as usize).clamp(1, t.len().max(1));
        t.get(rank - 1).copied().unwrap_or_default()
    }
}

/// Warm-up, then `runs` timed runs.
pub fn measure(
    engine: &mut dyn Engine,
    pair: &(RgbImage, RgbImage),
    runs: usize,
) -> Result<Row, CliError> {
    let disparity = engine.run(&pair.0, &pair.1)?;
    let mut times = Vec::with_capacity(runs);
    for _ in 0..runs {
        let start = Instant::now();
        let _ = engine.run(&pair.0, &pair.1)?;
        times.push(start.elapsed());
    }
    Ok(Row {
        engine: engine.name(),
        times,
        disparity,
    })
}

/// A textured `w` × `h` pair whose right view is the left shifted by `shift` px (so matching
/// has a true answer), from a `seed`: the trainer's golden-vector pair. The parity tests use it.
pub use s3m_trainer::golden::synthetic_pair;

/// max |a − b| over the pixels.
pub fn max_abs_difference(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max)
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

pub fn run(args: &BenchArgs) -> Result<(), CliError> {
    let path = &args.model;
    let bytes = inspect::read_file(path)?;
    let model = inspect::load_model(path, &bytes)?;
    let header = inspect::header(path, &bytes)?;
    let named = |e: CliError| -> CliError { format!("{}: {e}", path.display()).into() };
    let qbytes = args
        .quant
        .as_ref()
        .map(|q| inspect::read_file(q))
        .transpose()?;
    let quant = match (&args.quant, &qbytes) {
        (Some(q), Some(b)) => Some((q, inspect::load_model(q, b)?)),
        _ => None,
    };
    if let Some((q, m)) = &quant
        && m.config() != model.config()
    {
        return Err(format!("{} is another network than {}", q.display(), path.display()).into());
    }
    let models: Vec<(&PathBuf, &Model, usize)> = std::iter::once((path, &model, bytes.len()))
        .chain(
            quant
                .iter()
                .map(|(q, m)| (*q, m, qbytes.as_ref().map_or(0, Vec::len))),
        )
        .collect();
    let mut engines =
        engines(&model, quant.as_ref().map(|q| &q.1), &bytes, &header, args).map_err(named)?;
    for (p, m, len) in &models {
        println!(
            "{}: {} {}, model {}",
            p.display(),
            m.config().task,
            m.file().precision().name(),
            bytes_and_mib(*len),
        );
    }
    println!("1 thread, {} runs after 1 warm-up", args.runs);
    let device = s3m_trainer::cpu_device();
    let cfg = header.model_config()?;
    for &(w, h) in &args.sizes {
        let macs = s3m_trainer::inspect::macs(&cfg, h, w, &device)
            .map_err(|e| format!("{}: MACs at {w}x{h}: {e}", path.display()))?;
        println!(
            "size {w}x{h}: {:.2} GMAC per frame ({:.2} G per GRU iteration)",
            macs.total as f64 / 1e9,
            macs.per_iteration as f64 / 1e9
        );
        for (p, m, _) in &models {
            let scratch = m
                .scratch_bytes(h, w)
                .map_err(|e| format!("{}: at {w}x{h}: {e}", p.display()))?;
            println!(
                "size {w}x{h}: {} scratch {}",
                m.file().precision().name(),
                bytes_and_mib(scratch)
            );
        }
        let pair = synthetic_pair(w as u32, h as u32, 6, 0);
        let mut rows = Vec::new();
        for engine in engines.iter_mut() {
            rows.push(measure(engine.as_mut(), &pair, args.runs).map_err(named)?);
        }
        print_rows(&rows);
    }
    Ok(())
}

/// The table of one size: the first row is the reference.
pub fn print_rows(rows: &[Row]) {
    println!(
        "  {:<10} {:>8} {:>10} {:>10} {:>10} {:>9} {:>14}",
        "engine", "fps", "p50 ms", "p99 ms", "min ms", "× ref", "max |Δd| px"
    );
    let Some(reference) = rows.first() else {
        return;
    };
    for (i, row) in rows.iter().enumerate() {
        let ratio = row.median().as_secs_f64() / reference.median().as_secs_f64().max(1e-12);
        let diff = match (&row.disparity, &reference.disparity) {
            _ if i == 0 => "(reference)".into(),
            (Some(a), Some(b)) => format!("{:.2e}", max_abs_difference(a, b)),
            _ => "-".into(),
        };
        println!(
            "  {:<10} {:>8.3} {:>10.1} {:>10.1} {:>10.1} {:>9.2} {:>14}",
            row.engine,
            1.0 / row.median().as_secs_f64().max(1e-12),
            ms(row.median()),
            ms(row.percentile(99.0)),
            ms(row.min()),
            ratio,
            diff
        );
    }
}
