//! ONNX export: a float weight file's network as an ONNX graph (opset 17) for ONNX Runtime and
//! TensorRT, written from the core's own tracing walk ([`Model::trace`]), so the graph is the
//! one the core runs, operation for operation, with the file's iteration count unrolled
//! (docs/onnx.md).
//!
//! - Inputs `left` and `right`: the RGB images as the core takes them, uint8 [H, W, 3]. The
//!   graph normalises (the file's v·scale + offset) and edge-pads to the core's multiple of 32.
//! - Outputs: `disparity` f32 [H, W] (positive, pixels) where the network has stereo, `logits`
//!   f32 [classes, H, W] and `labels` uint8 [H, W] (the first maximum) where it has semantics.
//! - f16 stores the weights as float16 initializers, each cast to float once: the graph computes
//!   in f32, as the core computes an f16 file.
//! - Operators: Conv, BatchNormalization, InstanceNormalization, Relu/Sigmoid/Tanh, the four
//!   arithmetic ones, Resize (linear, align_corners), MaxPool/AveragePool, MatMul,
//!   GatherElements (the correlation lookup, [`corr`]), Softmax and ReduceSum (convex upsampling,
//!   [`upsample`], with DepthToSpace), Pad, Slice, Concat, Reshape, Squeeze, Unsqueeze,
//!   Transpose, ArgMax, Cast, and Shape, Range and Expand for the sizes: all in TensorRT's ONNX
//!   parser.
//! - [`Size::Dynamic`] graphs take any input size: traced at a probe size whose maps' sides
//!   name their scale, every size in the graph is computed from the inputs' shape (⌈side/2^k⌉
//!   of the padded input), so the same nodes serve any size.
//! - [`Storage::Int8`]: the int8 network as a QDQ graph ([`qdq`] says what stays float).

mod corr;
mod graph;
mod qdq;
pub mod runtime;
mod upsample;

use self::graph::{Attr, Dim, Elem, Graph};
use crate::export::Precision;
use onnx_ir::{Message, ModelProto};
use s3m_core::arith::{Binary, GraphOp, MAX_STAMP, Unary, Value};
use s3m_core::config::{Norm, PAD_MULTIPLE};
use s3m_core::net::{Observer, Stage, TapData};
use s3m_core::{Model, TensorTable};
use safetensors::{Dtype, SafeTensors};
use std::collections::{BTreeMap, HashMap};

/// The opset the graphs are written for.
pub const OPSET: i64 = 17;
/// The IR version of opset 17 (ONNX 1.12).
const IR_VERSION: i64 = 8;

#[derive(Debug, thiserror::Error)]
pub enum OnnxError {
    #[error("not a weight file the core accepts: {0}")]
    File(String),
    #[error("tracing the network: {0}")]
    Trace(String),
}

/// What [`export`] wrote.
pub struct Exported {
    pub bytes: Vec<u8>,
    pub nodes: usize,
    pub initializers: usize,
}

/// The input sizes a graph takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Size {
    /// `height` × `width` only: every size in the graph is known when it is built.
    Fixed { height: usize, width: usize },
    /// Any size (the inputs' `height` and `width` are named dimensions): the graph computes its
    /// padding, resize targets and crops from the inputs' shape.
    Dynamic,
}

/// The size a dynamic graph is traced at: its padded sides 288 × 416 halve into distinct sides
/// down to 1/64, so each map's size names its scale (a map of the 1/2^k grid), and it pads on
/// every side.
const PROBE: (usize, usize) = (283, 413);

/// How a graph holds its weights and what it computes in.
#[derive(Debug, Clone, Copy)]
pub enum Storage<'q> {
    /// f32 or f16 weights (f16 cast to f32 once): the float network.
    Float(Precision),
    /// The int8 network as a QDQ graph ([`qdq`]), with the scales of this int8 file (the
    /// float file's, calibrated), its activations' zero points as `Activations` says.
    Int8(&'q [u8], Activations),
}

/// The zero points of a QDQ graph's activations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activations {
    /// The calibration's, as the core's int8 network has them (−128 after a ReLU): ONNX
    /// Runtime runs it.
    Calibrated,
    /// Zero: TensorRT takes no other. Each int8 map's range as the core has it, symmetric
    /// about 0 (scale max(|lo|, |hi|)/127), so a one-sided map loses a bit of resolution.
    Symmetric,
}

