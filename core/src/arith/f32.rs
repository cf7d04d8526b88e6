//! The float arithmetic: the trainer's operators in f32 over the kernels in [`crate::ops`],
//! every conv read by the trainer's paths (`.weight`, `.bias`) and followed by its norm layer
//! as the trainer computes it (batch norm with stored statistics, or instance norm).

use super::{Arith, Conv, Gate, R};
use crate::arena::Map;
use crate::config::{CorrConfig, Norm};
use crate::name::Name;
use crate::net::Outputs;
use crate::net::blocks::Ctx;
use crate::net::input::{Image, Padding};
use crate::ops::act::{relu, sigmoid, tanh};
use crate::ops::conv::conv2d;
use crate::ops::corr::{self, Pyramid};
use crate::ops::norm::{BatchNorm, batch_norm, instance_norm};
use crate::ops::pool::{avg_pool_3x3s2, max_pool_3x3s2};
use crate::ops::resize::{bilinear, bilinear_rows};
use crate::ops::{io, upsample};
use core::ops::Range;

/// The f32 network (f32 and f16 weight files).
#[derive(Debug, Clone, Copy)]
pub struct F32;

type M = Map<f32>;

/// RAFT's mask scale "to balance gradients" (architecture §3.4).
pub(super) const MASK_SCALE: f32 = 0.25;

/// The trainer's `NormLayer` `name` in place on `x`.
fn norm(ctx: &mut Ctx, name: &Name, norm: Norm, x: M) -> R<()> {
    match norm {
        Norm::Batch => {
            let bn = name.join("batch");
            let c = [x.c];
            let gamma = ctx.tensor(&bn.join("gamma"), &c)?;
            let beta = ctx.tensor(&bn.join("beta"), &c)?;
            let mean = ctx.tensor(&bn.join("running_mean"), &c)?;
            let var = ctx.tensor(&bn.join("running_var"), &c)?;
            let bn = BatchNorm {
                gamma: &gamma,
                beta: &beta,
                mean: &mean,
                var: &var,
                epsilon: ctx.file.norm_epsilon(),
            };
            batch_norm(&mut ctx.arena, x, &bn)
        }
        Norm::Instance => instance_norm(&mut ctx.arena, x, ctx.file.norm_epsilon()),
        Norm::None => Ok(()),
    }
}

impl Arith for F32 {
    type Feat = f32;
    type State = f32;
    type Disp = f32;
    type Pyramid = Pyramid;
    type Scale = ();
    type Gates = ();
    type Upsampling = ();
    type Logits = M;
    const GRANULE: usize = size_of::<f32>();

    fn load(ctx: &mut Ctx, pad: &Padding, image: Option<&Image>) -> R<M> {
        io::load(&mut ctx.arena, pad, image, ctx.file.normalisation())
    }

    fn write_outputs(
        ctx: &mut Ctx,
        pad: &Padding,
        disparity: Option<M>,
        logits: Option<M>,
        out: &mut Outputs,
    ) -> R<()> {
        io::write_outputs(&ctx.arena, pad, disparity, logits, out)
    }

    fn check_norm(_: Norm) -> R<()> {
        Ok(())
    }

    fn check_feature_encoder() -> R<()> {
        Ok(())
    }

    /// `.weight` [cout, Σc, k, k] and `.bias` [cout] (with a bias), then the norm, ReLU, tap.
    fn conv(ctx: &mut Ctx, name: &Name, inputs: &[M], conv: Conv) -> R<M> {
        let cin = inputs.iter().map(|m| m.c).sum();
        let (cout, k) = (conv.cout, conv.k);
        let weight = ctx.tensor(&name.join("weight"), &[cout, cin, k, k])?;
        let b = match conv.bias {
            true => Some(ctx.tensor(&name.join("bias"), &[cout])?),
            false => None,
        };
        let y = conv2d(&mut ctx.arena, inputs, &weight, b.as_ref(), conv.stride)?;
        if let Some((n, kind)) = conv.norm {
            norm(ctx, n, kind, y)?;
        }
        if conv.relu {
            ctx.arena.map(y, relu)?;
        }
        if conv.tap {
            ctx.tap(name, y)?;
        }
        Ok(y)
    }

    fn add(ctx: &mut Ctx, name: &Name, (x, y): (M, M), into_x: bool, relu_: bool) -> R<M> {
        // Addition is commutative in IEEE arithmetic, so the operand order is free.
        let (dst, src) = if into_x { (x, y) } else { (y, x) };
        match relu_ {
            true => ctx.arena.zip(dst, src, |d, s| relu(s + d))?,
            false => ctx.arena.zip(dst, src, |d, s| d + s)?,
        }
        ctx.tap(name, dst)?;
        Ok(dst)
    }

