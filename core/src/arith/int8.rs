//! The integer arithmetic (docs/int8-scheme.md, scheme `s3m-int8/1`) over the kernels in
//! [`crate::int8::ops`]. Every conv is the scheme's Conv with its BatchNorm folded, read by the
//! trainer's conv path `P` (`P.weight`, `P.bias`, `P.requant`, `P.zero`), its output int8
//! (`clamp(requant + z_out, lo, 127)`), Q3.12 (gates, hidden heads, `zqr`) or Q16.16 (Δflow);
//! joins are the scheme's Add `B.add`; format changes are requant points (`name.requant`,
//! `name.zero`); σ, tanh and exp are tables. Every value a file holds is checked when the
//! network is planned, so loading refuses a bad file.

use super::{Arith, Conv, Gate, R};
use crate::Error;
use crate::arena::Map;
use crate::config::{CorrConfig, MAX_CORR_LEVELS, Norm};
use crate::file::Tensor;
use crate::int8::ops::conv::{ConvParams, conv};
use crate::int8::ops::corr::{self, Pyramid};
use crate::int8::ops::eltwise::{self, AddParams, Point, gru_blend, q15_mul, sat_add16};
use crate::int8::ops::pool::{max_pool_3x3s2, sum_pool_3x3s2};
use crate::int8::ops::requant::Output;
use crate::int8::ops::resize::{bilinear, bilinear_rows};
use crate::int8::ops::table::{self, ExpTable, Table};
use crate::int8::ops::{Int, Requant, io, upsample, zero_point};
use crate::name::Name;
use crate::net::Outputs;
use crate::net::blocks::Ctx;
use crate::net::input::{Image, Padding};
use core::ops::Range;

/// The integer network (int8 weight files).
#[derive(Debug, Clone, Copy)]
pub struct Int8;

/// The GRU's tables (`tables.sigmoid`, `tables.tanh`).
pub struct Gates {
    sigmoid: Table,
    tanh: Table,
}

/// The one network piece s3m-int8/1 leaves out.
const INSTANCE_NORM: Error = Error::Unsupported {
    what: "instance norm (the paper preset's matching head) is not in s3m-int8/1",
};

/// Left out too, until the trainer's integer reference has it: s3m-int8/1 files have the
/// shared backbone.
pub(crate) const SEPARATE_FEATURE_ENCODER: Error = Error::Unsupported {
    what: "a separate feature encoder (encoder.shared_backbone false) is not in s3m-int8/1",
};

/// What a conv's output is (docs/int8-scheme.md, Conv).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Int8,
    Q12,
    Q16,
}

/// Conv `name`'s integers over `cin` input channels, every value checked (also when
/// planning); and its output zero point.
fn conv_params<'f>(
    ctx: &mut Ctx<'f, '_, '_>,
    name: &Name,
    (cin, cout, k): (usize, usize, usize),
) -> R<(ConvParams<'f>, i32)> {
    let weight = ctx
        .tensor(&name.join("weight"), &[cout, cin, k, k])?
        .i8s()?;
    let bias = ctx.tensor(&name.join("bias"), &[cout])?;
    let _ = bias.i32s()?; // the dtype, checked when planning too
    let requant = ctx.tensor(&name.join("requant"), &[cout, 2])?;
    let zero = ctx.tensor(&name.join("zero"), &[2])?;
    let bad = |t: &Tensor| Error::QuantParam {
        name: Name::from(t.name),
    };
    let mut rq = requant.i32s()?;
    while let (Some(m), Some(t)) = (rq.next(), rq.next()) {
        Requant::new(m, t).ok_or_else(|| bad(&requant))?;
    }
    let z_in = zero_point(zero.i32_at(0)?).ok_or_else(|| bad(&zero))?;
    let z_out = zero_point(zero.i32_at(1)?).ok_or_else(|| bad(&zero))?;
    let p = ConvParams {
        weight,
        bias,
        requant,
        cout,
        cin,
        k,
        fill: z_in,
    };
    Ok((p, z_out))
}

/// Conv `name` ([cout, Σc, k, k]) over the concatenation of `inputs`, tapped with `tap`; only
/// int8 outputs have a zero point.
fn conv_of<T: Int>(
    ctx: &mut Ctx,
    name: &Name,
    inputs: &[Map<i8>],
    (cout, k, stride): (usize, usize, usize),
    (kind, tap): (Kind, bool),
    relu: bool,
) -> R<Map<T>> {
    let cin = inputs.iter().map(|m| m.c).sum();
    let (p, z_out) = conv_params(ctx, name, (cin, cout, k))?;
    if kind != Kind::Int8 && z_out != 0 {
        return Err(Error::QuantParam {
            name: name.join("zero"),
        });
    }
    let out = Output::of::<T>(z_out, relu);
    let y = conv(&mut ctx.arena, inputs, &p, stride, out, true)?;
    if tap {
        ctx.tap(name, y)?;
    }
    Ok(y)
}