/// The network of the f32 or f16 weight file `weights` as an ONNX model for inputs of `size`,
/// stored as `storage` says.
pub fn export<'a>(
    weights: &'a [u8],
    size: Size,
    storage: Storage<'a>,
) -> Result<Exported, OnnxError> {
    let mut table = TensorTable::new();
    let model = Model::new(weights, &mut table).map_err(|e| OnnxError::File(e.to_string()))?;
    if model.file().precision() == s3m_core::file::Precision::Int8 {
        return Err(OnnxError::File(
            "an int8 file: the export reads the f32 or f16 file (and, for int8, its int8 file)"
                .into(),
        ));
    }
    let quant = match storage {
        Storage::Float(_) => None,
        Storage::Int8(int8, _) => {
            let mut qtable = TensorTable::new();
            let q = Model::new(int8, &mut qtable)
                .map_err(|e| OnnxError::File(format!("the int8 file: {e}")))?;
            if q.config() != model.config() {
                return Err(OnnxError::File("the int8 file is another network".into()));
            }
            Some(
                qdq::Quant::read(int8)
                    .map_err(|e| OnnxError::File(format!("the int8 file: {e}")))?,
            )
        }
    };
    let precision = match storage {
        Storage::Float(p) => p,
        Storage::Int8(..) => Precision::F32,
    };
    let file = SafeTensors::deserialize(weights).map_err(|e| OnnxError::File(e.to_string()))?;
    let (height, width) = match size {
        Size::Fixed { height, width } => (height, width),
        Size::Dynamic => PROBE,
    };
    let mut tracer = Tracer::new(file, precision, size == Size::Dynamic);
    tracer.quant = quant;
    tracer.symmetric = matches!(storage, Storage::Int8(_, Activations::Symmetric));
    let len = model
        .trace_len(height, width)
        .map_err(|e| OnnxError::Trace(e.to_string()))?;
    let mut scratch = vec![0.0f32; len];
    model
        .trace((height, width), &mut scratch, &mut tracer)
        .map_err(|e| OnnxError::Trace(e.to_string()))?;
    if let Some(e) = tracer.error {
        return Err(OnnxError::Trace(e));
    }
    let mut g = tracer.g;
    g.proto.name = "s3m".into();
    g.proto.input = tracer.inputs;
    g.proto.output = tracer.outputs;
    let (nodes, initializers) = (g.proto.node.len(), g.proto.initializer.len());
    let mut m = ModelProto::new();
    m.ir_version = IR_VERSION;
    m.producer_name = "s3m".into();
    m.producer_version = env!("CARGO_PKG_VERSION").into();
    m.opset_import.push(Default::default());
    if let Some(op) = m.opset_import.last_mut() {
        op.version = OPSET;
    }
    m.graph = Some(g.proto).into();
    let bytes = m
        .write_to_bytes()
        .map_err(|e| OnnxError::Trace(e.to_string()))?;
    Ok(Exported {
        bytes,
        nodes,
        initializers,
    })
}

/// The observer of the tracing walk that writes each operation as ONNX nodes.
struct Tracer<'w> {
    g: Graph,
    file: SafeTensors<'w>,
    /// How weights are stored.
    elem: Elem,
    /// Stamp bases: the value's name and its channels.
    values: BTreeMap<u32, (String, usize)>,
    next: u32,
    /// Operations already written (the walk's repeats, e.g. the classifier's bands).
    memo: HashMap<String, u32>,
    /// Weights already written, by tensor name: the f32 value's name.
    weights: HashMap<String, String>,
    /// Pyramid stamps: each level's name and width, and the feature grid h × w.
    pyramids: HashMap<u32, corr::Pyramid>,
    inputs: Vec<onnx_ir::ValueInfoProto>,
    outputs: Vec<onnx_ir::ValueInfoProto>,
    /// Whether the inputs' sides are named dimensions.
    dynamic: bool,
    /// The padding, once the first input is written.
    frame: Option<Frame>,
    /// A QDQ graph's quantisation (from the int8 file).
    quant: Option<qdq::Quant<'w>>,
    /// A QDQ graph's int8 values: their int8 scale and zero point by value name.
    scales: HashMap<String, (f32, f32)>,
    /// Whether a QDQ graph's activations are symmetric (zero point 0, what TensorRT takes).
    symmetric: bool,
    error: Option<String>,
}

