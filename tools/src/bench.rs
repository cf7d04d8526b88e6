//! `s3m bench`: inference speed of a weight file on `--threads` workers (default one) — frames
//! per second, latency p50/p99, conv GMAC/s against this CPU's measured peak — with its model bytes and scratch bytes: the core's forward and, with `--quant`,
//! the core's int8 path, on a synthetic textured pair at each `--size` (default 1248×384 and
//! 640×192).
//!
//! Every implementation is an [`Engine`]; one row of the table per engine and size. The first
//! engine is the reference: the others' ratio and max |disparity difference| are relative to
//! it. Another crate adds engines and a line per size through [`Extra`] and [`run_with`]:
//! `s3m-train bench --forward` adds the trainer's Burn forward and the MACs, so that this
//! command needs no Burn.

use crate::CliError;
use crate::infer::predict;
use crate::inspect::{self, bytes_and_mib, parse_size};
use crate::onnx::OnnxGraph;
use crate::peak::Peak;
use crate::threads::Threads;
use clap::Args;
use image::RgbImage;
use s3m_core::Model;
use s3m_core::exec::Executor;
use s3m_data::weights::Header;
use s3m_synth::synthetic_pair;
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
    #[arg(long, default_value_t = 3, value_parser = crate::args::at_least_one)]
    pub runs: usize,
    /// An int8 file of the same network: one more row, the core's integer path.
    #[arg(long)]
    pub quant: Option<PathBuf>,
    /// An exported ONNX graph of the same network (docs/onnx.md): one more row, ONNX Runtime
    /// on one thread; repeat for several (a graph of one --size runs at that size only).
    #[arg(long)]
    pub onnx: Vec<PathBuf>,
    /// --onnx: a python with onnx and onnxruntime (bash scripts/onnxruntime.sh makes it).
    #[arg(long, default_value_os_t = crate::onnx::default_python())]
    pub onnx_python: PathBuf,
    /// Workers the core splits each layer over; repeat for a row per count (e.g. --threads 1
    /// --threads 2: the speed-up in one run).
    #[arg(long = "threads", default_values_t = [1], value_parser = crate::args::at_least_one)]
    pub threads: Vec<usize>,
}

/// One implementation of the network's inference on a pair.
pub trait Engine {
    /// The row's label, e.g. `core f32`.
    fn name(&self) -> String;
    /// Runs one inference; the disparity (px, row-major) where the model predicts one.
    fn run(&mut self, left: &RgbImage, right: &RgbImage) -> Result<Option<Vec<f32>>, CliError>;
    /// The convolutions' multiply-accumulates of one run at `width` × `height`, the
    /// arithmetic they run in and on how many cores, where the engine knows them.
    fn conv_macs(&self, _width: usize, _height: usize) -> Option<Macs> {
        None
    }
}

/// What an engine's GMAC/s are compared with: `workers` times the one-core peak of its
/// arithmetic.
#[derive(Clone, Copy, Debug)]
pub struct Macs {
    pub macs: u64,
    pub arithmetic: Arithmetic,
    pub workers: usize,
}

/// What an engine's MACs run on, for the peak its rate is compared with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Arithmetic {
    Float,
    Int8,
}

/// The core's forward pass of a float or int8 file, its layers on `threads`' workers.
pub struct Core<'m, 'a> {
    pub model: &'m Model<'a>,
    pub scratch: Vec<f32>,
    pub threads: &'m Threads,
}

impl Engine for Core<'_, '_> {
    fn name(&self) -> String {
        let name = format!("core {}", self.model.file().precision().name());
        match self.threads.workers() {
            1 => name,
            n => format!("{name}, {n} threads"),
        }
    }

    fn run(&mut self, left: &RgbImage, right: &RgbImage) -> Result<Option<Vec<f32>>, CliError> {
        let pred = predict(
            self.model,
            left,
            right,
            &mut self.scratch,
            &mut (),
            self.threads,
        )?;
        Ok(pred.disparity)
    }

    fn conv_macs(&self, width: usize, height: usize) -> Option<Macs> {
        let arithmetic = match self.model.file().precision() {
            s3m_core::file::Precision::Int8 => Arithmetic::Int8,
            _ => Arithmetic::Float,
        };
        Some(Macs {
            macs: self.model.conv_macs(height, width).ok()?,
            arithmetic,
            workers: self.threads.workers(),
        })
    }
}

/// What another crate adds to the table: engines after the core's f32 row, and a line printed
/// before each size's table (`WxH` → text).
pub struct Extra<'e> {
    pub engines: Vec<Box<dyn Engine + 'e>>,
    pub size_note: Box<dyn Fn(usize, usize) -> Result<String, CliError> + 'e>,
}

impl Extra<'_> {
    pub fn none() -> Self {
        Extra {
            engines: Vec::new(),
            size_note: Box::new(|_, _| Ok(String::new())),
        }
    }
}

