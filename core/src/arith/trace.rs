//! The walk that writes the float network down as a dataflow graph ([`crate::Model::trace`]),
//! for the ONNX exporter: the float network itself ([`F32`], same weights, same shapes) with
//! every feature map's planes overwritten by stamps, and every operation told to the observer
//! ([`GraphOp`], [`crate::Observer::traced`]) with the stamps of its inputs. So an exported
//! graph is the graph the core runs, at one input size, not a second description of it.
//!
//! Stamps: the observer answers an operation with a base b and reserves b … b + c − 1 for its c
//! output channels; plane k of the output then holds b + k in every value. A channel view of a
//! map (the GRU's gate context) starts at the stamp of its first channel, and the arena's
//! copies and moves carry stamps along. Stamp 0 is a map no operation wrote: the initial
//! disparity field, all zeros. A band of rows (the classifier's) stands for its whole map: the
//! banding is the core's memory schedule, not a different computation. Stamps stay below
//! 2^24, exact in f32. The values the float operators compute in between are meaningless.
//! Layers are tapped ([`crate::Observer::tap`]) once stamped, so a tap's first value is the
//! stamp of the layer's output (the int8 ONNX export quantises there).

use super::{Arith, Conv, F32, Gate, R, TaggedPyramid};
use crate::Error;
use crate::arena::Map;
use crate::config::{CorrConfig, Norm};
use crate::name::Name;
use crate::net::Outputs;
use crate::net::blocks::Ctx;
use crate::net::input::{Image, Padding};
use core::ops::Range;

/// Most stamps a walk may use (f32 holds integers exactly up to 2^24).
pub const MAX_STAMP: u32 = 1 << 24;

/// A map as an operation's input: the stamp of its first plane and its shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Value {
    pub stamp: u32,
    pub c: usize,
    pub h: usize,
    pub w: usize,
}

/// Element-wise binary operations, as the core computes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Binary {
    Add,
    Sub,
    Mul,
    Div,
}

/// Element-wise activations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Unary {
    Relu,
    Sigmoid,
    Tanh,
}

/// One operation of the float network, in the order the core runs it. Pure: the same
/// operation over the same stamps computes the same tensor (an observer may merge them).
#[derive(Debug, Clone, Copy)]
pub enum GraphOp<'a> {
    /// An input image (the left one first, then the right): RGB bytes as values
    /// v·`scale` + `offset`, edge-replicated from the image to the padded size of `pad`.
    Input {
        pad: Padding,
        scale: f32,
        offset: f32,
    },
    /// Conv `name` (`.weight` [cout, Σc, k, k], `.bias` unless `bias` is false, padding k/2)
    /// over the channel concatenation of `inputs`, then the norm layer `norm` (batch norm with
    /// its stored statistics, or instance norm, with `epsilon`), then a ReLU if `relu`, then
    /// times `factor` (the mask head's 0.25, which the int8 network folds into the weights).
    Conv {
        name: &'a str,
        inputs: &'a [Value],
        cout: usize,
        k: usize,
        stride: usize,
        bias: bool,
        norm: Option<(&'a str, Norm)>,
        epsilon: f32,
        relu: bool,
        factor: f32,
    },
    /// The int8 network's requant point `name` (`stereo.flow`, `<level>.hidden`,
    /// `<level>.pool`): a wide map to int8 there; nothing in the float network.
    Point {
        name: &'a str,
        x: Value,
    },
    /// `x op y`, same shapes.
    Binary {
        op: Binary,
        x: Value,
        y: Value,
    },
    /// `x op k`.
    Constant {
        op: Binary,
        x: Value,
        k: f32,
    },
    Unary {
        op: Unary,
        x: Value,
    },
    /// Bilinear resizing to h × w with aligned corners.
    Resize {
        x: Value,
        h: usize,
        w: usize,
    },
    /// 3×3 windows, stride 2, padding 1: the max (padding −∞).
    MaxPool {
        x: Value,
    },
    /// The same windows' mean with the padding counted as zeros.
    AvgPool {
        x: Value,
    },
    /// The all-pairs correlation pyramid of [D, h, w] features: level 0 ⟨f1(y, x1), f2(y, x2)⟩
    /// / √D as h·w rows of w columns, each further level the pairwise mean along x2 while the
    /// previous level is at least 2 wide, up to `levels` levels.
    Pyramid {
        fmap1: Value,
        fmap2: Value,
        levels: usize,
    },
    /// The correlation lookup ([`crate::ops::corr::Pyramid::lookup`]) of the pyramid stamped
    /// `pyramid` at the x-flow `flow` [1, h, w]: [levels·(2·radius + 1), h, w].
    Lookup {
        pyramid: u32,
        flow: Value,
        radius: usize,
        levels: usize,
    },
    /// RAFT's convex upsampling by `factor` to positive disparity
    /// ([`crate::net::upsample::disparity`]).
    Convex {
        flow: Value,
        mask: Value,
        factor: usize,
    },
    /// The outputs, cropped from the padded maps by `pad` (labels: the logits' first maximum).
    Outputs {
        disparity: Option<Value>,
        logits: Option<Value>,
        pad: Padding,
    },
}

