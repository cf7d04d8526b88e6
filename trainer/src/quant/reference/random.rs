//! Random int8 weight files for tests: every tensor the configured network reads, with
//! integers in the scheme's ranges and multipliers that keep activations in a working range
//! (not saturated, not zero), so that a forward pass exercises every operator.

use super::RefError;
use super::net::Net;
use super::params::{self, Add, Conv, ConvSpec, OutSpec, Point, PointSpec, Source, Zp};
use super::prim;
use crate::config::ModelConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use safetensors::Dtype;
use serde::Serialize;

/// The `integer_scheme` the reference implements.
pub const INTEGER_SCHEME: &str = "s3m-int8/1";

/// σ/tanh/EXP and every layer's integers, drawn from a seeded stream.
pub struct RandomSource {
    rng: ChaCha8Rng,
    /// (name, dtype, shape, little-endian bytes) of every tensor generated.
    pub tensors: Vec<(String, Dtype, Vec<usize>, Vec<u8>)>,
}

fn i32_bytes(v: &[i64]) -> Vec<u8> {
    v.iter()
        .flat_map(|&x| i32::try_from(x).expect("an I32 value").to_le_bytes())
        .collect()
}

/// Typical rms of x − z of an int8 activation after a ReLU (most values at the zero point)
/// and otherwise, and the std of a uniform int8 weight.
const ACT_RELU: f64 = 21.0;
const ACT: f64 = 40.0;
const WEIGHT: f64 = 73.0;

impl RandomSource {
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            tensors: Vec::new(),
        }
    }

    fn record(&mut self, name: String, dtype: Dtype, shape: Vec<usize>, bytes: Vec<u8>) {
        self.tensors.push((name, dtype, shape, bytes));
    }

    fn zero(&mut self, zp: Zp) -> i64 {
        match zp {
            Zp::Relu => -128,
            Zp::Free => self.rng.random_range(-20..=20),
            Zp::Sym => 0,
            Zp::Fixed(z) => z,
        }
    }

    /// (m, t) of `real` scaled by a random factor in [0.8, 1.25).
    fn mt(&mut self, real: f64) -> (i64, i64) {
        let jitter = self.rng.random_range(0.8..1.25);
        let (m, t) = crate::quant::export::multiplier(real * jitter, "random")
            .map(|(m, t)| (i64::from(m), t as u32))
            .expect("a multiplier within the scheme");
        (m, i64::from(t))
    }
}

impl Source for RandomSource {
    fn conv(&mut self, spec: &ConvSpec) -> Result<Conv, RefError> {
        let (o, kk) = (spec.cout, spec.cin * spec.k * spec.k);
        let weight: Vec<i64> = (0..o * kk)
            .map(|_| self.rng.random_range(-127..=127))
            .collect();
        let act = if spec.z_in == -128 { ACT_RELU } else { ACT };
        let spread = (kk as f64).sqrt() * act * WEIGHT;
        // The field's updates lean negative, as a real field (−disparity) does.
        let (lo, hi) = match spec.out {
            OutSpec::Q16 => (-1.5, -0.5),
            _ => (-0.5, 0.5),
        };
        let bias: Vec<i64> = weight
            .chunks_exact(kk)
            .map(|w| {
                let b = self.rng.random_range(lo..hi) * spread;
                b.round() as i64 - spec.z_in * w.iter().sum::<i64>()
            })
            .collect();
        let (target, z_out) = match spec.out {
            OutSpec::Int8 { zp, .. } => (30.0, self.zero(zp)),
            OutSpec::Q12 => (1500.0, 0),
            OutSpec::Q16 => (16384.0, 0),
        };
        let requant: Vec<i64> = (0..o)
            .flat_map(|_| {
                let (m, t) = self.mt(target / spread);
                [m, t]
            })
            .collect();
        let zero = [spec.z_in, z_out];
        let n = spec.name;
        let w_bytes = weight.iter().map(|&w| w as i8 as u8).collect();
        self.record(
            format!("{n}.weight"),
            Dtype::I8,
            vec![o, spec.cin, spec.k, spec.k],
            w_bytes,
        );
        self.record(format!("{n}.bias"), Dtype::I32, vec![o], i32_bytes(&bias));
        self.record(
            format!("{n}.requant"),
            Dtype::I32,
            vec![o, 2],
            i32_bytes(&requant),
        );
        self.record(format!("{n}.zero"), Dtype::I32, vec![2], i32_bytes(&zero));
        params::conv_from_parts(spec, &weight, &bias, &requant, &zero)
    }

    fn add(&mut self, name: &str, zx: i64, zy: i64, zp: Zp) -> Result<Add, RefError> {
        let (mx, tx) = self.mt(0.4);
        let (my, ty) = self.mt(0.4);
        let (mo, to) = self.mt(1.5 / f64::from(1 << 20));
        let zo = self.zero(zp);
        let p = [zx, mx, tx, zy, my, ty, mo, to, zo];
        self.record(format!("{name}.add"), Dtype::I32, vec![9], i32_bytes(&p));
        params::add_from_parts(name, &p)
    }

