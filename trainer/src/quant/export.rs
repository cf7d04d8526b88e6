//! The int8 file (docs/int8-scheme.md "Stored integers") from a float file and calibration
//! ranges: BN folding, per-channel weight scales, biases with the zero points folded in, the
//! overflow proof, Q31 multipliers, one scale per concat, the σ/tanh/exp tables. Every real
//! number is computed here once, in f64; the file holds only integers.

use super::calibrate::{RangeMethod, Ranges};
use super::plan::{self, Add, Conv, Cover, INPUT, Out, Plan, Point};
use crate::config::ModelConfig;
use crate::export::{CHECKSUM_PLACEHOLDER, Exported, FileTensor, assemble};
use safetensors::{Dtype, SafeTensors};
use serde_json::json;
use std::collections::{BTreeMap, BTreeSet};

/// The integer scheme this exporter writes (docs/int8-scheme.md).
pub const INTEGER_SCHEME: &str = "s3m-int8/1";

/// How weights are clipped before the per-channel scale is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WeightClip {
    /// clip = max |w| of the channel.
    Max,
    /// The clip of the channel minimising Σ (w − ŵ)² over 64 candidates in [max/2, max].
    Mse,
}

impl std::str::FromStr for WeightClip {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "max" => Ok(WeightClip::Max),
            "mse" => Ok(WeightClip::Mse),
            _ => Err(format!("`{s}`: expected max or mse")),
        }
    }
}

#[derive(Debug, Clone)]
pub struct Options {
    pub ranges: RangeMethod,
    pub weights: WeightClip,
    /// Recorded in the file: where the calibration frames came from.
    pub source: String,
}

#[derive(Debug, thiserror::Error)]
pub enum QuantError {
    #[error("the float file: {0}")]
    File(String),
    #[error(transparent)]
    Unsupported(#[from] plan::Unsupported),
    #[error("no calibration data reached {0} (did calibration run any frame?)")]
    NoRange(String),
    #[error(
        "{layer}: an accumulator could overflow i32 ({k} products of ≤ 127·128 plus a bias of \
         {bias}); s3m-int8/1 refuses such a layer"
    )]
    Overflow { layer: String, k: usize, bias: i64 },
    #[error("{layer}: multiplier {m:e} is outside what a Q31 requant with 1 ≤ t ≤ 62 can hold")]
    Multiplier { layer: String, m: f64 },
    #[error("float tensor {0} is not used by the int8 network (the exporter would drop it)")]
    Unused(String),
}

/// An int8 tensor's real meaning: (q − zero)·scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Q {
    pub scale: f64,
    pub zero: f64,
}

/// The input: q = v − 128 means (q + 0.5)·2/255.
const INPUT_Q: Q = Q {
    scale: 2.0 / 255.0,
    zero: -0.5,
};

/// (m, t) with m·2^−t = `real`, m ∈ [2^30, 2^31), 1 ≤ t ≤ 62.
pub fn multiplier(real: f64, layer: &str) -> Result<(i32, i32), QuantError> {
    let bad = || QuantError::Multiplier {
        layer: layer.to_string(),
        m: real,
    };
    if !(real.is_finite() && real > 0.0) {
        return Err(bad());
    }
    let mut e = real.log2().floor() as i32 + 1;
    let mut f = real / 2f64.powi(e);
    while f >= 1.0 {
        f /= 2.0;
        e += 1;
    }
    while f < 0.5 {
        f *= 2.0;
        e -= 1;
    }
    let mut m = (f * 2f64.powi(31)).round_ties_even() as i64;
    if m == 1 << 31 {
        m = 1 << 30;
        e += 1;
    }
    let t = 31 - e;
    match (1..=62).contains(&t) {
        true => Ok((m as i32, t)),
        false => Err(bad()),
    }
}

pub fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// T[j] = sat16(round(2^15·g((128j − 32768)/2^12))) for j < 513: σ or tanh from Q3.12 to
/// Q0.15 (docs/int8-scheme.md "Tables").
pub fn activation_table(g: fn(f64) -> f64) -> Vec<i16> {
    (0..513)
        .map(|j: i32| {
            let x = f64::from(128 * j - 32768) / 4096.0;
            (g(x) * 32768.0).round_ties_even().clamp(-32768.0, 32767.0) as i16
        })
        .collect()
}

