//! The reference's operators in Burn tensor ops: convolutions, pooling windows, resizes and
//! the correlation volume in F64 on integer-valued tensors (exact: every partial sum stays far
//! below 2^53), every rounding step (requant, rshr, saturation) on I64 Int tensors.
//!
//! No tensor here uses the device's default dtypes: every tensor is created with an explicit
//! F64 or I64 dtype and every float↔int change is an explicit cast, so the process-wide
//! settings of the flex device (f32 for training and evaluation elsewhere in the same
//! process, tests included) are neither needed nor touched.

use super::prim;
use burn::tensor::module::{conv2d, max_pool2d};
use burn::tensor::ops::{ConvOptions, MaxPoolOptions, PadMode};
use burn::tensor::{DType, Device, FloatDType, Int, IntDType, Tensor, TensorData};

/// One map [c, h, w] of integers (i8, i16 or i32 values, held as i64), row-major.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Map {
    pub c: usize,
    pub h: usize,
    pub w: usize,
    pub v: Vec<i64>,
}

impl Map {
    pub fn new(c: usize, h: usize, w: usize, v: Vec<i64>) -> Self {
        assert_eq!(v.len(), c * h * w, "map [{c}, {h}, {w}]");
        Self { c, h, w, v }
    }

    pub fn filled(c: usize, h: usize, w: usize, value: i64) -> Self {
        Self::new(c, h, w, vec![value; c * h * w])
    }

    pub fn shape(&self) -> [usize; 3] {
        [self.c, self.h, self.w]
    }

    pub fn plane(&self) -> usize {
        self.h * self.w
    }

    pub fn at(&self, c: usize, y: usize, x: usize) -> i64 {
        self.v[(c * self.h + y) * self.w + x]
    }

    /// Channels `start..start + n`.
    pub fn channels(&self, start: usize, n: usize) -> Map {
        let p = self.plane();
        Map::new(
            n,
            self.h,
            self.w,
            self.v[start * p..(start + n) * p].to_vec(),
        )
    }

    /// The channel concatenation of `parts` (all of one size).
    pub fn cat(parts: &[&Map]) -> Map {
        let (h, w) = (parts[0].h, parts[0].w);
        let mut v = Vec::with_capacity(parts.iter().map(|m| m.v.len()).sum());
        for m in parts {
            assert_eq!((m.h, m.w), (h, w), "concat of maps of different sizes");
            v.extend_from_slice(&m.v);
        }
        Map::new(v.len() / (h * w), h, w, v)
    }

    pub fn tensor(&self) -> Tensor<3, Int> {
        ints(self.v.clone(), [self.c, self.h, self.w])
    }

    pub fn from_tensor(t: Tensor<3, Int>) -> Map {
        let [c, h, w] = t.dims();
        Map::new(c, h, w, host(t))
    }

    /// [1, c, h, w] in F64.
    fn float4(&self) -> Tensor<4> {
        floats(
            self.v.iter().map(|&v| v as f64).collect(),
            [1, self.c, self.h, self.w],
        )
    }
}

pub fn device() -> Device {
    crate::cpu_device()
}

/// An I64 Int tensor of `v`.
pub fn ints<const D: usize>(v: Vec<i64>, shape: [usize; D]) -> Tensor<D, Int> {
    Tensor::from_data(TensorData::new(v, shape), (&device(), DType::I64))
}

/// An F64 tensor of `v`.
pub fn floats<const D: usize>(v: Vec<f64>, shape: [usize; D]) -> Tensor<D> {
    Tensor::from_data(TensorData::new(v, shape), (&device(), DType::F64))
}

/// The values of an I64 tensor (panics if an op changed its dtype: that would be a bug).
pub fn host<const D: usize>(t: Tensor<D, Int>) -> Vec<i64> {
    t.into_data()
        .try_into_vec::<i64>()
        .expect("the reference keeps every Int tensor I64")
}

/// The exact integers of an integer-valued F64 tensor, as I64.
fn exact_ints<const D: usize>(t: Tensor<D>) -> Tensor<D, Int> {
    assert_eq!(t.dtype(), DType::F64, "the reference computes in F64");
    t.cast(IntDType::I64)
}

/// `rshr(x, t)` on a tensor, one shift for all.
pub fn rshr<const D: usize>(x: Tensor<D, Int>, t: u32) -> Tensor<D, Int> {
    assert!((1..=62).contains(&t), "rshr shift {t}");
    x.add_scalar(1i64 << (t - 1))
        .bitwise_right_shift_scalar(i64::from(t))
}

/// `requant(x, m, t)` on a tensor, one (m, t) for all.
pub fn requant<const D: usize>(x: Tensor<D, Int>, m: i64, t: u32) -> Tensor<D, Int> {
    rshr(x.mul_scalar(m), t)
}

