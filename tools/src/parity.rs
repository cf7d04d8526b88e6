//! `s3m parity`: the float-vs-quantised report a safety assessor reads. Per layer (every tap
//! of docs/int8-scheme.md, pooled over the frames and iterations), how far the int8 network's
//! dequantised output is from the float network's: max and mean absolute error and SQNR; then
//! the end metrics of both models over the whole set (`s3m eval`'s tables).

use crate::CliError;
use crate::eval::{EvalArgs, evaluate};
use crate::inspect;
use crate::memory::scratch_for;
use crate::score::{Scores, Tables, to_json};
use clap::Args;
use s3m_core::exec::Serial;
use s3m_core::{Image, Model, Observer, Outputs, Stage, TapData};
use s3m_data::weights::Header;
use s3m_data::{self as data, Format};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ParityArgs {
    /// The float weight file (f32 or f16).
    #[arg(long)]
    pub float: PathBuf,
    /// Its int8 file (`s3m-train export --precision int8`).
    #[arg(long)]
    pub quant: PathBuf,
    /// Dataset root (a KITTI 2015 `training/` folder or a vKITTI2 root).
    #[arg(long)]
    pub data: PathBuf,
    /// Format of --data: kitti2015 or vkitti2.
    #[arg(long, default_value = "kitti2015")]
    pub format: Format,
    /// Frames of the per-layer comparison (the first N; the end metrics use the whole set).
    #[arg(long, default_value_t = 4)]
    pub layer_frames: usize,
    /// Only the first N samples for the end metrics.
    #[arg(long, value_parser = crate::args::at_least_one)]
    pub limit: Option<usize>,
    /// Frames run at once for the end metrics.
    #[arg(long, value_parser = crate::args::at_least_one)]
    pub jobs: Option<usize>,
    /// Print one JSON object instead of the tables.
    #[arg(long)]
    pub json: bool,
}

/// A tap's real meaning in the int8 network (the file's `quantisation.taps`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    Int8 { scale: f64, zero: f64 },
    Fixed { bits: i32, name: &'static str },
}

impl Kind {
    fn parse(v: &Value) -> Option<Kind> {
        let fixed = |bits, name| Some(Kind::Fixed { bits, name });
        match v["kind"].as_str()? {
            "int8" => Some(Kind::Int8 {
                scale: v["scale"].as_f64()?,
                zero: v["zero_point"].as_f64()?,
            }),
            "q3.12" => fixed(12, "q3.12"),
            "q0.15" => fixed(15, "q0.15"),
            "q16.16" => fixed(16, "q16.16"),
            _ => None,
        }
    }

    fn real(self, q: f64) -> f64 {
        match self {
            Kind::Int8 { scale, zero } => (q - zero) * scale,
            Kind::Fixed { bits, .. } => q / 2f64.powi(bits),
        }
    }

    fn label(self) -> String {
        match self {
            Kind::Int8 { scale, zero } => format!("int8 s={scale:.3e} z={zero}"),
            Kind::Fixed { name, .. } => name.to_string(),
        }
    }
}

/// One layer's divergence, pooled.
#[derive(Debug, Clone, Default)]
pub struct Divergence {
    pub values: u64,
    pub max_abs: f64,
    sum_abs: f64,
    signal: f64,
    noise: f64,
}

impl Divergence {
    pub fn mean_abs(&self) -> f64 {
        self.sum_abs / self.values.max(1) as f64
    }

    /// 10·log10(Σ f² / Σ (f − q)²) in dB (infinite when identical).
    pub fn sqnr_db(&self) -> f64 {
        10.0 * (self.signal / self.noise).log10()
    }
}

/// The float taps of one frame, in order.
#[derive(Default)]
struct Recorder {
    taps: Vec<(String, [usize; 3], Vec<f32>)>,
}

impl Observer for Recorder {
    fn stage(&mut self, _: Stage) {}
    fn wants_taps(&self) -> bool {
        true
    }
    fn tap(&mut self, name: &str, shape: [usize; 3], data: TapData<'_>) {
        if let TapData::F32(v) = data {
            self.taps.push((name.to_string(), shape, v.to_vec()));
        }
    }
}

