//! The integers of one int8 network, read by name (docs/int8-scheme.md, "Stored integers")
//! from a [`Source`]: a weight file ([`FileSource`]) or the random generator of
//! [`random_file`](super::random_file). Every value is checked against the scheme where it
//! is read, and errors name the tensor.

use super::RefError;
use super::ops::{self, AddParams, Map, Output};
use super::taps::{TapKind, Taps};
use burn::tensor::Tensor;
use safetensors::{Dtype, SafeTensors};
use std::collections::BTreeSet;

/// What a conv's output zero point should be; only the random generator reads it (a file
/// has its own, which the network's consistency checks compare).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Zp {
    /// After a ReLU (the generator picks −128).
    Relu,
    /// Any (the generator picks a small random one).
    Free,
    /// Symmetric: 0 (the matching features).
    Sym,
    /// Must be this value (an input of a concat whose zero point is already fixed).
    Fixed(i64),
}

/// A conv's output kind as the network defines it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutSpec {
    Int8 { relu: bool, zp: Zp },
    Q12,
    Q16,
}

/// One conv as the network reads it.
#[derive(Debug, Clone)]
pub struct ConvSpec<'a> {
    pub name: &'a str,
    pub cin: usize,
    pub cout: usize,
    pub k: usize,
    pub stride: usize,
    /// The zero point of the producer of its input (the padding fill it should read).
    pub z_in: i64,
    pub out: OutSpec,
}

/// A requant point as the network reads it: one (m, t) row per entry of `gains`, and the
/// output zero point hint.
#[derive(Debug, Clone)]
pub struct PointSpec<'a> {
    pub name: &'a str,
    /// The real multiplier of each row that the random generator uses (a plausible one for
    /// the point's input); only its length matters when reading a file.
    pub gains: Vec<f64>,
    pub zp: Zp,
}

#[derive(Debug, Clone)]
pub struct Conv {
    pub name: String,
    /// BN-folded int8 weights as F64 [O, I, k, k] (exact).
    pub weight: Tensor<4>,
    pub bias: Vec<i64>,
    pub m: Vec<i64>,
    pub t: Vec<u32>,
    /// Padding fill (z_in).
    pub fill: i64,
    pub stride: usize,
    pub out: Output,
}

impl Conv {
    /// The output zero point (0 for Q3.12 and Q16.16).
    pub fn zero_out(&self) -> i64 {
        match self.out {
            Output::Int8 { zero, .. } => zero,
            Output::Q12 | Output::Q16 => 0,
        }
    }

    pub fn kind(&self) -> TapKind {
        match self.out {
            Output::Int8 { .. } => TapKind::I8,
            Output::Q12 => TapKind::I16,
            Output::Q16 => TapKind::I32,
        }
    }

    /// The conv over the channel concatenation of `inputs`, tapped.
    pub fn run(&self, inputs: &[&Map], taps: &mut Taps) -> Map {
        let x = if inputs.len() == 1 {
            inputs[0].clone()
        } else {
            Map::cat(inputs)
        };
        let y = ops::conv(
            &x,
            &self.weight,
            &self.bias,
            (&self.m, &self.t),
            self.stride,
            self.fill,
            self.out,
        );
        taps.push(&self.name, &y, self.kind());
        y
    }
}

#[derive(Debug, Clone)]
pub struct Add {
    pub name: String,
    pub p: AddParams,
}

#[derive(Debug, Clone)]
pub struct Point {
    pub name: String,
    pub mt: Vec<(i64, u32)>,
    pub zero: i64,
}

impl Point {
    /// Row 0's point on a wide map.
    pub fn apply(&self, v: &Map) -> Map {
        let (m, t) = self.mt[0];
        ops::point(v, m, t, self.zero)
    }
}

/// Where the integers come from.
pub trait Source {
    fn conv(&mut self, spec: &ConvSpec) -> Result<Conv, RefError>;
    /// Add `name` (the tensor `name.add`) of x (zero point `zx`) and y (`zy`).
    fn add(&mut self, name: &str, zx: i64, zy: i64, zp: Zp) -> Result<Add, RefError>;
    fn point(&mut self, spec: &PointSpec) -> Result<Point, RefError>;
    /// `tables.sigmoid` or `tables.tanh` (I16 [513]).
    fn table(&mut self, name: &str) -> Result<Vec<i64>, RefError>;
    /// `stereo.upsample.exp` (I32 [256]).
    fn exp_table(&mut self) -> Result<Vec<i64>, RefError>;
    /// Records a consistency problem that does not stop the reference.
    fn warn(&mut self, message: String);
}