/// The engines of a file, the reference (the core on the first thread count) first.
fn engines<'m, 'a>(
    (model, quant): (&'m Model<'a>, Option<&'m Model<'a>>),
    threads: &'m [Threads],
    extra: Vec<Box<dyn Engine + 'm>>,
) -> Vec<Box<dyn Engine + 'm>> {
    let core = |model, threads| -> Box<dyn Engine + 'm> {
        Box::new(Core {
            model,
            scratch: Vec::new(),
            threads,
        })
    };
    let mut list: Vec<_> = threads.iter().map(|t| core(model, t)).collect();
    list.extend(extra);
    if let Some(m) = quant {
        list.extend(threads.iter().map(|t| core(m, t)));
    }
    list
}

/// One engine at one size.
pub struct Row {
    pub engine: String,
    /// The timed runs (the warm-up excluded).
    pub times: Vec<Duration>,
    pub disparity: Option<Vec<f32>>,
    pub macs: Option<Macs>,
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
    let macs = engine.conv_macs(pair.0.width() as usize, pair.0.height() as usize);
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
        macs,
    })
}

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
    run_with(args, |_, _| Ok(Extra::none()))
}

/// `s3m bench` with the engines and per-size lines `extra` makes from the file's bytes and
/// header.
pub fn run_with<'e>(
    args: &BenchArgs,
    extra: impl FnOnce(&[u8], &Header) -> Result<Extra<'e>, CliError>,
) -> Result<(), CliError> {
    let path = &args.model;
    let bytes = inspect::read_file(path)?;
    let mut table = s3m_core::TensorTable::new();
    let model = inspect::load_model(path, &bytes, &mut table)?;
    let header = Header::read(path, &bytes)?;
    let named = |e: CliError| -> CliError { format!("{}: {e}", path.display()).into() };
    let qbytes = args
        .quant
        .as_ref()
        .map(|q| inspect::read_file(q))
        .transpose()?;
    let mut qtable = s3m_core::TensorTable::new();
    let quant = match (&args.quant, &qbytes) {
        (Some(q), Some(b)) => Some((q, inspect::load_model(q, b, &mut qtable)?)),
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
    let extra = extra(&bytes, &header).map_err(named)?;
    let threads = args
        .threads
        .iter()
        .map(|&n| Threads::new(n))
        .collect::<Result<Vec<_>, _>>()?;
    let mut extra_engines = extra.engines;
    for graph in &args.onnx {
        let python = args.onnx_python.clone();
        extra_engines.push(Box::new(OnnxGraph::new(python, graph.clone())?));
    }
    let mut engines = engines(
        (&model, quant.as_ref().map(|q| &q.1)),
        &threads,
        extra_engines,
    );
    for (p, m, len) in &models {
        outln!(
            "{}: {} {}, model {}",
            p.display(),
            m.config().task,
            m.file().precision().name(),
            bytes_and_mib(*len),
        );
    }
    let counts: Vec<String> = args.threads.iter().map(usize::to_string).collect();
    outln!(
        "threads {} (the core's layers split over them; other engines: their own), {} runs after 1 warm-up",
        counts.join(", "),
        args.runs
    );
    let peak = crate::peak::measure();
    outln!("{}", peak_line(&peak));
    for &(w, h) in &args.sizes {
        let note = (extra.size_note)(w, h).map_err(named)?;
        if !note.is_empty() {
            outln!("size {w}x{h}: {note}");
        }
        for (p, m, _) in &models {
            let scratch = m
                .scratch_bytes(h, w)
                .map_err(|e| format!("{}: at {w}x{h}: {e}", p.display()))?;
            outln!(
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
        print_rows(&rows, &peak);
    }
    Ok(())
}

fn peak_line(peak: &Peak) -> String {
    let g = |v: Option<f64>| v.map_or("not measured on this CPU".into(), |v| format!("{v:.1}"));
    format!(
        "peak GMAC/s on this core: f32 FMA {}, int8 {} (exact i16 pairs {})",
        g(peak.f32),
        g(peak.int8),
        g(peak.int8_exact)
    )
}

/// The table of one size: the first row is the reference. GMAC/s are the convolutions'
/// MACs over the median time (all the other work included); % peak is of `peak` times the
/// engine's cores.
pub fn print_rows(rows: &[Row], peak: &Peak) {
    outln!(
        "  {:<22} {:>8} {:>10} {:>10} {:>10} {:>9} {:>14} {:>8} {:>7}",
        "engine",
        "fps",
        "p50 ms",
        "p99 ms",
        "min ms",
        "× ref",
        "max |Δd| px",
        "GMAC/s",
        "% peak"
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
        let rate = row.macs.map(|m| {
            (
                m.macs as f64 / row.median().as_secs_f64().max(1e-12) / 1e9,
                m,
            )
        });
        let of_peak = rate.and_then(|(r, m)| {
            let p = match m.arithmetic {
                Arithmetic::Float => peak.f32,
                Arithmetic::Int8 => peak.int8,
            };
            p.map(|p| format!("{:.0}", 100.0 * r / (p * m.workers as f64)))
        });
        outln!(
            "  {:<22} {:>8.3} {:>10.1} {:>10.1} {:>10.1} {:>9.2} {:>14} {:>8} {:>7}",
            row.engine,
            1.0 / row.median().as_secs_f64().max(1e-12),
            ms(row.median()),
            ms(row.percentile(99.0)),
            ms(row.min()),
            ratio,
            diff,
            rate.map_or("-".into(), |(r, _)| format!("{r:.1}")),
            of_peak.unwrap_or("-".into())
        );
    }
}