/// The input's padding as int64 [2] values of the graph (rows, columns), computed from the
/// left input's shape, and the sides it was traced at.
struct Frame {
    probe: s3m_core::net::input::Padding,
    /// The padded sides.
    padded: String,
    /// The crop's start (top, left) and end.
    start: String,
    end: String,
    /// The sides of the 1/2^k grid, by axis and k.
    sides: HashMap<(usize, u32), String>,
}

type R<T> = Result<T, String>;

impl<'w> Tracer<'w> {
    fn new(file: SafeTensors<'w>, precision: Precision, dynamic: bool) -> Self {
        Self {
            g: Graph::default(),
            file,
            elem: match precision {
                Precision::F32 => Elem::F32,
                Precision::F16 => Elem::F16,
            },
            values: BTreeMap::new(),
            next: 1,
            memo: HashMap::new(),
            weights: HashMap::new(),
            pyramids: HashMap::new(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            dynamic,
            frame: None,
            quant: None,
            scales: HashMap::new(),
            symmetric: false,
            error: None,
        }
    }

    /// The sides h × w of a map as an int64 [2] value: each that of the 1/2^k grid of the
    /// padded input (⌈side / 2^k⌉, what stride-2 layers give) where the traced sizes say which
    /// k, else (one input size only) the constants.
    fn grid(&mut self, h: usize, w: usize) -> R<String> {
        let (rows, columns) = (self.side(0, h)?, self.side(1, w)?);
        Ok(self
            .g
            .node("Concat", &[&rows, &columns], vec![("axis", Attr::Int(0))]))
    }

    /// Side `n` of axis `axis` (0 rows, 1 columns) as an int64 [1] value.
    fn side(&mut self, axis: usize, n: usize) -> R<String> {
        let frame = self.frame.as_mut().ok_or("a map before the input")?;
        let padded = frame.probe.padded[axis];
        let Some(k) = (0..12u32).find(|&k| padded.div_ceil(1 << k) == n) else {
            return match self.dynamic {
                false => Ok(self.g.ints(&[n as i64])),
                true => Err(format!(
                    "a side of {n} is on no 1/2^k grid of the padded {padded}"
                )),
            };
        };
        if let Some(v) = frame.sides.get(&(axis, k)) {
            return Ok(v.clone());
        }
        let a = axis as i64;
        let side = self.g.slice(&frame.padded, &[a], &[a + 1], &[0]);
        let (round, d) = (self.g.ints(&[(1 << k) - 1]), self.g.ints(&[1 << k]));
        let up = self.g.binary("Add", &side, &round);
        let v = self.g.binary("Div", &up, &d);
        frame.sides.insert((axis, k), v.clone());
        Ok(v)
    }

    /// The name of the tensor `v` stands for (a channel slice of a value, or zeros).
    fn input(&mut self, v: Value) -> R<String> {
        if v.stamp == 0 {
            let hw = self.grid(v.h, v.w)?;
            let shape = self.g.shape_of(&[1, v.c as i64], &hw);
            return Ok(self.g.zeros(&shape));
        }
        let (&base, (name, c)) = self
            .values
            .range(..=v.stamp)
            .next_back()
            .ok_or_else(|| format!("stamp {} names no value", v.stamp))?;
        let first = (v.stamp - base) as usize;
        if first + v.c > *c {
            return Err(format!("channels {first}+{} of {name}, which has {c}", v.c));
        }
        if first == 0 && v.c == *c {
            return Ok(name.clone());
        }
        let (name, end) = (name.clone(), (first + v.c) as i64);
        let slice = self.g.slice(&name, &[first as i64], &[end], &[1]);
        if let Some(&q) = self.scales.get(&name) {
            self.scales.insert(slice.clone(), q);
        }
        Ok(slice)
    }

    /// Weight `name` of exactly `dims` as an f32 value (f16 ones through a Cast).
    fn weight(&mut self, name: &str, dims: &[usize]) -> R<String> {
        if let Some(v) = self.weights.get(name) {
            return Ok(v.clone());
        }
        let values = self.read(name, dims)?;
        let stored = self.g.weight(name, dims, &values, self.elem);
        let v = match self.elem {
            Elem::F16 => {
                let to = Attr::Int(Elem::F32 as i64);
                self.g.node("Cast", &[&stored], vec![("to", to)])
            }
            _ => stored,
        };
        self.weights.insert(name.into(), v.clone());
        Ok(v)
    }

    /// The values of weight `name`, of exactly `dims`.
    fn read(&self, name: &str, dims: &[usize]) -> R<Vec<f32>> {
        let t = self
            .file
            .tensor(name)
            .map_err(|e| format!("weight {name}: {e}"))?;
        if t.shape() != dims {
            return Err(format!(
                "weight {name}: shape {:?}, not {dims:?}",
                t.shape()
            ));
        }
        let values: Vec<f32> = match t.dtype() {
            Dtype::F32 => t
                .data()
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
            Dtype::F16 => t
                .data()
                .chunks_exact(2)
                .map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32())
                .collect(),
            d => return Err(format!("weight {name}: dtype {d:?}, not F32 or F16")),
        };
        Ok(values)
    }