/// The tracing walk: [`F32`] with stamps in the feature maps.
#[derive(Debug, Clone, Copy)]
pub struct Trace;

type M = Map<f32>;

/// What `m` stands for (nothing while the walk's scratch is planned).
fn value(ctx: &Ctx, m: M) -> R<Value> {
    let stamp = match ctx.arena.planning() {
        true => 0,
        false => ctx.arena.get(m)?.first().copied().ok_or(Error::LAYOUT)? as u32,
    };
    Ok(Value {
        stamp,
        c: m.c,
        h: m.h,
        w: m.w,
    })
}

/// `op` told to the observer, and the base it answers stamped over `m`'s planes.
fn produce(ctx: &mut Ctx, m: M, op: GraphOp) -> R<M> {
    let base = ctx.traced(&op, [m.c, m.h, m.w]);
    if ctx.arena.planning() {
        return Ok(m);
    }
    if u64::from(base) + m.c as u64 > u64::from(MAX_STAMP) {
        return Err(Error::LAYOUT);
    }
    let plane = m.plane().max(1);
    for (k, p) in ctx.arena.get_mut(m)?.chunks_exact_mut(plane).enumerate() {
        p.fill((base as usize + k) as f32);
    }
    Ok(m)
}

/// `x op y` over `dst` (which F32 has computed in place).
fn binary(ctx: &mut Ctx, dst: M, (op, x, y): (Binary, Value, Value)) -> R<M> {
    produce(ctx, dst, GraphOp::Binary { op, x, y })
}

fn unary(ctx: &mut Ctx, x: M, op: Unary) -> R<M> {
    let v = value(ctx, x)?;
    produce(ctx, x, GraphOp::Unary { op, x: v })
}

fn resize(ctx: &mut Ctx, x: Value, (h, w): (usize, usize), y: M) -> R<M> {
    produce(ctx, y, GraphOp::Resize { x, h, w })
}

/// Conv `conv` named `name` over `inputs`, times `factor`, tapped unless untapped.
fn conv_times(ctx: &mut Ctx, name: &Name, inputs: &[M], conv: Conv, factor: f32) -> R<M> {
    let mut values = [Value {
        stamp: 0,
        c: 0,
        h: 0,
        w: 0,
    }; super::MAX_INPUTS];
    let slots = values.get_mut(..inputs.len()).ok_or(Error::LAYOUT)?;
    for (slot, m) in slots.iter_mut().zip(inputs) {
        *slot = value(ctx, *m)?;
    }
    let y = F32::conv(ctx, name, inputs, conv.untapped())?;
    let op = GraphOp::Conv {
        name: name.as_str(),
        inputs: values.get(..inputs.len()).ok_or(Error::LAYOUT)?,
        cout: conv.cout,
        k: conv.k,
        stride: conv.stride,
        bias: conv.bias,
        norm: conv.norm.map(|(n, kind)| (n.as_str(), kind)),
        epsilon: ctx.file.norm_epsilon(),
        relu: conv.relu,
        factor,
    };
    let y = produce(ctx, y, op)?;
    if conv.tap {
        ctx.tap(name, y)?;
    }
    Ok(y)
}

/// Requant point `name` on `x`, written over `y` (`x` itself where the map is dead after).
fn point(ctx: &mut Ctx, name: &Name, x: M, y: M) -> R<M> {
    let v = value(ctx, x)?;
    let op = GraphOp::Point {
        name: name.as_str(),
        x: v,
    };
    produce(ctx, y, op)
}

impl Arith for Trace {
    type Feat = f32;
    type State = f32;
    type Disp = f32;
    /// Tagged with its stamp.
    type Pyramid = TaggedPyramid;
    /// The GRU level whose hidden point a state passes.
    type Scale = Name;
    type Gates = ();
    type Upsampling = ();
    type Logits = M;
    const GRANULE: usize = F32::GRANULE;