fn value(name: &str, problem: String) -> RefError {
    RefError::Value {
        name: name.to_string(),
        problem,
    }
}

fn check_mt(name: &str, m: i64, t: i64) -> Result<(i64, u32), RefError> {
    if !((1 << 30)..(1 << 31)).contains(&m) {
        return Err(value(
            name,
            format!("multiplier m = {m} outside [2^30, 2^31)"),
        ));
    }
    if !(1..=62).contains(&t) {
        return Err(value(name, format!("shift t = {t} outside [1, 62]")));
    }
    Ok((m, t as u32))
}

fn check_zp(name: &str, what: &str, z: i64) -> Result<i64, RefError> {
    if !(-128..=127).contains(&z) {
        return Err(value(name, format!("{what} {z} outside [−128, 127]")));
    }
    Ok(z)
}

/// Builds a conv from its stored integers, checking them against the scheme.
pub fn conv_from_parts(
    spec: &ConvSpec,
    weight: &[i64],
    bias: &[i64],
    requant: &[i64],
    zero: &[i64],
) -> Result<Conv, RefError> {
    let (name, o) = (spec.name, spec.cout);
    let kk = spec.cin * spec.k * spec.k;
    if let Some(w) = weight.iter().find(|w| !(-127..=127).contains(*w)) {
        return Err(value(
            &format!("{name}.weight"),
            format!("{w} outside [−127, 127]"),
        ));
    }
    let bound = (kk * 127 * 128) as i64;
    if let Some(b) = bias.iter().find(|b| bound + b.abs() >= 1 << 31) {
        return Err(value(
            &format!("{name}.bias"),
            format!("K·127·128 + |{b}| ≥ 2^31 (K = {kk}): the i32 accumulator can overflow"),
        ));
    }
    let rq = format!("{name}.requant");
    let (m, t) = requant
        .chunks_exact(2)
        .map(|p| check_mt(&rq, p[0], p[1]))
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .unzip();
    let zname = format!("{name}.zero");
    let fill = check_zp(&zname, "padding fill", zero[0])?;
    let z_out = zero[1];
    let out = match spec.out {
        OutSpec::Int8 { relu, .. } => Output::Int8 {
            zero: check_zp(&zname, "output zero point", z_out)?,
            relu,
        },
        OutSpec::Q12 | OutSpec::Q16 if z_out != 0 => {
            return Err(value(
                &zname,
                format!("output zero point {z_out}: a Q3.12 / Q16.16 output has 0"),
            ));
        }
        OutSpec::Q12 => Output::Q12,
        OutSpec::Q16 => Output::Q16,
    };
    let weight = ops::floats(
        weight.iter().map(|&w| w as f64).collect(),
        [o, spec.cin, spec.k, spec.k],
    );
    Ok(Conv {
        name: name.to_string(),
        weight,
        bias: bias.to_vec(),
        m,
        t,
        fill,
        stride: spec.stride,
        out,
    })
}

pub fn add_from_parts(name: &str, p: &[i64]) -> Result<Add, RefError> {
    let n = format!("{name}.add");
    let (mx, tx) = check_mt(&n, p[1], p[2])?;
    let (my, ty) = check_mt(&n, p[4], p[5])?;
    let (mo, to) = check_mt(&n, p[6], p[7])?;
    Ok(Add {
        name: name.to_string(),
        p: AddParams {
            zx: check_zp(&n, "z_x", p[0])?,
            mx,
            tx,
            zy: check_zp(&n, "z_y", p[3])?,
            my,
            ty,
            mo,
            to,
            zo: check_zp(&n, "z_o", p[8])?,
        },
    })
}

pub fn point_from_parts(name: &str, requant: &[i64], zero: i64) -> Result<Point, RefError> {
    let rq = format!("{name}.requant");
    let mt = requant
        .chunks_exact(2)
        .map(|p| check_mt(&rq, p[0], p[1]))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Point {
        name: name.to_string(),
        mt,
        zero: check_zp(&format!("{name}.zero"), "zero point", zero)?,
    })
}

pub fn check_table(name: &str, t: &[i64]) -> Result<(), RefError> {
    // I16 storage already bounds the entries.
    debug_assert!(t.iter().all(|v| i16::try_from(*v).is_ok()), "{name}");
    Ok(())
}

pub fn check_exp(name: &str, e: &[i64]) -> Result<(), RefError> {
    if e[0] != 1 << 16 {
        return Err(value(name, format!("E[0] = {}, the scheme has 2^16", e[0])));
    }
    if let Some((i, v)) = e
        .iter()
        .enumerate()
        .find(|(_, v)| !(0..=1 << 16).contains(*v))
    {
        return Err(value(name, format!("E[{i}] = {v} outside [0, 2^16]")));
    }
    Ok(())
}