    /// Writes `op`: the value it produces and its channels.
    fn lower(&mut self, op: &GraphOp, shape: [usize; 3]) -> R<Lowered> {
        let c = shape[0];
        let out = match *op {
            GraphOp::Input { pad, scale, offset } => self.image(pad, scale, offset)?,
            GraphOp::Conv { .. } => self.conv(op)?,
            GraphOp::Binary { op, x, y } => {
                let (x, y) = (self.input(x)?, self.input(y)?);
                self.g.binary(binary(op), &x, &y)
            }
            GraphOp::Constant { op, x, k } => {
                let (x, k) = (self.input(x)?, self.g.scalar(k));
                self.g.binary(binary(op), &x, &k)
            }
            GraphOp::Unary { op, x } => {
                let x = self.input(x)?;
                let op = match op {
                    Unary::Relu => "Relu",
                    Unary::Sigmoid => "Sigmoid",
                    Unary::Tanh => "Tanh",
                };
                self.g.node(op, &[&x], vec![])
            }
            GraphOp::Resize { x: v, h, w } => {
                let x = self.input(v)?;
                match self.scales.get(&x).copied() {
                    // The int8 network resizes int8 maps along x, rounds, then along y, and
                    // rounds again, at their scale.
                    Some(q) => {
                        let along_x = self.resize(&x, v.c, (v.h, w))?;
                        let along_x = self.quantise(&along_x, q);
                        let y = self.resize(&along_x, v.c, (h, w))?;
                        self.quantise(&y, q)
                    }
                    None => self.resize(&x, v.c, (h, w))?,
                }
            }
            GraphOp::MaxPool { x: v } => {
                let x = self.input(v)?;
                let y = self.pool("MaxPool", v)?;
                // The max of int8 values is one of them: the same scale.
                if let Some(q) = self.scales.get(&x).copied() {
                    self.scales.insert(y.clone(), q);
                }
                y
            }
            GraphOp::AvgPool { x } => self.pool("AveragePool", x)?,
            GraphOp::Pyramid {
                fmap1,
                fmap2,
                levels,
            } => {
                let (f1, f2) = (self.input(fmap1)?, self.input(fmap2)?);
                let p = corr::pyramid(&mut self.g, (&f1, &f2), (fmap1.c, fmap1.w), levels);
                let name = p.levels.first().map(|l| l.0.clone()).unwrap_or_default();
                // Kept under the stamp `traced` gives this value next (the lookups name it).
                self.pyramids.insert(self.next, p);
                return Ok(Lowered::New(name, 1));
            }
            GraphOp::Lookup {
                pyramid,
                flow,
                radius,
                levels,
            } => {
                let (f, hw) = (self.input(flow)?, self.grid(flow.h, flow.w)?);
                let p = self
                    .pyramids
                    .get(&pyramid)
                    .ok_or_else(|| format!("stamp {pyramid} names no pyramid"))?;
                corr::lookup(&mut self.g, p, (&f, &hw), (radius, levels))
            }
            GraphOp::Convex { flow, mask, factor } => {
                let (f, m) = (self.input(flow)?, self.input(mask)?);
                upsample::convex(&mut self.g, (&f, &m), factor)
            }
            GraphOp::Outputs {
                disparity,
                logits,
                pad,
            } => {
                self.write_outputs(disparity, logits, pad)?;
                return Ok(Lowered::Nothing);
            }
            GraphOp::Point { name, x } => {
                let Some(q) = &self.quant else {
                    return Ok(Lowered::Alias(x.stamp));
                };
                let scale = q.point(name)?;
                let x = self.input(x)?;
                self.quantise(&x, scale)
            }
        };
        Ok(Lowered::New(out, c))
    }