    fn load(ctx: &mut Ctx, pad: &Padding, _: Option<&Image>) -> R<M> {
        let [hp, wp] = pad.padded;
        let m = ctx.arena.alloc::<f32>(3, hp, wp)?;
        let norm = ctx.file.normalisation();
        let (scale, offset) = (norm.scale, norm.offset);
        let pad = *pad;
        produce(ctx, m, GraphOp::Input { pad, scale, offset })
    }

    fn write_outputs(
        ctx: &mut Ctx,
        pad: &Padding,
        disparity: Option<M>,
        logits: Option<M>,
        _: &mut Outputs,
    ) -> R<()> {
        let disparity = disparity.map(|d| value(ctx, d)).transpose()?;
        let logits = logits.map(|l| value(ctx, l)).transpose()?;
        let op = GraphOp::Outputs {
            disparity,
            logits,
            pad: *pad,
        };
        ctx.traced(&op, [0; 3]);
        Ok(())
    }

    fn check_norm(_: Norm) -> R<()> {
        Ok(())
    }

    fn check_feature_encoder() -> R<()> {
        Ok(())
    }

    fn conv(ctx: &mut Ctx, name: &Name, inputs: &[M], conv: Conv) -> R<M> {
        conv_times(ctx, name, inputs, conv, 1.0)
    }

    /// Written over x or y as in [`F32`] (the values need no computing).
    fn add(ctx: &mut Ctx, name: &Name, (x, y): (M, M), into_x: bool, relu: bool) -> R<M> {
        let (vx, vy) = (value(ctx, x)?, value(ctx, y)?);
        let dst = if into_x { x } else { y };
        let sum = binary(ctx, dst, (Binary::Add, vx, vy))?;
        let out = match relu {
            true => unary(ctx, sum, Unary::Relu)?,
            false => sum,
        };
        ctx.tap(name, out)?;
        Ok(out)
    }

    fn resize_rows(ctx: &mut Ctx, x: M, h: usize, w: usize, rows: Range<usize>) -> R<M> {
        let v = value(ctx, x)?;
        let y = F32::resize_rows(ctx, x, h, w, rows)?;
        resize(ctx, v, (h, w), y)
    }

    fn max_pool(ctx: &mut Ctx, x: M) -> R<M> {
        let v = value(ctx, x)?;
        let y = F32::max_pool(ctx, x)?;
        produce(ctx, y, GraphOp::MaxPool { x: v })
    }

    fn state_conv(ctx: &mut Ctx, name: &Name, inputs: &[M], cout: usize) -> R<M> {
        Self::conv(ctx, name, inputs, Conv::new(cout, 3))
    }

    fn tanh_state(ctx: &mut Ctx, h: M) -> R<()> {
        unary(ctx, h, Unary::Tanh).map(drop)
    }

    fn context_gates(ctx: &mut Ctx, mark: usize, c: M, zqr: &Name, cout: usize) -> R<M> {
        let c = ctx.arena.keep(mark, c)?;
        Self::state_conv(ctx, zqr, &[c], cout)
    }

    fn pyramid(ctx: &mut Ctx, fmap1: M, fmap2: M, cfg: &CorrConfig) -> R<TaggedPyramid> {
        let op = GraphOp::Pyramid {
            fmap1: value(ctx, fmap1)?,
            fmap2: value(ctx, fmap2)?,
            levels: cfg.levels,
        };
        let tag = ctx.traced(&op, [1, fmap1.h * fmap1.w, fmap1.w]);
        let inner = F32::pyramid(ctx, fmap1, fmap2, cfg)?;
        let cfg = *cfg;
        Ok(TaggedPyramid { inner, tag, cfg })
    }

    fn lookup(ctx: &mut Ctx, pyramid: &TaggedPyramid, flow: M) -> R<M> {
        let op = GraphOp::Lookup {
            pyramid: pyramid.tag,
            flow: value(ctx, flow)?,
            radius: pyramid.cfg.radius,
            levels: pyramid.cfg.levels,
        };
        let y = F32::lookup(ctx, &pyramid.inner, flow)?;
        produce(ctx, y, op)
    }

    fn add_delta(ctx: &mut Ctx, flow: M, delta: M) -> R<()> {
        let (vf, vd) = (value(ctx, flow)?, value(ctx, delta)?);
        F32::add_delta(ctx, flow, delta)?;
        binary(ctx, flow, (Binary::Add, vf, vd)).map(drop)
    }

