//! The multi-level GRU update operator in integers (twin of `net/update.rs`): the motion
//! encoder on the lookup and F8, the ConvGRU per level with its Q0.15 state, Q3.12 gates and
//! the σ/tanh tables, and the flow (Q16.16) and mask (int8 logits) heads.

use crate::Error;
use crate::arena::{Map, view};
use crate::config::Config;
use crate::int8::blocks::QCtx;
use crate::int8::ops::eltwise::{self, Point};
use crate::int8::ops::pool::sum_pool_3x3s2;
use crate::int8::ops::resize::bilinear;
use crate::int8::ops::table::Table;
use crate::name::Name;

pub use crate::net::update::MAX_LEVELS;

/// The GRU states (Q0.15) and their gate context ([cz | cr | cq], Q3.12), finest first.
pub struct State {
    pub hidden: [Option<Map<i16>>; MAX_LEVELS],
    pub context: [Option<Map<i16>>; MAX_LEVELS],
    pub levels: usize,
}

fn prefix() -> Name {
    Name::from("stereo.update")
}

/// Level k's path `stereo.update.grus.<k>`.
fn level_name(k: usize) -> Name {
    prefix().join("grus").index(k)
}

/// Motion features: fuse([corr2(corr1(corr)), flow2(flow1(F8))]), all with ReLU.
fn motion(ctx: &mut QCtx, cfg: &Config, corr: Map<i8>, flow8: Map<i8>) -> Result<Map<i8>, Error> {
    let m = cfg.update.motion;
    let p = prefix().join("motion");
    let mark = ctx.arena.mark();
    let c = ctx.conv8(&p.join("corr1"), &[corr], m[0], 1, 1, true)?;
    let c = ctx.conv8(&p.join("corr2"), &[c], m[1], 3, 1, true)?;
    let f = ctx.conv8(&p.join("flow1"), &[flow8], m[2], 7, 1, true)?;
    let f = ctx.conv8(&p.join("flow2"), &[f], m[3], 3, 1, true)?;
    let out = cfg.update.motion_channels() - 1;
    let fused = ctx.conv8(&p.join("fuse"), &[c, f], out, 3, 1, true)?;
    ctx.arena.keep(mark, fused)
}

/// σ or tanh of sat16(gate + context), in place on the gate.
fn activate(ctx: &mut QCtx, g: Map<i16>, context: Map<i16>, table: &Table) -> Result<(), Error> {
    ctx.arena
        .zip(g, context, |g, c| table.apply(eltwise::sat_add16(g, c)))
}

/// One ConvGRU step of level `name` over `inputs` x (int8, the level's scale): z, r from
/// [h8, x], q from [rh8, x], h' = sat16(h + rshr(z·(q − h), 15)) written over `h`.
fn gru(
    ctx: &mut QCtx,
    name: &Name,
    (h, h8, hidden): (Map<i16>, Map<i8>, Point),
    context: Map<i16>,
    inputs: &[Map<i8>],
) -> Result<(), Error> {
    let n = h.c;
    let mut hx = [h8; 4];
    let parts = inputs.len() + 1;
    if parts > hx.len() {
        return Err(Error::Layout);
    }
    hx[1..parts].copy_from_slice(inputs);
    let (sigmoid, tanh) = (ctx.table("tables.sigmoid")?, ctx.table("tables.tanh")?);
    let mark = ctx.arena.mark();
    let z = ctx.conv12(&name.join("convz"), &hx[..parts], n, 3)?;
    activate(ctx, z, context.channels(0, n)?, &sigmoid)?;
    let r = ctx.conv12(&name.join("convr"), &hx[..parts], n, 3)?;
    activate(ctx, r, context.channels(n, n)?, &sigmoid)?;
    // rh = rshr(r·h, 15), then the level's hidden point.
    ctx.arena.zip(r, h, eltwise::q15_mul)?;
    hx[0] = eltwise::point(&mut ctx.arena, &hidden, r)?;
    let q = ctx.conv12(&name.join("convq"), &hx[..parts], n, 3)?;
    activate(ctx, q, context.channels(2 * n, n)?, &tanh)?;
    if !ctx.arena.planning() {
        let (lo, qs) = ctx.arena.io(q)?;
        let (hs, zs) = (view(lo, h)?, view(lo, z)?);
        for ((q, &h), &z) in qs.iter_mut().zip(hs).zip(zs) {
            *q = eltwise::gru_blend(h, z, *q);
        }
    }
    ctx.arena.copy(q, h)?;
    ctx.tap(name, h)?;
    ctx.arena.release(mark);
    Ok(())
}