/// E[i] = round(2^16·exp(−i·s_mask)), i < 256 (E[0] = 2^16): convex upsampling's softmax.
pub fn exp_table(mask_scale: f64) -> Vec<i32> {
    (0..256)
        .map(|i| (65536.0 * (-f64::from(i) * mask_scale).exp()).round_ties_even() as i32)
        .collect()
}

/// Asymmetric int8 parameters covering [lo, hi] (and 0).
fn asymmetric(lo: f64, hi: f64) -> Q {
    let lo = lo.min(0.0);
    let hi = hi.max(0.0).max(lo + 1e-6);
    let scale = (hi - lo) / 255.0;
    let zero = (-128.0 - lo / scale).round_ties_even().clamp(-128.0, 127.0);
    Q { scale, zero }
}

fn symmetric(lo: f64, hi: f64) -> Q {
    Q {
        scale: lo.abs().max(hi.abs()).max(1e-6) / 127.0,
        zero: 0.0,
    }
}

/// The float file's tensors as f64, by name.
struct Float {
    tensors: BTreeMap<String, (Vec<usize>, Vec<f64>)>,
    metadata: BTreeMap<String, String>,
    used: BTreeSet<String>,
}

impl Float {
    fn parse(bytes: &[u8]) -> Result<Self, QuantError> {
        let err = |e: &dyn std::fmt::Display| QuantError::File(e.to_string());
        let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| err(&e))?;
        let st = SafeTensors::deserialize(bytes).map_err(|e| err(&e))?;
        let mut tensors = BTreeMap::new();
        for (name, view) in st.tensors() {
            let data = view.data();
            let values: Vec<f64> = match view.dtype() {
                Dtype::F32 => data
                    .chunks_exact(4)
                    .map(|b| f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])))
                    .collect(),
                Dtype::F16 => data
                    .chunks_exact(2)
                    .map(|b| f64::from(half::f16::from_le_bytes([b[0], b[1]])))
                    .collect(),
                d => return Err(err(&format!("tensor {name} is {d:?}, not a float file"))),
            };
            tensors.insert(name, (view.shape().to_vec(), values));
        }
        Ok(Float {
            tensors,
            metadata: header
                .metadata()
                .clone()
                .unwrap_or_default()
                .into_iter()
                .collect(),
            used: BTreeSet::new(),
        })
    }

    fn take(&mut self, name: &str) -> Result<&(Vec<usize>, Vec<f64>), QuantError> {
        self.used.insert(name.to_string());
        self.tensors
            .get(name)
            .ok_or_else(|| QuantError::File(format!("tensor {name} is missing")))
    }

    fn meta(&self, key: &str) -> Result<&str, QuantError> {
        self.metadata
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| QuantError::File(format!("metadata `{key}` is missing")))
    }
}

/// Union-find over int8 tensor names.
#[derive(Default)]
struct Groups {
    parent: BTreeMap<String, String>,
}

impl Groups {
    fn root(&mut self, x: &str) -> String {
        let p = self
            .parent
            .entry(x.to_string())
            .or_insert_with(|| x.to_string())
            .clone();
        if p == x {
            return p;
        }
        let r = self.root(&p);
        self.parent.insert(x.to_string(), r.clone());
        r
    }

    fn join(&mut self, a: &str, b: &str) {
        let (ra, rb) = (self.root(a), self.root(b));
        if ra != rb {
            self.parent.insert(ra, rb);
        }
    }
}

