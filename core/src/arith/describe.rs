//! The walk that tells the int8 exporter what to quantise ([`crate::Model::describe`]): the
//! float network itself ([`F32`], same weights, same shapes) with every feature map overwritten
//! by the id of the int8 tensor it stands for. The observer names each quantised operation as
//! it happens ([`QuantOp`], [`crate::Observer::quantised`]) and returns that id; an operation
//! reads its inputs' ids from the maps' contents, which the arena's moves carry along. So the
//! exporter's plan comes from the graph the core runs, not from a second description of it.
//!
//! The values computed in between are meaningless (ids pass through real convs); only the
//! ids are read, and the outputs are never written.

use super::int8::SEPARATE_FEATURE_ENCODER;
use super::{Arith, Conv, F32, Gate, R, TaggedPyramid};
use crate::Error;
use crate::arena::Map;
use crate::config::{CorrConfig, Norm};
use crate::name::Name;
use crate::net::Outputs;
use crate::net::blocks::Ctx;
use crate::net::input::{Image, Padding};
use core::ops::Range;

/// What a quantised conv writes (docs/int8-scheme.md, Conv).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvOut {
    /// An int8 tensor, ReLU'd or not.
    Int8 { relu: bool },
    /// Q3.12: GRU gates, context terms, the hidden heads before tanh.
    Q12,
    /// Q16.16: the disparity field's update.
    Q16,
}

/// Most inputs a conv concatenates (a decoder node of the first level: 4 skips and Up).
pub const MAX_INPUTS: usize = 8;