/// The tensors of an int8 weight file.
pub struct FileSource<'a> {
    file: SafeTensors<'a>,
    used: BTreeSet<String>,
    pub warnings: Vec<String>,
}

impl<'a> FileSource<'a> {
    pub fn new(bytes: &'a [u8]) -> Result<Self, RefError> {
        let file = SafeTensors::deserialize(bytes).map_err(|e| RefError::Format(e.to_string()))?;
        Ok(Self {
            file,
            used: BTreeSet::new(),
            warnings: Vec::new(),
        })
    }

    /// Tensor `name` of `dtype` and `shape`, as i64, marked as read.
    pub fn read(
        &mut self,
        name: &str,
        dtype: Dtype,
        shape: &[usize],
    ) -> Result<Vec<i64>, RefError> {
        let t = self.file.tensor(name).map_err(|_| RefError::Missing {
            name: name.to_string(),
        })?;
        if t.dtype() != dtype {
            return Err(RefError::DType {
                name: name.to_string(),
                want: format!("{dtype:?}"),
                got: format!("{:?}", t.dtype()),
            });
        }
        if t.shape() != shape {
            return Err(RefError::Shape {
                name: name.to_string(),
                want: shape.to_vec(),
                got: t.shape().to_vec(),
            });
        }
        self.used.insert(name.to_string());
        let d = t.data();
        Ok(match dtype {
            Dtype::I8 => d.iter().map(|&b| i64::from(b as i8)).collect(),
            Dtype::I16 => d
                .chunks_exact(2)
                .map(|b| i64::from(i16::from_le_bytes([b[0], b[1]])))
                .collect(),
            Dtype::I32 => d
                .chunks_exact(4)
                .map(|b| i64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])))
                .collect(),
            other => unreachable!("the reference reads no {other:?} tensor"),
        })
    }

    /// The first tensor of the file that the network did not read, if any.
    pub fn unused(&self) -> Option<String> {
        let mut names = self.file.names();
        names.sort();
        names
            .into_iter()
            .find(|n| !self.used.contains(*n))
            .map(str::to_string)
    }
}

impl Source for FileSource<'_> {
    fn conv(&mut self, spec: &ConvSpec) -> Result<Conv, RefError> {
        let (n, o, i, k) = (spec.name, spec.cout, spec.cin, spec.k);
        let weight = self.read(&format!("{n}.weight"), Dtype::I8, &[o, i, k, k])?;
        let bias = self.read(&format!("{n}.bias"), Dtype::I32, &[o])?;
        let requant = self.read(&format!("{n}.requant"), Dtype::I32, &[o, 2])?;
        let zero = self.read(&format!("{n}.zero"), Dtype::I32, &[2])?;
        if zero[0] != spec.z_in {
            self.warn(format!(
                "{n}.zero: padding fill {} but its input's zero point is {}",
                zero[0], spec.z_in
            ));
        }
        conv_from_parts(spec, &weight, &bias, &requant, &zero)
    }

    fn add(&mut self, name: &str, zx: i64, zy: i64, _zp: Zp) -> Result<Add, RefError> {
        let p = self.read(&format!("{name}.add"), Dtype::I32, &[9])?;
        if (p[0], p[3]) != (zx, zy) {
            self.warn(format!(
                "{name}.add: (z_x, z_y) = ({}, {}) but its inputs' zero points are ({zx}, {zy})",
                p[0], p[3]
            ));
        }
        add_from_parts(name, &p)
    }

    fn point(&mut self, spec: &PointSpec) -> Result<Point, RefError> {
        let n = spec.name;
        let requant = self.read(&format!("{n}.requant"), Dtype::I32, &[spec.gains.len(), 2])?;
        let zero = self.read(&format!("{n}.zero"), Dtype::I32, &[1])?;
        point_from_parts(n, &requant, zero[0])
    }

    fn table(&mut self, name: &str) -> Result<Vec<i64>, RefError> {
        let t = self.read(name, Dtype::I16, &[super::prim::TABLE_LEN])?;
        check_table(name, &t)?;
        Ok(t)
    }

    fn exp_table(&mut self) -> Result<Vec<i64>, RefError> {
        let name = "stereo.upsample.exp";
        let e = self.read(name, Dtype::I32, &[256])?;
        check_exp(name, &e)?;
        Ok(e)
    }

    fn warn(&mut self, message: String) {
        self.warnings.push(message);
    }
}