    fn resize_rows(ctx: &mut Ctx, x: M, h: usize, w: usize, rows: Range<usize>) -> R<M> {
        bilinear_rows(&mut ctx.arena, x, h, w, rows)
    }

    fn max_pool(ctx: &mut Ctx, x: M) -> R<M> {
        max_pool_3x3s2(&mut ctx.arena, x)
    }

    fn state_conv(ctx: &mut Ctx, name: &Name, inputs: &[M], cout: usize) -> R<M> {
        Self::conv(ctx, name, inputs, Conv::new(cout, 3))
    }

    fn tanh_state(ctx: &mut Ctx, h: M) -> R<()> {
        ctx.arena.map(h, tanh)
    }

    fn context_gates(ctx: &mut Ctx, mark: usize, c: M, zqr: &Name, cout: usize) -> R<M> {
        let c = ctx.arena.keep(mark, c)?;
        Self::state_conv(ctx, zqr, &[c], cout)
    }

    fn pyramid(ctx: &mut Ctx, fmap1: M, fmap2: M, cfg: &CorrConfig) -> R<Pyramid> {
        corr::pyramid(&mut ctx.arena, fmap1, fmap2, cfg)
    }

    fn lookup(ctx: &mut Ctx, pyramid: &Pyramid, flow: M) -> R<M> {
        pyramid.lookup(&mut ctx.arena, flow)
    }

    fn add_delta(ctx: &mut Ctx, flow: M, delta: M) -> R<()> {
        ctx.arena.zip(flow, delta, |f, d| f + d)
    }

    fn upsampling(_: &mut Ctx) -> R<()> {
        Ok(())
    }

    fn convex(_: &(), f: usize, nb: &[f32; 9], logits: &[f32; 9]) -> f32 {
        upsample::convex(f, nb, logits)
    }

    fn flow_features(_: &mut Ctx, flow: M) -> R<M> {
        Ok(flow)
    }

    fn state_features(_: &mut Ctx, _: &Name, h: M) -> R<(M, ())> {
        Ok((h, ()))
    }

    fn resize_state(ctx: &mut Ctx, above: M, (h, w): (usize, usize), _: &()) -> R<M> {
        bilinear(&mut ctx.arena, above, h, w)
    }

    fn pool_state(ctx: &mut Ctx, _: &Name, finer: M) -> R<M> {
        avg_pool_3x3s2(&mut ctx.arena, finer)
    }

    fn gates(_: &mut Ctx) -> R<()> {
        Ok(())
    }

    fn activate(ctx: &mut Ctx, _: &(), g: M, context: M, act: Gate) -> R<()> {
        ctx.arena.zip(g, context, |g, c| g + c)?;
        match act {
            Gate::Sigmoid => ctx.arena.map(g, sigmoid),
            Gate::Tanh => ctx.arena.map(g, tanh),
        }
    }

    fn reset(ctx: &mut Ctx, r: M, h: M, _: &()) -> R<M> {
        ctx.arena.zip(r, h, |r, h| r * h)?;
        Ok(r)
    }

    fn blend(ctx: &mut Ctx, q: M, h: M, z: M) -> R<()> {
        ctx.arena.zip(q, h, |q, h| q - h)?;
        ctx.arena.zip(q, z, |d, z| z * d)?;
        ctx.arena.zip(q, h, |d, h| h + d)
    }

    fn flow_delta(ctx: &mut Ctx, name: &Name, y: M) -> R<M> {
        Self::conv(ctx, name, &[y], Conv::new(1, 3))
    }

    fn mask_logits(ctx: &mut Ctx, name: &Name, y: M, cout: usize) -> R<M> {
        let m = Self::conv(ctx, name, &[y], Conv::new(cout, 1).untapped())?;
        ctx.arena.map(m, |v| v * MASK_SCALE)?;
        ctx.tap(name, m)?;
        Ok(m)
    }

    fn disparity_features(ctx: &mut Ctx, disparity: M, max: f32) -> R<M> {
        let d = ctx.arena.alloc::<f32>(1, disparity.h, disparity.w)?;
        ctx.arena.copy(disparity, d)?;
        ctx.arena.map(d, |v| v / max)?;
        Ok(d)
    }

    fn logits(_: &mut Ctx, _: &Name, logits: M) -> R<M> {
        Ok(logits)
    }
}