/// `requant(acc[c], m[c], t[c])` per channel of a [c, h, w] tensor.
pub fn requant_channels(acc: Tensor<3, Int>, m: &[i64], t: &[u32]) -> Tensor<3, Int> {
    let [c, h, w] = acc.dims();
    assert!(m.len() == c && t.len() == c, "one (m, t) per channel");
    let per = |v: Vec<i64>| ints(v, [c, 1, 1]).expand([c, h, w]);
    let round = per(t.iter().map(|&t| 1i64 << (t - 1)).collect());
    let shift = per(t.iter().map(|&t| i64::from(t)).collect());
    (acc * per(m.to_vec()) + round).bitwise_right_shift(shift)
}

/// How a conv's accumulator becomes its output (docs/int8-scheme.md, "Conv").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    /// int8 at zero point `zero`, clamped below at `zero` after a ReLU, else at −128.
    Int8 { zero: i64, relu: bool },
    /// Q3.12 i16: sat16.
    Q12,
    /// Q16.16 i32: sat32.
    Q16,
}

/// Σ x·w over the k×k window (stride `stride`, padding k/2 filled with `fill`), per output
/// channel, without bias: [cout, h', w'] I64. `weight` is F64 [cout, cin, k, k].
pub fn conv_sums(x: &Map, weight: &Tensor<4>, stride: usize, fill: i64) -> Tensor<3, Int> {
    let [cout, cin, k, _] = weight.dims();
    assert_eq!(cin, x.c, "conv input channels");
    let p = k / 2;
    let mut input = x.float4();
    if p > 0 {
        input = input.pad([(p, p), (p, p)], PadMode::Constant(fill as f32));
    }
    let y = conv2d(
        input,
        weight.clone(),
        None,
        ConvOptions::new([stride; 2], [0, 0], [1, 1], 1),
    );
    let [_, _, h, w] = y.dims();
    exact_ints(y).reshape([cout, h, w])
}

/// acc = bias + Σ x·w, then the output rule of `out` with per-channel (m, t).
pub fn conv(
    x: &Map,
    weight: &Tensor<4>,
    bias: &[i64],
    (m, t): (&[i64], &[u32]),
    stride: usize,
    fill: i64,
    out: Output,
) -> Map {
    let sums = conv_sums(x, weight, stride, fill);
    let [c, h, w] = sums.dims();
    let acc = sums + ints(bias.to_vec(), [c, 1, 1]).expand([c, h, w]);
    let y = requant_channels(acc, m, t);
    let y = match out {
        Output::Int8 { zero, relu } => y
            .add_scalar(zero)
            .clamp(if relu { zero } else { -128 }, 127),
        Output::Q12 => y.clamp(-32768, 32767),
        Output::Q16 => y.clamp(i64::from(i32::MIN), i64::from(i32::MAX)),
    };
    Map::from_tensor(y)
}

/// The parameters of an Add (docs/int8-scheme.md): (z_x, m_x, t_x, z_y, m_y, t_y, m_o, t_o,
/// z_o).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AddParams {
    pub zx: i64,
    pub mx: i64,
    pub tx: u32,
    pub zy: i64,
    pub my: i64,
    pub ty: u32,
    pub mo: i64,
    pub to: u32,
    pub zo: i64,
}

/// x' = requant((x − z_x) << 20, m_x, t_x), y' likewise, then
/// clamp(requant(x' + y', m_o, t_o) + z_o, lo, 127), lo = z_o with `relu`, else −128.
pub fn add(x: &Map, y: &Map, p: &AddParams, relu: bool) -> Map {
    assert_eq!(x.shape(), y.shape(), "add of maps of different shapes");
    let side = |m: &Map, z: i64, mm: i64, t: u32| {
        requant(
            m.tensor().sub_scalar(z).bitwise_left_shift_scalar(20),
            mm,
            t,
        )
    };
    let s = side(x, p.zx, p.mx, p.tx) + side(y, p.zy, p.my, p.ty);
    let lo = if relu { p.zo } else { -128 };
    Map::from_tensor(requant(s, p.mo, p.to).add_scalar(p.zo).clamp(lo, 127))
}

/// A requant point: `sat8(requant(v, m, t) + zero)`.
pub fn point(v: &Map, m: i64, t: u32, zero: i64) -> Map {
    Map::from_tensor(requant(v.tensor(), m, t).add_scalar(zero).clamp(-128, 127))
}