impl State {
    fn level(&self, k: usize) -> Result<(Map<i16>, Map<i16>), Error> {
        match (self.hidden.get(k), self.context.get(k)) {
            (Some(Some(h)), Some(Some(c))) => Ok((*h, *c)),
            _ => Err(Error::Layout),
        }
    }

    /// Level k's state as int8 through its point `grus.<k>.hidden`.
    fn hidden8(&self, ctx: &mut QCtx, k: usize) -> Result<(Map<i8>, Point), Error> {
        let (h, _) = self.level(k)?;
        let p = ctx.point(&level_name(k).join("hidden"), 1, 0)?;
        Ok((eltwise::point(&mut ctx.arena, &p, h)?, p))
    }

    /// Updates level k from `below` (pool8 of level k − 1, or the motion features and F8 for
    /// level 0) and, if level k + 1 exists, its state resized to level k (i16) through the
    /// hidden point.
    fn step(&self, ctx: &mut QCtx, k: usize, below: &[Map<i8>]) -> Result<(), Error> {
        let (h, c) = self.level(k)?;
        let mark = ctx.arena.mark();
        let (h8, hidden) = self.hidden8(ctx, k)?;
        let mut inputs = [h8; 3];
        let nb = below.len().min(2);
        inputs[..nb].copy_from_slice(&below[..nb]);
        let mut n = nb;
        if k + 1 < self.levels {
            let (above, _) = self.level(k + 1)?;
            let up = bilinear(&mut ctx.arena, above, h.h, h.w)?;
            inputs[n] = eltwise::point(&mut ctx.arena, &hidden, up)?;
            n += 1;
        }
        gru(ctx, &level_name(k), (h, h8, hidden), c, &inputs[..n])?;
        ctx.arena.release(mark);
        Ok(())
    }

    /// The slow-fast schedule's extra passes: the `n` coarsest levels (never level 0), coarse
    /// → fine, each from pool8 = point `grus.<k>.pool` on the window sums of level k − 1.
    pub fn refresh_coarse(&self, ctx: &mut QCtx, n: usize) -> Result<(), Error> {
        let first = self.levels.saturating_sub(n).max(1);
        for k in (first..self.levels).rev() {
            let (finer, _) = self.level(k - 1)?;
            let mark = ctx.arena.mark();
            let sums = sum_pool_3x3s2(&mut ctx.arena, finer)?;
            let pooled = ctx.requant_point(&level_name(k).join("pool"), sums)?;
            self.step(ctx, k, &[pooled])?;
            ctx.arena.release(mark);
        }
        Ok(())
    }

    /// One update call: every level coarse → fine, then ΔF [1, h, w] (Q16.16) and, with
    /// `mask`, the convex-upsampling logits [9·f², h, w] (int8), above the caller's mark.
    pub fn update(
        &self,
        ctx: &mut QCtx,
        cfg: &Config,
        corr: Map<i8>,
        flow: Map<i32>,
        mask: bool,
    ) -> Result<(Map<i32>, Option<Map<i8>>), Error> {
        self.refresh_coarse(ctx, self.levels - 1)?;
        let mark = ctx.arena.mark();
        let flow8 = ctx.requant_point(&Name::from("stereo.flow"), flow)?;
        let features = motion(ctx, cfg, corr, flow8)?;
        self.step(ctx, 0, &[features, flow8])?;
        ctx.arena.release(mark);
        let (h8, _) = self.hidden8(ctx, 0)?;
        let head_hidden = cfg.update.head_hidden;
        let head = |ctx: &mut QCtx, name: &str| -> Result<Map<i8>, Error> {
            let conv1 = prefix().join(name).join("conv1");
            ctx.conv8(&conv1, &[h8], head_hidden, 3, 1, true)
        };
        let mark = ctx.arena.mark();
        let y = head(ctx, "flow_head")?;
        let conv2 = prefix().join("flow_head").join("conv2");
        let delta = ctx.conv16(&conv2, &[y], 1, 3)?;
        let delta = ctx.arena.keep(mark, delta)?;
        let logits = match mask {
            true => {
                let f = cfg.factor();
                let mark = ctx.arena.mark();
                let y = head(ctx, "mask_head")?;
                let conv2 = prefix().join("mask_head").join("conv2");
                let m = ctx.conv8(&conv2, &[y], 9 * f * f, 1, 1, false)?;
                Some(ctx.arena.keep(mark, m)?)
            }
            false => None,
        };
        Ok((delta, logits))
    }
}
