//! The int8 network as a QDQ graph (QuantizeLinear → DequantizeLinear pairs, TensorRT's
//! explicit quantisation), where the s3m-int8 scheme (docs/int8-scheme.md) can say it:
//!
//! - every map the int8 network holds as int8 is quantised with the int8 file's scale and zero
//!   point: the layers tapped as `int8` in its `quantisation` metadata (convs, residual and
//!   fusion adds, the correlation lookup's requant point, the FFA's disparity input, the mask
//!   and class logits) and the requant points `stereo.flow`, `<level>.hidden` and
//!   `<level>.pool` (scale from their multiplier: s = LSB of the wide input / M);
//! - every conv reads the int8 file's own weights (BN folded, symmetric per output channel)
//!   through DequantizeLinear on axis 0, with s_w = M·s_out/s_in from its requant multipliers,
//!   and the float bias (bias + z_in·Σw)·s_in·s_w, so the weights are the calibration's exactly.
//!
//! What stays float, where the core's integer network is not int8 (ONNX has no Q3.12, Q0.15 or
//! Q16.16, and TensorRT quantises no int16): the GRU gates and states and their σ/tanh tables,
//! the conv outputs in Q3.12 and Q16.16, the disparity field and its updates, the correlation
//! volume (i32 sums in the core), convex upsampling's softmax (an exp table), the rounding of
//! every requant (the core rounds half up in integers), and the input (8-bit values either
//! way; the core pads the stem with the input's zero point −0.5, half an LSB off the float
//! network's 0 at the border). So ONNX Runtime's int8 follows the core's closely, not bit for
//! bit, and need not.

use super::graph::{Attr, Graph};
use safetensors::{Dtype, SafeTensors};
use std::collections::HashMap;

/// The int8 file: its tensors, and the real scale and zero point of each int8 tap, or the LSB
/// of each fixed-point one.
pub struct Quant<'q> {
    file: SafeTensors<'q>,
    taps: HashMap<String, Tap>,
}

/// A tap's number format.
#[derive(Clone, Copy)]
pub enum Tap {
    Int8 {
        scale: f32,
        zero: f32,
    },
    /// Q3.12, Q0.15 or Q16.16: the LSB.
    Fixed(f64),
}

type R<T> = Result<T, String>;

impl<'q> Quant<'q> {
    pub fn read(int8: &'q [u8]) -> R<Self> {
        let (_, meta) = SafeTensors::read_metadata(int8).map_err(|e| e.to_string())?;
        let meta = meta.metadata().as_ref().ok_or("no metadata")?;
        if meta.get("precision").map(String::as_str) != Some("int8") {
            return Err("not an int8 weight file".into());
        }
        let q = meta.get("quantisation").ok_or("no quantisation metadata")?;
        let q: serde_json::Value =
            serde_json::from_str(q).map_err(|e| format!("quantisation metadata: {e}"))?;
        let mut taps = HashMap::new();
        for (name, t) in q["taps"]
            .as_object()
            .ok_or("quantisation metadata: no taps")?
        {
            let tap = match t["kind"].as_str() {
                Some("int8") => match (t["scale"].as_f64(), t["zero_point"].as_f64()) {
                    (Some(s), Some(z)) => Tap::Int8 {
                        scale: s as f32,
                        zero: z as f32,
                    },
                    _ => return Err(format!("tap {name}: no scale or zero point")),
                },
                Some("q3.12") => Tap::Fixed(2f64.powi(-12)),
                Some("q0.15") => Tap::Fixed(2f64.powi(-15)),
                Some("q16.16") => Tap::Fixed(2f64.powi(-16)),
                k => return Err(format!("tap {name}: unknown kind {k:?}")),
            };
            taps.insert(name.clone(), tap);
        }
        let file = SafeTensors::deserialize(int8).map_err(|e| e.to_string())?;
        Ok(Self { file, taps })
    }

    /// The int8 scale and zero point of tap `name`, if it is int8.
    pub fn int8_tap(&self, name: &str) -> Option<(f32, f32)> {
        match self.taps.get(name) {
            Some(Tap::Int8 { scale, zero }) => Some((*scale, *zero)),
            _ => None,
        }
    }