    /// Input image `left` or `right`, normalised and edge-padded (the padding computed from
    /// the left one's shape, as the core's `Padding`).
    fn image(&mut self, pad: s3m_core::net::input::Padding, scale: f32, offset: f32) -> R<String> {
        let name = match self.inputs.len() {
            0 => "left",
            1 => "right",
            n => return Err(format!("input {n}: the network takes two images")),
        };
        let [h, w] = self.sides(pad);
        self.inputs
            .push(Graph::value_info(name, Elem::U8, &[h, w, Dim::Fixed(3)]));
        if self.frame.is_none() {
            self.frame = Some(self.frame(name, pad));
        }
        let g = &mut self.g;
        let x = g.node("Cast", &[name], vec![("to", Attr::Int(Elem::F32 as i64))]);
        let x = g.transpose(&x, &[2, 0, 1]);
        let x = g.unsqueeze(&x, &[0]);
        let (s, o) = (g.scalar(scale), g.scalar(offset));
        let x = g.binary("Mul", &x, &s);
        let x = g.binary("Add", &x, &o);
        let Some(frame) = &self.frame else {
            return Err("no padding".into());
        };
        let (zeros, after) = (g.ints(&[0, 0]), g.binary("Sub", &frame.padded, &frame.end));
        let pads = [zeros.as_str(), &frame.start, &zeros, &after];
        let pads = g.node("Concat", &pads, vec![("axis", Attr::Int(0))]);
        let x = g.node("Pad", &[&x, &pads], vec![("mode", Attr::Str("edge"))]);
        // As int8 (q = v − 128): real (q − z)·scale, z = −128 − offset/scale (−0.5 for s3m's).
        self.scales
            .insert(x.clone(), (scale, -128.0 - offset / scale));
        Ok(x)
    }

    /// The inputs' and outputs' sides [height, width].
    fn sides(&self, pad: s3m_core::net::input::Padding) -> [Dim; 2] {
        match self.dynamic {
            true => [Dim::Named("height"), Dim::Named("width")],
            false => [Dim::Fixed(pad.height), Dim::Fixed(pad.width)],
        }
    }

    /// The padding of input `name` [H, W, 3]: sides rounded up to the multiple, the margin
    /// split with its smaller half first.
    fn frame(&mut self, name: &str, probe: s3m_core::net::input::Padding) -> Frame {
        let g = &mut self.g;
        let shape = g.node("Shape", &[name], vec![]);
        let hw = g.slice(&shape, &[0], &[2], &[0]);
        let m = PAD_MULTIPLE as i64;
        let (round, multiple, two) = (g.ints(&[m - 1; 2]), g.ints(&[m; 2]), g.ints(&[2; 2]));
        let up = g.binary("Add", &hw, &round);
        let blocks = g.binary("Div", &up, &multiple);
        let padded = g.binary("Mul", &blocks, &multiple);
        let margin = g.binary("Sub", &padded, &hw);
        let start = g.binary("Div", &margin, &two);
        let end = g.binary("Add", &start, &hw);
        Frame {
            probe,
            padded,
            start,
            end,
            sides: HashMap::new(),
        }
    }