/// The requant point `name` (level `level` of its (m, t) list, every level checked).
fn point(ctx: &mut Ctx, name: &Name, levels: usize, level: usize) -> R<Point> {
    let requant = ctx.tensor(&name.join("requant"), &[levels, 2])?;
    let zero = ctx.tensor(&name.join("zero"), &[1])?;
    for l in 0..levels {
        Point::read(&requant, &zero, l)?;
    }
    Point::read(&requant, &zero, level)
}

/// Point `name` applied to `v`, a new int8 map.
fn requant_point<T: Int>(ctx: &mut Ctx, name: &str, v: Map<T>) -> R<Map<i8>> {
    let p = point(ctx, &Name::from(name), 1, 0)?;
    eltwise::point(&mut ctx.arena, &p, v)
}

/// A σ/tanh table.
fn table(ctx: &mut Ctx, name: &str) -> R<Table> {
    Table::read(&ctx.tensor(&Name::from(name), &[table::ENTRIES])?)
}

type F = Map<i8>;
type S = Map<i16>;
type D = Map<i32>;

impl Arith for Int8 {
    type Feat = i8;
    type State = i16;
    type Disp = i32;
    type Pyramid = Pyramid;
    /// A level's `grus.<k>.hidden` point (Q0.15 → the level's int8 scale).
    type Scale = Point;
    type Gates = Gates;
    type Upsampling = ExpTable;
    /// The int8 logits and their zero point.
    type Logits = (F, i32);
    const GRANULE: usize = crate::int8::ALIGN;

    fn load(ctx: &mut Ctx, pad: &Padding, image: Option<&Image>) -> R<F> {
        io::load(&mut ctx.arena, pad, image)
    }

    fn write_outputs(
        ctx: &mut Ctx,
        pad: &Padding,
        disparity: Option<D>,
        logits: Option<(F, i32)>,
        out: &mut Outputs,
    ) -> R<()> {
        io::write_outputs(&ctx.arena, pad, disparity, logits, out)
    }

    /// The block's norms are folded; instance norm is not in the scheme.
    fn check_norm(norm: Norm) -> R<()> {
        match norm {
            Norm::Instance => Err(INSTANCE_NORM),
            _ => Ok(()),
        }
    }

    fn check_feature_encoder() -> R<()> {
        Err(SEPARATE_FEATURE_ENCODER)
    }

    fn conv(ctx: &mut Ctx, name: &Name, inputs: &[F], c: Conv) -> R<F> {
        let relu = c.relu;
        let shape = (c.cout, c.k, c.stride);
        conv_of(ctx, name, inputs, shape, (Kind::Int8, c.tap), relu)
    }

    fn add(ctx: &mut Ctx, name: &Name, (x, y): (F, F), into_x: bool, relu: bool) -> R<F> {
        let p = AddParams::read(&ctx.tensor(&name.join("add"), &[9])?)?;
        let out = eltwise::add(&mut ctx.arena, &p, x, y, into_x, relu)?;
        ctx.tap(name, out)?;
        Ok(out)
    }

    fn resize_rows(ctx: &mut Ctx, x: F, h: usize, w: usize, rows: Range<usize>) -> R<F> {
        bilinear_rows(&mut ctx.arena, x, h, w, rows)
    }

    fn max_pool(ctx: &mut Ctx, x: F) -> R<F> {
        max_pool_3x3s2(&mut ctx.arena, x)
    }

    /// A Q3.12 conv (3×3, stride 1): `sat16(requant)`.
    fn state_conv(ctx: &mut Ctx, name: &Name, inputs: &[F], cout: usize) -> R<S> {
        let shape = (cout, 3, 1);
        conv_of(ctx, name, inputs, shape, (Kind::Q12, true), false)
    }

    /// Q3.12 → tanh table → Q0.15.
    fn tanh_state(ctx: &mut Ctx, h: S) -> R<()> {
        let tanh = table(ctx, "tables.tanh")?;
        ctx.arena.map(h, |v| tanh.apply(v))
    }

    fn context_gates(ctx: &mut Ctx, _: usize, c: F, zqr: &Name, cout: usize) -> R<S> {
        Self::state_conv(ctx, zqr, &[c], cout)
    }

    fn pyramid(ctx: &mut Ctx, fmap1: F, fmap2: F, cfg: &CorrConfig) -> R<Pyramid> {
        corr::pyramid(&mut ctx.arena, fmap1, fmap2, cfg)
    }