    fn upsampling(_: &mut Ctx) -> R<()> {
        Ok(())
    }

    fn convex(_: &(), f: usize, nb: &[f32; 9], logits: &[f32; 9]) -> f32 {
        F32::convex(&(), f, nb, logits)
    }

    fn upsample(ctx: &mut Ctx, _: &(), (flow, mask): (M, M), f: usize) -> R<M> {
        let op = GraphOp::Convex {
            flow: value(ctx, flow)?,
            mask: value(ctx, mask)?,
            factor: f,
        };
        let d = F32::upsample(ctx, &(), (flow, mask), f)?;
        produce(ctx, d, op)
    }

    /// Point `stereo.flow`, on a map of its own (the field goes on).
    fn flow_features(ctx: &mut Ctx, flow: M) -> R<M> {
        let f8 = ctx.arena.alloc::<f32>(flow.c, flow.h, flow.w)?;
        point(ctx, &Name::from("stereo.flow"), flow, f8)
    }

    /// Point `<level>.hidden`, on a map of its own (the state goes on).
    fn state_features(ctx: &mut Ctx, level: &Name, h: M) -> R<(M, Name)> {
        let h8 = ctx.arena.alloc::<f32>(h.c, h.h, h.w)?;
        Ok((point(ctx, &level.join("hidden"), h, h8)?, *level))
    }

    fn resize_state(ctx: &mut Ctx, above: M, hw: (usize, usize), level: &Name) -> R<M> {
        let v = value(ctx, above)?;
        let y = F32::resize_state(ctx, above, hw, &())?;
        let y = resize(ctx, v, hw, y)?;
        point(ctx, &level.join("hidden"), y, y)
    }

    fn pool_state(ctx: &mut Ctx, level: &Name, finer: M) -> R<M> {
        let v = value(ctx, finer)?;
        let y = F32::pool_state(ctx, level, finer)?;
        let y = produce(ctx, y, GraphOp::AvgPool { x: v })?;
        point(ctx, &level.join("pool"), y, y)
    }

    fn gates(_: &mut Ctx) -> R<()> {
        Ok(())
    }

    fn activate(ctx: &mut Ctx, _: &(), g: M, context: M, act: Gate) -> R<()> {
        let (vg, vc) = (value(ctx, g)?, value(ctx, context)?);
        F32::activate(ctx, &(), g, context, act)?;
        let sum = binary(ctx, g, (Binary::Add, vg, vc))?;
        let op = match act {
            Gate::Sigmoid => Unary::Sigmoid,
            Gate::Tanh => Unary::Tanh,
        };
        unary(ctx, sum, op).map(drop)
    }

    fn reset(ctx: &mut Ctx, r: M, h: M, level: &Name) -> R<M> {
        let (vr, vh) = (value(ctx, r)?, value(ctx, h)?);
        let r = F32::reset(ctx, r, h, &())?;
        let r = binary(ctx, r, (Binary::Mul, vr, vh))?;
        point(ctx, &level.join("hidden"), r, r)
    }

    /// h + z·(q − h), in the core's order of operations.
    fn blend(ctx: &mut Ctx, q: M, h: M, z: M) -> R<()> {
        let (vq, vh, vz) = (value(ctx, q)?, value(ctx, h)?, value(ctx, z)?);
        F32::blend(ctx, q, h, z)?;
        let d = binary(ctx, q, (Binary::Sub, vq, vh))?;
        let vd = value(ctx, d)?;
        let d = binary(ctx, d, (Binary::Mul, vz, vd))?;
        let vd = value(ctx, d)?;
        binary(ctx, d, (Binary::Add, vh, vd)).map(drop)
    }

    fn flow_delta(ctx: &mut Ctx, name: &Name, y: M) -> R<M> {
        Self::conv(ctx, name, &[y], Conv::new(1, 3))
    }

    fn mask_logits(ctx: &mut Ctx, name: &Name, y: M, cout: usize) -> R<M> {
        let conv = Conv::new(cout, 1);
        conv_times(ctx, name, &[y], conv, super::f32::MASK_SCALE)
    }

    fn disparity_features(ctx: &mut Ctx, disparity: M, max: f32) -> R<M> {
        let x = value(ctx, disparity)?;
        let d = F32::disparity_features(ctx, disparity, max)?;
        let op = GraphOp::Constant {
            op: Binary::Div,
            x,
            k: max,
        };
        produce(ctx, d, op)
    }

    fn logits(_: &mut Ctx, _: &Name, logits: M) -> R<M> {
        Ok(logits)
    }
}