    fn conv(&mut self, op: &GraphOp) -> R<String> {
        let GraphOp::Conv {
            name,
            inputs,
            cout,
            k,
            stride,
            bias,
            norm,
            epsilon,
            relu,
            factor,
        } = *op
        else {
            return Err("not a conv".into());
        };
        let mut xs = Vec::new();
        for &v in inputs {
            xs.push(self.input(v)?);
        }
        let cin = inputs.iter().map(|v| v.c).sum();
        let x = match xs.as_slice() {
            [x] => x.clone(),
            xs => {
                let xs: Vec<&str> = xs.iter().map(String::as_str).collect();
                self.g.node("Concat", &xs, vec![("axis", Attr::Int(1))])
            }
        };
        let (wn, bn) = (format!("{name}.weight"), format!("{name}.bias"));
        let folded = match (&self.quant, self.weights.get(&wn), self.weights.get(&bn)) {
            (Some(_), Some(w), Some(b)) => Some((w.clone(), b.clone())),
            (Some(q), _, _) => {
                let input = xs.first().and_then(|x| self.scales.get(x)).copied();
                let input = input.ok_or_else(|| format!("{name}: its input is not int8"))?;
                let dims = [cout, cin, k, k];
                let (w, b) = qdq::conv(&mut self.g, q, name, &dims, input, factor)?;
                self.weights.insert(wn, w.clone());
                self.weights.insert(bn, b.clone());
                Some((w, b))
            }
            (None, _, _) => None,
        };
        let mut ins = vec![x];
        match &folded {
            Some((w, b)) => ins.extend([w.clone(), b.clone()]),
            None => {
                ins.push(self.weight(&format!("{name}.weight"), &[cout, cin, k, k])?);
                if bias {
                    ins.push(self.weight(&format!("{name}.bias"), &[cout])?);
                }
            }
        }
        let p = (k / 2) as i64;
        let attrs = vec![
            ("kernel_shape", Attr::Ints(vec![k as i64; 2])),
            ("pads", Attr::Ints(vec![p; 4])),
            ("strides", Attr::Ints(vec![stride as i64; 2])),
        ];
        let ins: Vec<&str> = ins.iter().map(String::as_str).collect();
        let mut y = self.g.node("Conv", &ins, attrs);
        let eps = vec![("epsilon", Attr::Float(epsilon))];
        let norm = if folded.is_some() { None } else { norm };
        match norm {
            Some((n, Norm::Batch)) => {
                let mut ins = vec![y];
                for t in ["gamma", "beta", "running_mean", "running_var"] {
                    ins.push(self.weight(&format!("{n}.batch.{t}"), &[cout])?);
                }
                let ins: Vec<&str> = ins.iter().map(String::as_str).collect();
                y = self.g.node("BatchNormalization", &ins, eps);
            }
            Some((_, Norm::Instance)) => {
                let (one, zero) = (
                    self.g.floats(&[cout], &vec![1.0; cout]),
                    self.g.floats(&[cout], &vec![0.0; cout]),
                );
                y = self
                    .g
                    .node("InstanceNormalization", &[&y, &one, &zero], eps);
            }
            Some((_, Norm::None)) | None => {}
        }
        if relu {
            y = self.g.node("Relu", &[&y], vec![]);
        }
        if factor != 1.0 {
            let f = self.g.scalar(factor);
            y = self.g.binary("Mul", &y, &f);
        }
        Ok(y)
    }

    /// `x` through Q/DQ as the int8 map of scale and zero point `q` (or, symmetric, of the
    /// same range with zero point 0), its int8 parameters kept for the convs it feeds.
    fn quantise(&mut self, x: &str, q: (f32, f32)) -> String {
        let (s, z) = q;
        let graph = match self.symmetric {
            false => q,
            true => {
                let (lo, hi) = ((-128.0 - z) * s, (127.0 - z) * s);
                (lo.abs().max(hi.abs()) / 127.0, 0.0)
            }
        };
        let dq = qdq::fake_quant(&mut self.g, x, graph);
        self.scales.insert(dq.clone(), q);
        dq
    }

    /// `x` ([1, c, …]) resized to h × w, bilinear with aligned corners.
    fn resize(&mut self, x: &str, c: usize, (h, w): (usize, usize)) -> R<String> {
        let hw = self.grid(h, w)?;
        let sizes = self.g.shape_of(&[1, c as i64], &hw);
        let attrs = vec![
            ("mode", Attr::Str("linear")),
            ("coordinate_transformation_mode", Attr::Str("align_corners")),
        ];
        Ok(self.g.node("Resize", &[x, "", "", &sizes], attrs))
    }

    fn pool(&mut self, op: &str, x: Value) -> R<String> {
        let x = self.input(x)?;
        let mut attrs = vec![
            ("kernel_shape", Attr::Ints(vec![3, 3])),
            ("pads", Attr::Ints(vec![1; 4])),
            ("strides", Attr::Ints(vec![2, 2])),
        ];
        if op == "AveragePool" {
            attrs.push(("count_include_pad", Attr::Int(1)));
        }
        Ok(self.g.node(op, &[&x], attrs))
    }