    /// Level k requantised by level k of point `stereo.corr`.
    fn lookup(ctx: &mut Ctx, pyramid: &Pyramid, flow: D) -> R<F> {
        let name = Name::from("stereo.corr");
        let n = pyramid.levels();
        let mut points = [None; MAX_CORR_LEVELS];
        for (k, p) in points.iter_mut().enumerate().take(n) {
            *p = Some(point(ctx, &name, n, k)?);
        }
        corr::lookup(&mut ctx.arena, pyramid, flow, &points)
    }

    /// F = sat32(F + ΔF).
    fn add_delta(ctx: &mut Ctx, flow: D, delta: D) -> R<()> {
        ctx.arena.zip(flow, delta, i32::saturating_add)
    }

    fn upsampling(ctx: &mut Ctx) -> R<ExpTable> {
        let name = Name::from("stereo.upsample.exp");
        ExpTable::read(&ctx.tensor(&name, &[table::EXP_ENTRIES])?)
    }

    fn convex(exp: &ExpTable, f: usize, nb: &[i32; 9], logits: &[i8; 9]) -> i32 {
        upsample::convex(exp, f, nb, logits)
    }

    /// F8: point `stereo.flow` on F.
    fn flow_features(ctx: &mut Ctx, flow: D) -> R<F> {
        requant_point(ctx, "stereo.flow", flow)
    }

    fn state_features(ctx: &mut Ctx, level: &Name, h: S) -> R<(F, Point)> {
        let p = point(ctx, &level.join("hidden"), 1, 0)?;
        Ok((eltwise::point(&mut ctx.arena, &p, h)?, p))
    }

    /// The coarser state resized (i16), then through the level's hidden point.
    fn resize_state(ctx: &mut Ctx, above: S, (h, w): (usize, usize), scale: &Point) -> R<F> {
        let up = bilinear(&mut ctx.arena, above, h, w)?;
        eltwise::point(&mut ctx.arena, scale, up)
    }

    /// pool8: point `grus.<k>.pool` on the 3×3/2 window sums.
    fn pool_state(ctx: &mut Ctx, level: &Name, finer: S) -> R<F> {
        let sums = sum_pool_3x3s2(&mut ctx.arena, finer)?;
        let p = point(ctx, &level.join("pool"), 1, 0)?;
        eltwise::point(&mut ctx.arena, &p, sums)
    }

    fn gates(ctx: &mut Ctx) -> R<Gates> {
        let sigmoid = table(ctx, "tables.sigmoid")?;
        let tanh = table(ctx, "tables.tanh")?;
        Ok(Gates { sigmoid, tanh })
    }

    /// σ or tanh of sat16(gate + context).
    fn activate(ctx: &mut Ctx, gates: &Gates, g: S, context: S, act: Gate) -> R<()> {
        let t = match act {
            Gate::Sigmoid => &gates.sigmoid,
            Gate::Tanh => &gates.tanh,
        };
        ctx.arena.zip(g, context, |g, c| t.apply(sat_add16(g, c)))
    }

    /// rh = rshr(r·h, 15), then the level's hidden point.
    fn reset(ctx: &mut Ctx, r: S, h: S, scale: &Point) -> R<F> {
        ctx.arena.zip(r, h, q15_mul)?;
        eltwise::point(&mut ctx.arena, scale, r)
    }

    /// h' = sat16(h + rshr(z·(q − h), 15)).
    fn blend(ctx: &mut Ctx, q: S, h: S, z: S) -> R<()> {
        if ctx.arena.planning() {
            return Ok(());
        }
        let (lo, qs) = ctx.arena.io(q)?;
        let (hs, zs) = (crate::arena::view(lo, h)?, crate::arena::view(lo, z)?);
        for ((q, &h), &z) in qs.iter_mut().zip(hs).zip(zs) {
            *q = gru_blend(h, z, *q);
        }
        Ok(())
    }

    /// A Q16.16 conv (3×3 to one channel): `sat32(requant)`.
    fn flow_delta(ctx: &mut Ctx, name: &Name, y: F) -> R<D> {
        let kind = (Kind::Q16, true);
        conv_of(ctx, name, &[y], (1, 3, 1), kind, false)
    }

    fn mask_logits(ctx: &mut Ctx, name: &Name, y: F, cout: usize) -> R<F> {
        Self::conv(ctx, name, &[y], Conv::new(cout, 1))
    }

    /// Point `ffa.disparity` (Q16.16 → int8, 1/max_disparity folded in).
    fn disparity_features(ctx: &mut Ctx, disparity: D, _: f32) -> R<F> {
        requant_point(ctx, "ffa.disparity", disparity)
    }

    /// The classifier's output zero point, `name.zero[1]`.
    fn logits(ctx: &mut Ctx, name: &Name, logits: F) -> R<(F, i32)> {
        let zero = ctx.tensor(&name.join("zero"), &[2])?.i32_at(1)?;
        let zero = zero_point(zero).ok_or(Error::QuantParam {
            name: name.join("zero"),
        })?;
        Ok((logits, zero))
    }
}