/// One operation of the int8 network, in the order the core runs it (repeated layers, e.g.
/// the right image's encoder or later GRU iterations, come again under the same name). Ids
/// are those the observer returned for the producing operations.
#[derive(Debug, Clone, Copy)]
pub enum QuantOp<'a> {
    /// The network input (both images: one scale).
    Input,
    /// Conv `name` over the concatenation of `inputs` (which therefore share one scale), with
    /// the norm layer that follows it in the float network (folded by the exporter), and a
    /// constant `factor` on its output (the mask head's 0.25).
    Conv {
        name: &'a str,
        inputs: &'a [u32],
        norm: Option<(&'a str, Norm)>,
        out: ConvOut,
        factor: f32,
    },
    /// A residual join (ReLU) or the FFA's fusion add.
    Add {
        name: &'a str,
        x: u32,
        y: u32,
        relu: bool,
    },
    /// The correlation lookup's requant point over the matching features `fmap`.
    Corr {
        fmap: u32,
        levels: usize,
        channels: usize,
    },
    /// The Q16.16 field as GRU input (level 0).
    Flow,
    /// GRU level `level`'s Q0.15 state as its conv input.
    Hidden { level: &'a str },
    /// The finer level's state pooled as input of `level`.
    Pool { level: &'a str },
    /// The disparity over `max` as the FFA's input.
    Disparity { max: f32 },
}

/// The describing walk: [`F32`] with ids in the feature maps.
#[derive(Debug, Clone, Copy)]
pub struct Describe;

type M = Map<f32>;

/// The id a map holds (none while the walk's scratch is planned).
fn id(ctx: &Ctx, m: M) -> R<u32> {
    if ctx.arena.planning() {
        return Ok(0);
    }
    let v = ctx.arena.get(m)?.first().copied().ok_or(Error::LAYOUT)?;
    Ok(v as u32)
}

/// Writes `id` over every value of `m` (ids stay below 2^24, exact in f32).
fn stamp(ctx: &mut Ctx, m: M, id: u32) -> R<M> {
    ctx.arena.map(m, |_| id as f32)?;
    Ok(m)
}

/// `op` told to the observer, and its id written over `m`.
fn produce(ctx: &mut Ctx, m: M, op: QuantOp) -> R<M> {
    let id = ctx.quantised(&op);
    stamp(ctx, m, id)
}

/// A conv of `F32` described as `out`, with `factor`.
fn conv_as(
    ctx: &mut Ctx,
    name: &Name,
    inputs: &[M],
    conv: Conv,
    (out, factor): (ConvOut, f32),
) -> R<M> {
    let mut ids = [0u32; MAX_INPUTS];
    let slots = ids.get_mut(..inputs.len()).ok_or(Error::LAYOUT)?;
    for (slot, m) in slots.iter_mut().zip(inputs) {
        *slot = id(ctx, *m)?;
    }
    let y = F32::conv(ctx, name, inputs, conv.untapped())?;
    let norm = conv.norm.map(|(n, kind)| (n.as_str(), kind));
    let inputs = ids.get(..inputs.len()).ok_or(Error::LAYOUT)?;
    let op = QuantOp::Conv {
        name: name.as_str(),
        inputs,
        norm,
        out,
        factor,
    };
    produce(ctx, y, op)
}

impl Arith for Describe {
    type Feat = f32;
    type State = f32;
    type Disp = f32;
    /// Tagged with the id of its lookup's output.
    type Pyramid = TaggedPyramid;
    /// The id of the level's input tensor.
    type Scale = u32;
    type Gates = ();
    type Upsampling = ();
    type Logits = M;
    const GRANULE: usize = F32::GRANULE;

    fn load(ctx: &mut Ctx, pad: &Padding, _: Option<&Image>) -> R<M> {
        let [hp, wp] = pad.padded;
        let m = ctx.arena.alloc::<f32>(3, hp, wp)?;
        produce(ctx, m, QuantOp::Input)
    }

    fn write_outputs(
        _: &mut Ctx,
        _: &Padding,
        _: Option<M>,
        _: Option<M>,
        _: &mut Outputs,
    ) -> R<()> {
        Ok(())
    }

    /// Every norm is described; the exporter refuses the ones int8 cannot fold.
    fn check_norm(_: Norm) -> R<()> {
        Ok(())
    }

    /// As the integer network ([`super::int8::SEPARATE_FEATURE_ENCODER`]).
    fn check_feature_encoder() -> R<()> {
        Err(SEPARATE_FEATURE_ENCODER)
    }

    fn conv(ctx: &mut Ctx, name: &Name, inputs: &[M], conv: Conv) -> R<M> {
        let out = ConvOut::Int8 { relu: conv.relu };
        conv_as(ctx, name, inputs, conv, (out, 1.0))
    }

    fn add(ctx: &mut Ctx, name: &Name, (x, y): (M, M), into_x: bool, relu: bool) -> R<M> {
        let (ix, iy) = (id(ctx, x)?, id(ctx, y)?);
        let dst = F32::add(ctx, name, (x, y), into_x, relu)?;
        let op = QuantOp::Add {
            name: name.as_str(),
            x: ix,
            y: iy,
            relu,
        };
        produce(ctx, dst, op)
    }

    /// A resize keeps its input's scale (so its id).
    fn resize_rows(ctx: &mut Ctx, x: M, h: usize, w: usize, rows: Range<usize>) -> R<M> {
        let i = id(ctx, x)?;
        let y = F32::resize_rows(ctx, x, h, w, rows)?;
        stamp(ctx, y, i)
    }

    /// So does the max pool.
    fn max_pool(ctx: &mut Ctx, x: M) -> R<M> {
        let i = id(ctx, x)?;
        let y = F32::max_pool(ctx, x)?;
        stamp(ctx, y, i)
    }

    fn state_conv(ctx: &mut Ctx, name: &Name, inputs: &[M], cout: usize) -> R<M> {
        conv_as(ctx, name, inputs, Conv::new(cout, 3), (ConvOut::Q12, 1.0))
    }

    fn tanh_state(ctx: &mut Ctx, h: M) -> R<()> {
        F32::tanh_state(ctx, h)
    }

    fn context_gates(ctx: &mut Ctx, mark: usize, c: M, zqr: &Name, cout: usize) -> R<M> {
        let c = ctx.arena.keep(mark, c)?;
        Self::state_conv(ctx, zqr, &[c], cout)
    }

    fn pyramid(ctx: &mut Ctx, fmap1: M, fmap2: M, cfg: &CorrConfig) -> R<TaggedPyramid> {
        let op = QuantOp::Corr {
            fmap: id(ctx, fmap1)?,
            levels: cfg.levels,
            channels: fmap1.c,
        };
        let tag = ctx.quantised(&op);
        let inner = F32::pyramid(ctx, fmap1, fmap2, cfg)?;
        let cfg = *cfg;
        Ok(TaggedPyramid { inner, tag, cfg })
    }

    fn lookup(ctx: &mut Ctx, pyramid: &TaggedPyramid, flow: M) -> R<M> {
        let y = F32::lookup(ctx, &pyramid.inner, flow)?;
        stamp(ctx, y, pyramid.tag)
    }

    fn add_delta(ctx: &mut Ctx, flow: M, delta: M) -> R<()> {
        F32::add_delta(ctx, flow, delta)
    }

    fn upsampling(_: &mut Ctx) -> R<()> {
        Ok(())
    }

    fn convex(_: &(), f: usize, nb: &[f32; 9], logits: &[f32; 9]) -> f32 {
        F32::convex(&(), f, nb, logits)
    }

    /// The field's own map carries the id: its values no longer matter here.
    fn flow_features(ctx: &mut Ctx, flow: M) -> R<M> {
        produce(ctx, flow, QuantOp::Flow)
    }

    fn state_features(ctx: &mut Ctx, level: &Name, h: M) -> R<(M, u32)> {
        let level = level.as_str();
        let id = ctx.quantised(&QuantOp::Hidden { level });
        Ok((stamp(ctx, h, id)?, id))
    }

    fn resize_state(ctx: &mut Ctx, above: M, hw: (usize, usize), scale: &u32) -> R<M> {
        let y = F32::resize_state(ctx, above, hw, &())?;
        stamp(ctx, y, *scale)
    }

    fn pool_state(ctx: &mut Ctx, level: &Name, finer: M) -> R<M> {
        let y = F32::pool_state(ctx, level, finer)?;
        let level = level.as_str();
        produce(ctx, y, QuantOp::Pool { level })
    }

    fn gates(_: &mut Ctx) -> R<()> {
        Ok(())
    }

    fn activate(ctx: &mut Ctx, _: &(), g: M, context: M, act: Gate) -> R<()> {
        F32::activate(ctx, &(), g, context, act)
    }

    /// r·h joins the level's input tensor.
    fn reset(ctx: &mut Ctx, r: M, h: M, scale: &u32) -> R<M> {
        let r = F32::reset(ctx, r, h, &())?;
        stamp(ctx, r, *scale)
    }

    fn blend(ctx: &mut Ctx, q: M, h: M, z: M) -> R<()> {
        F32::blend(ctx, q, h, z)
    }

    fn flow_delta(ctx: &mut Ctx, name: &Name, y: M) -> R<M> {
        conv_as(ctx, name, &[y], Conv::new(1, 3), (ConvOut::Q16, 1.0))
    }

    fn mask_logits(ctx: &mut Ctx, name: &Name, y: M, cout: usize) -> R<M> {
        let out = (ConvOut::Int8 { relu: false }, super::f32::MASK_SCALE);
        conv_as(ctx, name, &[y], Conv::new(cout, 1), out)
    }

    fn disparity_features(ctx: &mut Ctx, disparity: M, max: f32) -> R<M> {
        let d = F32::disparity_features(ctx, disparity, max)?;
        produce(ctx, d, QuantOp::Disparity { max })
    }

    fn logits(_: &mut Ctx, _: &Name, logits: M) -> R<M> {
        Ok(logits)
    }
}