    /// The graph's outputs: the padded maps cropped to the input.
    fn write_outputs(
        &mut self,
        disparity: Option<Value>,
        logits: Option<Value>,
        pad: s3m_core::net::input::Padding,
    ) -> R<()> {
        let (start, end) = match &self.frame {
            Some(f) => (f.start.clone(), f.end.clone()),
            None => return Err("outputs before the input".into()),
        };
        if let Some(d) = disparity {
            let d = self.input(d)?;
            let d = self.g.slice_by(&d, (&start, &end), &[2, 3]);
            let axes = self.g.ints(&[0, 1]);
            self.g.node_to("Squeeze", &[&d, &axes], "disparity", vec![]);
            let hw = self.sides(pad);
            self.outputs
                .push(Graph::value_info("disparity", Elem::F32, &hw));
        }
        if let Some(l) = logits {
            let classes = l.c;
            let l = self.input(l)?;
            let l = self.g.slice_by(&l, (&start, &end), &[2, 3]);
            let axes = self.g.ints(&[0]);
            self.g.node_to("Squeeze", &[&l, &axes], "logits", vec![]);
            let attrs = vec![("axis", Attr::Int(0)), ("keepdims", Attr::Int(0))];
            let best = self.g.node("ArgMax", &["logits"], attrs);
            let to = vec![("to", Attr::Int(Elem::U8 as i64))];
            self.g.node_to("Cast", &[&best], "labels", to);
            let [h, w] = self.sides(pad);
            let dims = [Dim::Fixed(classes), h, w];
            self.outputs
                .push(Graph::value_info("logits", Elem::F32, &dims));
            let hw = self.sides(pad);
            self.outputs
                .push(Graph::value_info("labels", Elem::U8, &hw));
        }
        Ok(())
    }
}

/// What an operation came to in the graph.
enum Lowered {
    /// A new value of that many channels.
    New(String, usize),
    /// The value of this stamp (the float network's requant points).
    Alias(u32),
    /// No value (the outputs).
    Nothing,
}

fn binary(op: Binary) -> &'static str {
    match op {
        Binary::Add => "Add",
        Binary::Sub => "Sub",
        Binary::Mul => "Mul",
        Binary::Div => "Div",
    }
}

impl Observer for Tracer<'_> {
    fn stage(&mut self, _: Stage) {}

    /// A QDQ graph quantises the layers the int8 network holds as int8.
    fn wants_taps(&self) -> bool {
        self.quant.is_some()
    }

    fn tap(&mut self, name: &str, _: [usize; 3], data: TapData<'_>) {
        let Some(q) = self.quant.as_ref().and_then(|q| q.int8_tap(name)) else {
            return;
        };
        let stamp = match data {
            TapData::F32(v) => v.first().map_or(0, |&v| v as u32),
            _ => 0,
        };
        match self.values.get(&stamp).cloned() {
            Some((v, c)) => {
                let dq = self.quantise(&v, q);
                self.values.insert(stamp, (dq, c));
            }
            None if self.error.is_none() => {
                self.error = Some(format!("tap {name}: stamp {stamp} is no layer output"));
            }
            None => {}
        }
    }

    fn traced(&mut self, op: &GraphOp<'_>, shape: [usize; 3]) -> u32 {
        if self.error.is_some() {
            return 1;
        }
        // Inputs repeat with equal fields (left, right); everything else is pure.
        let key = match op {
            GraphOp::Input { .. } => None,
            op => Some(format!("{op:?}")),
        };
        if let Some(&base) = key.as_ref().and_then(|k| self.memo.get(k)) {
            return base;
        }
        match self.lower(op, shape) {
            Ok(Lowered::Alias(stamp)) => stamp,
            Ok(Lowered::New(name, c)) => {
                let base = self.next;
                match base.checked_add(c.max(1) as u32) {
                    Some(next) if next <= MAX_STAMP => self.next = next,
                    _ => {
                        self.error = Some("the walk ran out of stamps".into());
                        return 1;
                    }
                }
                self.values.insert(base, (name, c));
                if let Some(k) = key {
                    self.memo.insert(k, base);
                }
                base
            }
            Ok(Lowered::Nothing) => 0,
            Err(e) => {
                self.error = Some(e);
                1
            }
        }
    }
}