    fn point(&mut self, spec: &PointSpec) -> Result<Point, RefError> {
        let requant: Vec<i64> = spec
            .gains
            .iter()
            .flat_map(|&g| {
                let (m, t) = self.mt(g);
                [m, t]
            })
            .collect();
        let zero = self.zero(spec.zp);
        let n = spec.name;
        self.record(
            format!("{n}.requant"),
            Dtype::I32,
            vec![spec.gains.len(), 2],
            i32_bytes(&requant),
        );
        self.record(format!("{n}.zero"), Dtype::I32, vec![1], i32_bytes(&[zero]));
        params::point_from_parts(n, &requant, zero)
    }

    fn table(&mut self, name: &str) -> Result<Vec<i64>, RefError> {
        let t = match name {
            "tables.sigmoid" => host_table(crate::quant::export::sigmoid),
            "tables.tanh" => host_table(f64::tanh),
            other => unreachable!("no table {other}"),
        };
        let bytes = t.iter().flat_map(|&v| (v as i16).to_le_bytes()).collect();
        self.record(name.to_string(), Dtype::I16, vec![prim::TABLE_LEN], bytes);
        Ok(t)
    }

    fn exp_table(&mut self) -> Result<Vec<i64>, RefError> {
        let s_mask = self.rng.random_range(0.02..0.08);
        let e: Vec<i64> = crate::quant::export::exp_table(s_mask)
            .into_iter()
            .map(i64::from)
            .collect();
        let name = "stereo.upsample.exp";
        self.record(name.to_string(), Dtype::I32, vec![256], i32_bytes(&e));
        params::check_exp(name, &e)?;
        Ok(e)
    }

    fn warn(&mut self, message: String) {
        panic!("the random generator made an inconsistent file: {message}");
    }
}

#[derive(Serialize)]
struct Normalisation {
    layout: &'static str,
    scale: f32,
    offset: f32,
}

#[derive(Serialize)]
struct Entry<'a> {
    dtype: &'a str,
    shape: &'a [usize],
    data_offsets: [usize; 2],
}

fn dtype_name(d: Dtype) -> &'static str {
    match d {
        Dtype::I8 => "I8",
        Dtype::I16 => "I16",
        Dtype::I32 => "I32",
        other => unreachable!("no {other:?} tensor in an int8 file"),
    }
}

/// A random int8 weight file of `cfg` (seeded: the same seed gives the same bytes), with the
/// metadata of an exported file (format, config, classes, precision `int8`, integer_scheme,
/// a `quantisation` entry saying it is random, and a valid CRC-32 checksum).
pub fn random_file(cfg: &ModelConfig, seed: u64) -> Result<Vec<u8>, RefError> {
    let mut src = RandomSource::new(seed);
    Net::load(cfg, &mut src)?;
    let mut tensors = src.tensors;
    tensors.sort_by(|a, b| a.0.cmp(&b.0));
    let classes: Vec<String> = (0..cfg.classes).map(|c| format!("class{c}")).collect();
    let colors: Vec<[u8; 3]> = (0..cfg.classes)
        .map(|c| {
            [
                (c * 40 % 256) as u8,
                (255 - c * 20 % 256) as u8,
                (c * 90 % 256) as u8,
            ]
        })
        .collect();
    let normalisation = Normalisation {
        layout: "rgb8",
        scale: 2.0 / 255.0,
        offset: -1.0,
    };
    let quantisation = serde_json::json!({"method": "random", "seed": seed, "taps": {}});
    let metadata: std::collections::BTreeMap<&str, String> = [
        ("format", "s3m".to_string()),
        ("format_version", "1".to_string()),
        ("config", json(cfg)),
        ("classes", json(&classes)),
        ("class_colors", json(&colors)),
        ("input_normalisation", json(&normalisation)),
        ("norm_epsilon", json(&1e-5f64)),
        ("precision", "int8".to_string()),
        ("integer_scheme", INTEGER_SCHEME.to_string()),
        ("quantisation", quantisation.to_string()),
        ("checksum", "crc32:00000000".to_string()),
    ]
    .into_iter()
    .collect();
    let mut header = format!("{{\"__metadata__\":{}", json(&metadata));
    let mut data = Vec::new();
    for (name, dtype, shape, bytes) in &tensors {
        let entry = Entry {
            dtype: dtype_name(*dtype),
            shape,
            data_offsets: [data.len(), data.len() + bytes.len()],
        };
        header.push_str(&format!(",{}:{}", json(name), json(&entry)));
        data.extend_from_slice(bytes);
    }
    header.push('}');
    while !(8 + header.len()).is_multiple_of(8) {
        header.push(' ');
    }
    let mut file = (header.len() as u64).to_le_bytes().to_vec();
    file.extend_from_slice(header.as_bytes());
    file.extend_from_slice(&data);
    let marker = br#""checksum":"crc32:"#;
    let at = file
        .windows(marker.len())
        .position(|w| w == marker)
        .expect("the header holds the checksum")
        + marker.len();
    let mut h = crc32fast::Hasher::new();
    h.update(&file[..at]);
    h.update(&file[at + 8..]);
    let digits = format!("{:08x}", h.finalize());
    file[at..at + 8].copy_from_slice(digits.as_bytes());
    Ok(file)
}

fn json<T: Serialize + ?Sized>(value: &T) -> String {
    serde_json::to_string(value).expect("plain values serialise")
}

/// The exporter's σ/tanh table, widened.
pub(crate) fn host_table(g: fn(f64) -> f64) -> Vec<i64> {
    crate::quant::export::activation_table(g)
        .into_iter()
        .map(i64::from)
        .collect()
}