/// Every int8 tensor's parameters, from the plan's sharing rules and the ranges.
fn scales(
    plan: &Plan,
    ranges: &Ranges,
    method: RangeMethod,
) -> Result<BTreeMap<String, Q>, QuantError> {
    let mut g = Groups::default();
    let mut names: BTreeSet<String> = BTreeSet::new();
    for c in &plan.convs {
        if c.input != INPUT {
            names.insert(c.input.clone());
        }
        if let Out::Int8 { tensor, .. } = &c.out {
            names.insert(tensor.clone());
        }
    }
    for a in &plan.adds {
        names.extend([a.x.clone(), a.y.clone(), a.name.clone()]);
    }
    for p in &plan.points {
        names.insert(p.output());
    }
    for (a, b) in &plan.same {
        g.join(a, b);
    }
    let mut span: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    let mut widen = |root: String, (lo, hi): (f64, f64)| {
        let e = span.entry(root).or_insert((lo, hi));
        *e = (e.0.min(lo), e.1.max(hi));
    };
    for n in &names {
        if let Some(t) = ranges.taps.get(n) {
            widen(g.root(n), t.range(method));
        }
    }
    for (n, cover) in &plan.covers {
        let r = match cover {
            Cover::Range(lo, hi) => (*lo, *hi),
            Cover::Tap(t) => ranges
                .taps
                .get(t)
                .ok_or_else(|| QuantError::NoRange(t.clone()))?
                .range(method),
        };
        widen(g.root(n), r);
    }
    let symmetric_roots: BTreeSet<String> = plan.symmetric.iter().map(|n| g.root(n)).collect();
    let mut out = BTreeMap::new();
    for n in names {
        let root = g.root(&n);
        let &(lo, hi) = span
            .get(&root)
            .ok_or_else(|| QuantError::NoRange(n.clone()))?;
        let q = match symmetric_roots.contains(&root) {
            true => symmetric(lo, hi),
            false => asymmetric(lo, hi),
        };
        out.insert(n, q);
    }
    Ok(out)
}

fn i32_tensor(name: String, shape: Vec<usize>, values: &[i64]) -> FileTensor {
    FileTensor {
        name,
        dtype: "I32",
        shape,
        data: values
            .iter()
            .flat_map(|&v| (v as i32).to_le_bytes())
            .collect(),
    }
}

/// Per-channel symmetric clip of one output channel's weights.
fn clip(w: &[f64], how: WeightClip) -> f64 {
    let max = w.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    match how {
        WeightClip::Max => max,
        WeightClip::Mse => {
            (32..=64)
                .map(|i| max * f64::from(i) / 64.0)
                .map(|c| {
                    let s = c / 127.0;
                    let err: f64 = w
                        .iter()
                        .map(|v| (v - (v / s).round_ties_even().clamp(-127.0, 127.0) * s).powi(2))
                        .sum();
                    (c, err)
                })
                .fold(
                    (max, f64::INFINITY),
                    |best, (c, e)| if e < best.1 { (c, e) } else { best },
                )
                .0
        }
    }
}

struct Writer<'a> {
    float: Float,
    q: &'a BTreeMap<String, Q>,
    out: Vec<FileTensor>,
    taps: serde_json::Map<String, serde_json::Value>,
    weights: WeightClip,
    epsilon: f64,
}