/// Max over the cells of each 3×3 window (stride 2, padding 1) inside the map.
pub fn max_pool(x: &Map) -> Map {
    let y = max_pool2d(
        x.float4(),
        MaxPoolOptions::new([3, 3])
            .with_stride([2, 2])
            .with_padding([1, 1]),
    );
    let [_, c, h, w] = y.dims();
    Map::from_tensor(exact_ints(y).reshape([c, h, w]))
}

/// Sums of each 3×3 window (stride 2, padding 1 counted as 0), per channel: a depthwise
/// conv with ones.
pub fn window_sums(x: &Map) -> Map {
    let ones = floats(vec![1.0; x.c * 9], [x.c, 1, 3, 3]);
    let y = conv2d(
        x.float4(),
        ones,
        None,
        ConvOptions::new([2, 2], [1, 1], [1, 1], x.c),
    );
    let [_, c, h, w] = y.dims();
    Map::from_tensor(exact_ints(y).reshape([c, h, w]))
}

/// The resize matrix of one axis: column d holds 2^15 − w at i0 and w at i1.
fn resize_matrix(input: usize, output: usize) -> Vec<f64> {
    let mut m = vec![0.0; input * output];
    for (d, (i0, i1, w)) in prim::bilinear_taps(input, output).into_iter().enumerate() {
        m[i0 * output + d] += ((1 << prim::BILINEAR_BITS) - w) as f64;
        m[i1 * output + d] += w as f64;
    }
    m
}

/// One axis of the resize on [rows, input] → [rows, output]: Σ a·weight in F64 (exact), then
/// rshr 15 in I64.
fn resize_rows(x: Tensor<2, Int>, output: usize) -> Tensor<2, Int> {
    let [_, input] = x.dims();
    let weights = floats(resize_matrix(input, output), [input, output]);
    let sums = x.cast(FloatDType::F64).matmul(weights);
    rshr(exact_ints(sums), prim::BILINEAR_BITS)
}

/// Align-corners bilinear resize of an int8 or i16 map to [h, w]: along x first (every input
/// row), then along y.
pub fn bilinear(x: &Map, h: usize, w: usize) -> Map {
    let along_x = resize_rows(x.tensor().reshape([x.c * x.h, x.w]), w);
    // [c, h_in, w] → [c, w, h_in] rows, resized to h, back to [c, h, w].
    let rows = along_x
        .reshape([x.c, x.h, w])
        .swap_dims(1, 2)
        .reshape([x.c * w, x.h]);
    let along_y = resize_rows(rows, h).reshape([x.c, w, h]).swap_dims(1, 2);
    Map::from_tensor(along_y)
}

/// The level-0 correlation volume c0[y][x1][x2] = Σ_d f1[d][y][x1]·f2[d][y][x2], [h, w, w].
pub fn correlation(f1: &Map, f2: &Map) -> Tensor<3, Int> {
    assert_eq!(
        f1.shape(),
        f2.shape(),
        "correlation of maps of different shapes"
    );
    let (d, h, w) = (f1.c, f1.h, f1.w);
    let rows = |m: &Map| floats(m.v.iter().map(|&v| v as f64).collect(), [d, h, w]).swap_dims(0, 1);
    // [h, d, w] each: (f1 as [h, w, d]) · (f2 as [h, d, w]).
    let volume = rows(f1).swap_dims(1, 2).matmul(rows(f2));
    exact_ints(volume)
}

/// One pyramid step: column j = c[2j] + c[2j + 1], width ⌊w/2⌋ (w ≥ 2).
pub fn halve_columns(c: Tensor<3, Int>) -> Tensor<3, Int> {
    let [h, w1, w] = c.dims();
    let half = w / 2;
    c.slice([0..h, 0..w1, 0..2 * half])
        .reshape([h, w1, half, 2])
        .sum_dim(3)
        .reshape([h, w1, half])
}

/// `sat16(a + b)`.
pub fn add_sat16(a: Tensor<3, Int>, b: Tensor<3, Int>) -> Tensor<3, Int> {
    (a + b).clamp(-32768, 32767)
}

/// One GRU blend: h' = sat16(h + rshr(z·(q − h), 15)).
pub fn gru_blend(h: Tensor<3, Int>, z: Tensor<3, Int>, q: Tensor<3, Int>) -> Tensor<3, Int> {
    let d = rshr(z * (q - h.clone()), 15);
    add_sat16(h, d)
}

/// `div_round(n, d)` elementwise, d > 0: sign(n)·((2|n| + d) / (2d)).
pub fn div_round(n: Tensor<1, Int>, d: Tensor<1, Int>) -> Tensor<1, Int> {
    let sign = n.clone().sign();
    let q = (n.abs().mul_scalar(2) + d.clone()).div(d.mul_scalar(2));
    sign * q
}