/// Compares the int8 taps, as they come, with the recorded float ones.
struct Comparer<'a> {
    float: &'a [(String, [usize; 3], Vec<f32>)],
    kinds: &'a BTreeMap<String, Kind>,
    next: usize,
    layers: &'a mut Vec<(String, Kind, Divergence)>,
    error: Option<String>,
}

impl Observer for Comparer<'_> {
    fn stage(&mut self, _: Stage) {}
    fn wants_taps(&self) -> bool {
        true
    }
    fn tap(&mut self, name: &str, shape: [usize; 3], data: TapData<'_>) {
        if self.error.is_some() {
            return;
        }
        let i = self.next;
        self.next += 1;
        let Some((fname, fshape, f)) = self.float.get(i) else {
            self.error = Some(format!("int8 tap {i} ({name}) has no float twin"));
            return;
        };
        let Some(&kind) = self.kinds.get(name) else {
            self.error = Some(format!(
                "tap {name} is not in the int8 file's quantisation.taps"
            ));
            return;
        };
        if fname != name || *fshape != shape {
            self.error = Some(format!(
                "tap {i}: float {fname} {fshape:?} vs int8 {name} {shape:?}"
            ));
            return;
        }
        let q: Vec<f64> = match data {
            TapData::I8(v) => v.iter().map(|&x| f64::from(x)).collect(),
            TapData::I16(v) => v.iter().map(|&x| f64::from(x)).collect(),
            TapData::I32(v) => v.iter().map(|&x| f64::from(x)).collect(),
            TapData::F32(_) => {
                self.error = Some(format!("tap {name}: the int8 model gave floats"));
                return;
            }
        };
        let slot = match self.layers.iter().position(|l| l.0 == name) {
            Some(p) => p,
            None => {
                self.layers
                    .push((name.to_string(), kind, Divergence::default()));
                self.layers.len() - 1
            }
        };
        let d = &mut self.layers[slot].2;
        for (&fv, &qv) in f.iter().zip(&q) {
            let (fv, qv) = (f64::from(fv), kind.real(qv));
            let e = (fv - qv).abs();
            d.values += 1;
            d.max_abs = d.max_abs.max(e);
            d.sum_abs += e;
            d.signal += fv * fv;
            d.noise += e * e;
        }
    }
}

fn tap_kinds(path: &std::path::Path, bytes: &[u8]) -> Result<BTreeMap<String, Kind>, CliError> {
    let header = Header::read(path, bytes)?;
    let text = header.metadata.get("quantisation").ok_or_else(|| {
        format!(
            "{}: no `quantisation` metadata: not an int8 file",
            path.display()
        )
    })?;
    let v: Value = serde_json::from_str(text)
        .map_err(|e| format!("{}: metadata `quantisation`: {e}", path.display()))?;
    let taps = v["taps"]
        .as_object()
        .ok_or_else(|| format!("{}: quantisation.taps is missing", path.display()))?;
    taps.iter()
        .map(|(k, v)| {
            Kind::parse(v).map(|kind| (k.clone(), kind)).ok_or_else(|| {
                format!("{}: quantisation.taps.{k} is malformed", path.display()).into()
            })
        })
        .collect()
}