impl Writer<'_> {
    fn q(&self, name: &str) -> Q {
        match name {
            INPUT => INPUT_Q,
            _ => self.q[name],
        }
    }

    fn tap_int8(&mut self, name: &str) {
        let q = self.q(name);
        self.taps.insert(
            name.to_string(),
            json!({"kind": "int8", "scale": q.scale, "zero_point": q.zero}),
        );
    }

    fn tap_fixed(&mut self, name: &str, kind: &str) {
        self.taps.insert(name.to_string(), json!({ "kind": kind }));
    }

    fn conv(&mut self, c: &Conv) -> Result<(), QuantError> {
        let (shape, w) = self.float.take(&format!("{}.weight", c.name))?.clone();
        let o = shape[0];
        let k = w.len() / o;
        let bias_name = format!("{}.bias", c.name);
        let mut b = match self.float.tensors.contains_key(&bias_name) {
            true => self.float.take(&bias_name)?.1.clone(),
            false => vec![0.0; o],
        };
        let mut w = w;
        if let Some(norm) = &c.norm {
            let bn =
                |f: &mut Float, p: &str| f.take(&format!("{norm}.batch.{p}")).map(|t| t.1.clone());
            let gamma = bn(&mut self.float, "gamma")?;
            let beta = bn(&mut self.float, "beta")?;
            let mean = bn(&mut self.float, "running_mean")?;
            let var = bn(&mut self.float, "running_var")?;
            for ch in 0..o {
                let a = gamma[ch] / (var[ch] + self.epsilon).sqrt();
                w[ch * k..(ch + 1) * k].iter_mut().for_each(|v| *v *= a);
                b[ch] = (b[ch] - mean[ch]) * a + beta[ch];
            }
        }
        w.iter_mut()
            .chain(b.iter_mut())
            .for_each(|v| *v *= c.factor);
        let qin = self.q(&c.input);
        let fill = if c.input == INPUT { 0.0 } else { qin.zero };
        let (s_out, z_out) = match &c.out {
            Out::Int8 { tensor, .. } => {
                let q = self.q(tensor);
                (q.scale, q.zero)
            }
            Out::Q12 => (2f64.powi(-12), 0.0),
            Out::Q16 => (2f64.powi(-16), 0.0),
        };
        let mut wq = Vec::with_capacity(w.len());
        let (mut bias, mut requant) = (Vec::with_capacity(o), Vec::with_capacity(2 * o));
        for ch in 0..o {
            let row = &w[ch * k..(ch + 1) * k];
            let c_clip = clip(row, self.weights);
            let s_w = if c_clip > 0.0 { c_clip / 127.0 } else { 1.0 };
            let qs: Vec<i64> = row
                .iter()
                .map(|v| (v / s_w).round_ties_even().clamp(-127.0, 127.0) as i64)
                .collect();
            let sum: i64 = qs.iter().sum();
            let bq = (b[ch] / (qin.scale * s_w) - qin.zero * sum as f64).round_ties_even();
            if bq.is_nan() || bq.abs() + (k as f64) * 127.0 * 128.0 >= 2f64.powi(31) {
                return Err(QuantError::Overflow {
                    layer: c.name.clone(),
                    k,
                    bias: bq as i64,
                });
            }
            let (m, t) = multiplier(qin.scale * s_w / s_out, &c.name)?;
            bias.push(bq as i64);
            requant.extend([i64::from(m), i64::from(t)]);
            wq.extend(qs);
        }
        self.out.push(FileTensor {
            name: format!("{}.weight", c.name),
            dtype: "I8",
            shape,
            data: wq.iter().map(|&v| v as i8 as u8).collect(),
        });
        self.out
            .push(i32_tensor(format!("{}.bias", c.name), vec![o], &bias));
        self.out.push(i32_tensor(
            format!("{}.requant", c.name),
            vec![o, 2],
            &requant,
        ));
        self.out.push(i32_tensor(
            format!("{}.zero", c.name),
            vec![2],
            &[fill as i64, z_out as i64],
        ));
        match &c.out {
            Out::Int8 { tensor, .. } => self.tap_int8(tensor),
            Out::Q12 => self.tap_fixed(&c.name, "q3.12"),
            Out::Q16 => self.tap_fixed(&c.name, "q16.16"),
        }
        Ok(())
    }

    fn add(&mut self, a: &Add) -> Result<(), QuantError> {
        let (x, y, o) = (self.q(&a.x), self.q(&a.y), self.q(&a.name));
        let common = 2.0 * x.scale.max(y.scale);
        let (mx, tx) = multiplier(x.scale / common, &a.name)?;
        let (my, ty) = multiplier(y.scale / common, &a.name)?;
        let (mo, to) = multiplier(common / (2f64.powi(20) * o.scale), &a.name)?;
        let v = [
            x.zero as i64,
            mx.into(),
            tx.into(),
            y.zero as i64,
            my.into(),
            ty.into(),
        ];
        let v = [&v[..], &[mo.into(), to.into(), o.zero as i64]].concat();
        self.out
            .push(i32_tensor(format!("{}.add", a.name), vec![9], &v));
        self.tap_int8(&a.name);
        Ok(())
    }

    fn point(&mut self, p: &Point) -> Result<(), QuantError> {
        let name = p.name();
        let out = self.q(&p.output());
        let reals: Vec<f64> = match p {
            Point::Corr {
                fmap,
                levels,
                channels,
            } => {
                let sf = self.q(fmap).scale;
                (0..*levels)
                    .map(|k| {
                        sf * sf / ((*channels as f64).sqrt() * 2f64.powi(k as i32 + 16) * out.scale)
                    })
                    .collect()
            }
            Point::Flow => vec![2f64.powi(-16) / out.scale],
            Point::Hidden(_) => vec![2f64.powi(-15) / out.scale],
            Point::Pool(_) => vec![2f64.powi(-15) / (9.0 * out.scale)],
            Point::Disparity { max } => vec![2f64.powi(-16) / (max * out.scale)],
        };
        let mut mt = Vec::new();
        for r in &reals {
            let (m, t) = multiplier(*r, &name)?;
            mt.extend([i64::from(m), i64::from(t)]);
        }
        self.out.push(i32_tensor(
            format!("{name}.requant"),
            vec![reals.len(), 2],
            &mt,
        ));
        self.out.push(i32_tensor(
            format!("{name}.zero"),
            vec![1],
            &[out.zero as i64],
        ));
        if matches!(p, Point::Corr { .. } | Point::Disparity { .. }) {
            self.tap_int8(&p.output());
        }
        Ok(())
    }

    /// σ, tanh (Q3.12 → Q0.15, 513 entries) and the convex upsampling's exp table.
    fn tables(&mut self, mask_scale: f64) {
        for (name, g) in [
            ("tables.sigmoid", sigmoid as fn(f64) -> f64),
            ("tables.tanh", f64::tanh),
        ] {
            self.out.push(FileTensor {
                name: name.into(),
                dtype: "I16",
                shape: vec![513],
                data: activation_table(g)
                    .iter()
                    .flat_map(|v| v.to_le_bytes())
                    .collect(),
            });
        }
        let exp: Vec<i64> = exp_table(mask_scale).into_iter().map(i64::from).collect();
        self.out
            .push(i32_tensor("stereo.upsample.exp".into(), vec![256], &exp));
    }
}