    /// Requant point `name`'s output scale and zero point: s = (LSB of its input) / M.
    pub fn point(&self, name: &str) -> R<(f32, f32)> {
        let lsb = if name == "stereo.flow" {
            2f64.powi(-16)
        } else if name.ends_with(".hidden") {
            2f64.powi(-15)
        } else if name.ends_with(".pool") {
            // The 3×3 sums of Q0.15 states, the mean's 1/9 folded into M.
            2f64.powi(-15) / 9.0
        } else {
            return Err(format!("{name}: no requant point of the int8 scheme"));
        };
        let [m, t] = self.ints(&format!("{name}.requant"), &[1, 2])?[..] else {
            return Err(format!("{name}.requant: not one (m, t)"));
        };
        let zero = self.ints(&format!("{name}.zero"), &[1])?[0];
        Ok(((lsb / multiplier(m, t)) as f32, zero as f32))
    }

    /// Conv `name`'s weights [cout, …] and float bias in the QDQ graph, whose conv computes
    /// the int8 conv's real output over `factor`, from input scale and zero point `input`.
    fn conv(
        &self,
        name: &str,
        dims: &[usize],
        (s_in, z_in): (f32, f32),
        factor: f32,
    ) -> R<(Vec<i8>, Vec<f32>, Vec<f32>)> {
        let cout = dims.first().copied().unwrap_or(0);
        let s_out = match self.taps.get(name) {
            Some(Tap::Int8 { scale, .. }) => f64::from(*scale),
            Some(Tap::Fixed(lsb)) => *lsb,
            None => return Err(format!("{name}: no tap in the int8 file's metadata")),
        };
        let w = self.tensor(&format!("{name}.weight"), dims, Dtype::I8)?;
        let w: Vec<i8> = w.iter().map(|&b| b as i8).collect();
        let bias = self.ints(&format!("{name}.bias"), &[cout])?;
        let requant = self.ints(&format!("{name}.requant"), &[cout, 2])?;
        let k = w.len() / cout.max(1);
        let (mut scales, mut b) = (Vec::with_capacity(cout), Vec::with_capacity(cout));
        for o in 0..cout {
            let m = multiplier(requant[2 * o], requant[2 * o + 1]);
            let s_w = m * s_out / f64::from(s_in) / f64::from(factor);
            let sum: i64 = w[o * k..(o + 1) * k].iter().map(|&v| i64::from(v)).sum();
            let real = (f64::from(bias[o]) + f64::from(z_in) * sum as f64) * f64::from(s_in) * s_w;
            scales.push(s_w as f32);
            b.push(real as f32);
        }
        Ok((w, scales, b))
    }

    fn tensor(&self, name: &str, dims: &[usize], dtype: Dtype) -> R<Vec<u8>> {
        let t = self
            .file
            .tensor(name)
            .map_err(|e| format!("int8 file: {name}: {e}"))?;
        if t.shape() != dims || t.dtype() != dtype {
            return Err(format!(
                "int8 file: {name}: {:?} {:?}, not {dtype:?} {dims:?}",
                t.dtype(),
                t.shape()
            ));
        }
        Ok(t.data().to_vec())
    }

    fn ints(&self, name: &str, dims: &[usize]) -> R<Vec<i32>> {
        let b = self.tensor(name, dims, Dtype::I32)?;
        Ok(b.chunks_exact(4)
            .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect())
    }
}

/// The real multiplier M = m / 2^t of a requant (m, t).
fn multiplier(m: i32, t: i32) -> f64 {
    f64::from(m) * 2f64.powi(-t)
}

/// `x` through QuantizeLinear and DequantizeLinear with `scale` and `zero`.
pub fn fake_quant(g: &mut Graph, x: &str, (scale, zero): (f32, f32)) -> String {
    let s = g.scalar(scale);
    let z = g.int8s(&[], &[zero as i8]);
    let q = g.node("QuantizeLinear", &[x, &s, &z], vec![]);
    g.node("DequantizeLinear", &[&q, &s, &z], vec![])
}

/// Conv `name`'s int8 weights through DequantizeLinear and its float bias, for a conv whose
/// input has scale and zero point `input` and whose output is multiplied by `factor` after.
pub fn conv(
    g: &mut Graph,
    q: &Quant,
    name: &str,
    dims: &[usize],
    input: (f32, f32),
    factor: f32,
) -> R<(String, String)> {
    let cout = dims.first().copied().unwrap_or(0);
    let (w, scales, b) = q.conv(name, dims, input, factor)?;
    let w = g.int8_weight(&format!("{name}.weight"), dims, &w);
    let s = g.floats(&[cout], &scales);
    let z = g.int8s(&[cout], &vec![0; cout]);
    let w = g.node(
        "DequantizeLinear",
        &[&w, &s, &z],
        vec![("axis", Attr::Int(0))],
    );
    let b = g.weight(
        &format!("{name}.bias"),
        &[cout],
        &b,
        super::graph::Elem::F32,
    );
    Ok((w, b))
}