/// The per-layer divergences over the first `frames` frames, in forward order.
pub fn layers(
    args: &ParityArgs,
    float: &Model,
    quant: &Model,
    kinds: &BTreeMap<String, Kind>,
) -> Result<Vec<(String, Kind, Divergence)>, CliError> {
    let set = data::open(args.format, &args.data)?;
    let mut out = Vec::new();
    for i in 0..args.layer_frames.min(set.len()) {
        let s = set.sample(i)?;
        let (w, h) = s.left.dimensions();
        let (h, w) = (h as usize, w as usize);
        let image = |rgb| Image {
            rgb,
            height: h,
            width: w,
        };
        let (l, r) = (image(s.left.as_raw()), image(s.right.as_raw()));
        let frame = |e: s3m_core::Error| format!("{}: frame {}: {e}", set.root().display(), s.id);
        let mut rec = Recorder::default();
        let mut scratch = Vec::new();
        scratch_for(float, (w, h), &mut scratch, &Serial)
            .map_err(|e| format!("frame {}: {e}", s.id))?;
        float
            .infer(&l, &r, &mut scratch, &mut Outputs::default(), &mut rec)
            .map_err(frame)?;
        let mut cmp = Comparer {
            float: &rec.taps,
            kinds,
            next: 0,
            layers: &mut out,
            error: None,
        };
        scratch_for(quant, (w, h), &mut scratch, &Serial)
            .map_err(|e| format!("frame {}: {e}", s.id))?;
        quant
            .infer(&l, &r, &mut scratch, &mut Outputs::default(), &mut cmp)
            .map_err(frame)?;
        if let Some(e) = cmp.error {
            return Err(format!("frame {}: {e}", s.id).into());
        }
        if cmp.next != rec.taps.len() {
            return Err(format!(
                "frame {}: the float network has {} taps, the int8 one {}",
                s.id,
                rec.taps.len(),
                cmp.next
            )
            .into());
        }
        eprintln!("parity: layers of frame {} compared", s.id);
    }
    Ok(out)
}

fn metrics(args: &ParityArgs, model: &std::path::Path) -> Result<Scores, CliError> {
    let eval = EvalArgs {
        model: model.to_path_buf(),
        data: args.data.clone(),
        format: args.format,
        max_disparity: s3m_core::metrics::MAX_DISPARITY,
        json: false,
        limit: args.limit,
        jobs: args.jobs,
        per_frame: false,
        error_maps: None,
    };
    Ok(evaluate(&eval)?.0)
}

pub fn run(args: &ParityArgs) -> Result<(), CliError> {
    let fbytes = inspect::read_file(&args.float)?;
    let qbytes = inspect::read_file(&args.quant)?;
    let (mut ftable, mut qtable) = (s3m_core::TensorTable::new(), s3m_core::TensorTable::new());
    let float = inspect::load_model(&args.float, &fbytes, &mut ftable)?;
    let quant = inspect::load_model(&args.quant, &qbytes, &mut qtable)?;
    if float.config() != quant.config() {
        return Err(format!(
            "{} and {} are different networks (their configs differ)",
            args.float.display(),
            args.quant.display()
        )
        .into());
    }
    let kinds = tap_kinds(&args.quant, &qbytes)?;
    let layers = layers(args, &float, &quant, &kinds)?;
    let (fm, qm) = (metrics(args, &args.float)?, metrics(args, &args.quant)?);
    if args.json {
        let rows: Vec<Value> = layers
            .iter()
            .map(|(name, kind, d)| {
                json!({
                    "layer": name,
                    "kind": kind.label(),
                    "values": d.values,
                    "max_abs_error": d.max_abs,
                    "mean_abs_error": d.mean_abs(),
                    "sqnr_db": d.sqnr_db(),
                })
            })
            .collect();
        let report = json!({
            "float": args.float.display().to_string(),
            "quant": args.quant.display().to_string(),
            "layer_frames": args.layer_frames,
            "layers": rows,
            "metrics": {"float": to_json(&fm), "quant": to_json(&qm)},
        });
        outln!("{report}");
        return Ok(());
    }
    outln!(
        "per layer, int8 dequantised vs float ({} frames of {}):",
        args.layer_frames,
        args.data.display()
    );
    outln!(
        "  {:<48} {:<26} {:>12} {:>12} {:>9}",
        "layer",
        "int8 meaning",
        "max |err|",
        "mean |err|",
        "SQNR dB"
    );
    for (name, kind, d) in &layers {
        outln!(
            "  {name:<48} {:<26} {:>12.4e} {:>12.4e} {:>9.2}",
            kind.label(),
            d.max_abs,
            d.mean_abs(),
            d.sqnr_db()
        );
    }
    outln!("\nfloat: {}\n{}", args.float.display(), Tables(&fm));
    outln!("int8: {}\n{}", args.quant.display(), Tables(&qm));
    Ok(())
}