/// The plan of a float file (what its config's int8 network is), from the core's walk.
pub fn plan_of(float_file: &[u8]) -> Result<Plan, QuantError> {
    let mut table = s3m_core::TensorTable::new();
    let model = s3m_core::Model::new(float_file, &mut table)
        .map_err(|e| QuantError::File(format!("the core refuses it: {e}")))?;
    plan::derive(&model).map_err(|e| match e {
        plan::PlanError::Unsupported(u) => QuantError::Unsupported(u),
        plan::PlanError::Walk(e) => QuantError::File(e),
    })
}

fn config(float: &Float) -> Result<s3m_core::config::Config, QuantError> {
    let cfg: ModelConfig = serde_json::from_str(float.meta("config")?)
        .map_err(|e| QuantError::File(format!("metadata `config`: {e}")))?;
    Ok(cfg.net)
}

/// The int8 file of `float_file` with the activation ranges calibration recorded.
pub fn quantise(
    float_file: &[u8],
    ranges: &Ranges,
    opts: &Options,
) -> Result<Exported, QuantError> {
    let plan = plan_of(float_file)?;
    let float = Float::parse(float_file)?;
    let cfg = config(&float)?;
    let q = scales(&plan, ranges, opts.ranges)?;
    let epsilon: f64 = float
        .meta("norm_epsilon")?
        .parse()
        .map_err(|e| QuantError::File(format!("metadata `norm_epsilon`: {e}")))?;
    let mut w = Writer {
        float,
        q: &q,
        out: Vec::new(),
        taps: serde_json::Map::new(),
        weights: opts.weights,
        epsilon,
    };
    for c in &plan.convs {
        w.conv(c)?;
    }
    for a in &plan.adds {
        w.add(a)?;
    }
    for p in &plan.points {
        w.point(p)?;
    }
    if plan.stereo {
        let mask = w.q("stereo.update.mask_head.conv2").scale;
        w.tables(mask);
        for tap in ["stereo.flow", "stereo.upsample"] {
            w.tap_fixed(tap, "q16.16");
        }
        for k in 0..cfg.update.gru_levels {
            w.tap_fixed(&format!("stereo.encoder.context.{k}.hidden"), "q0.15");
            w.tap_fixed(&format!("stereo.update.grus.{k}"), "q0.15");
        }
    }
    if let Some(unused) = w.float.tensors.keys().find(|n| !w.float.used.contains(*n)) {
        return Err(QuantError::Unused(unused.clone()));
    }
    let mut metadata: BTreeMap<&'static str, String> = BTreeMap::new();
    // Everything of the float file's metadata but what says it is a float file.
    for key in s3m_core::file::METADATA_KEYS {
        if !matches!(key, "precision" | "integer_scheme" | "checksum") {
            metadata.insert(key, w.float.meta(key)?.to_string());
        }
    }
    metadata.insert("precision", "int8".into());
    metadata.insert("integer_scheme", INTEGER_SCHEME.into());
    metadata.insert("checksum", CHECKSUM_PLACEHOLDER.into());
    let quantisation = json!({
        "calibration": {
            "frames": ranges.frames(),
            "ranges": opts.ranges.to_string(),
            "weights": format!("{:?}", opts.weights).to_lowercase(),
            "source": opts.source,
        },
        "taps": w.taps,
    });
    metadata.insert("quantisation", quantisation.to_string());
    Ok(assemble(&metadata, w.out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn multipliers_are_q31_with_one_rounding() {
        let mut x = 0.7311f64;
        for i in 0..2000 {
            // Reals from 1e−9 to 1e8, and the edge just below a power of two.
            let real = match i {
                0 => 1.0 - 1e-13,
                1 => 0.5,
                // What 1 ≤ t ≤ 62 holds: [2^−32, 2^30).
                _ => 10f64.powf(-9.0 + 17.0 * x),
            };
            x = (x * 3.7 + 0.1234).fract();
            let (m, t) = multiplier(real, "test").unwrap();
            assert!(
                (1 << 30..1i64 << 31).contains(&i64::from(m)),
                "{real}: m {m}"
            );
            assert!((1..=62).contains(&t), "{real}: t {t}");
            let back = f64::from(m) * 2f64.powi(-t);
            assert!(
                ((back - real) / real).abs() <= 2f64.powi(-31),
                "{real} → {back}"
            );
        }
        assert_eq!(multiplier(1.0 - 1e-13, "x").unwrap(), (1 << 30, 30));
        assert_eq!(multiplier(0.5, "x").unwrap(), (1 << 30, 31));
        for bad in [0.0, -1.0, f64::NAN, 2f64.powi(31), 1e-20] {
            assert!(
                matches!(multiplier(bad, "x"), Err(QuantError::Multiplier { .. })),
                "{bad}"
            );
        }
    }

    #[test]
    fn activation_parameters_cover_the_range_and_zero() {
        let relu = asymmetric(0.0, 2.55);
        assert!((relu.scale - 0.01).abs() < 1e-12);
        assert_eq!(relu.zero, -128.0);
        let q = asymmetric(-1.0, 3.0);
        assert!((q.scale - 4.0 / 255.0).abs() < 1e-12);
        // (q − z)·s must reach both ends within half a step, and 0 exactly.
        assert!(((-128.0 - q.zero) * q.scale + 1.0).abs() <= q.scale / 2.0);
        assert!(((127.0 - q.zero) * q.scale - 3.0).abs() <= q.scale / 2.0);
        assert_eq!(
            asymmetric(2.0, 5.0).zero,
            -128.0,
            "a positive range still holds 0"
        );
        assert_eq!(asymmetric(-5.0, -2.0).zero, 127.0);
        let s = symmetric(-0.5, 1.27);
        assert_eq!((s.scale, s.zero), (0.01, 0.0));
    }

    #[test]
    fn mse_clip_never_loses_to_max() {
        let w: Vec<f64> = (0..300)
            .map(|i| {
                ((i * 7919 % 1000) as f64 / 1000.0 - 0.5).powi(3) * if i == 0 { 40.0 } else { 1.0 }
            })
            .collect();
        let err = |c: f64| {
            let s = c / 127.0;
            w.iter()
                .map(|v| (v - (v / s).round_ties_even().clamp(-127.0, 127.0) * s).powi(2))
                .sum::<f64>()
        };
        let (max, mse) = (clip(&w, WeightClip::Max), clip(&w, WeightClip::Mse));
        assert!(mse <= max && mse >= max / 2.0);
        assert!(err(mse) <= err(max));
    }
}
