//! RAFT-Stereo's multi-level GRU update operator (architecture §3; trainer `model/update.rs`):
//! the motion encoder, one convolutional GRU per level wired coarse → fine, the flow and mask
//! heads. The disparity field has one channel (the x-flow), as in the trainer.

use crate::Error;
use crate::arena::Map;
use crate::config::Config;
use crate::name::Name;
use crate::net::blocks::Ctx;
use crate::ops::act::{sigmoid, tanh};
use crate::ops::pool::avg_pool_3x3s2;
use crate::ops::resize::bilinear;

/// RAFT's mask scale "to balance gradients" (architecture §3.4).
const MASK_SCALE: f32 = 0.25;

/// Most GRU levels (the config allows 1–3).
pub const MAX_LEVELS: usize = 3;

/// The GRU states and their gate context ([cz | cr | cq], 3·hidden channels), finest first.
pub struct State {
    pub hidden: [Option<Map<f32>>; MAX_LEVELS],
    pub context: [Option<Map<f32>>; MAX_LEVELS],
    pub levels: usize,
}

/// The update operator's weights live under this path.
fn prefix() -> Name {
    Name::from("stereo.update")
}

/// Motion features of the finest GRU: relu(fuse([c, f])) with c and f the correlation and
/// flow branches; the GRU reads them followed by the raw flow.
fn motion(ctx: &mut Ctx, cfg: &Config, corr: Map<f32>, flow: Map<f32>) -> Result<Map<f32>, Error> {
    let m = cfg.update.motion;
    let p = prefix().join("motion");
    let mark = ctx.arena.mark();
    let c = conv_relu(ctx, &p.join("corr1"), &[corr], m[0], 1)?;
    let c = conv_relu(ctx, &p.join("corr2"), &[c], m[1], 3)?;
    let f = conv_relu(ctx, &p.join("flow1"), &[flow], m[2], 7)?;
    let f = conv_relu(ctx, &p.join("flow2"), &[f], m[3], 3)?;
    let out = cfg.update.motion_channels() - 1;
    let fused = conv_relu(ctx, &p.join("fuse"), &[c, f], out, 3)?;
    ctx.arena.keep(mark, fused)
}

/// A k×k conv with bias and ReLU, tapped.
fn conv_relu(
    ctx: &mut Ctx,
    name: &Name,
    inputs: &[Map<f32>],
    cout: usize,
    k: usize,
) -> Result<Map<f32>, Error> {
    let y = ctx.conv(name, inputs, cout, k, 1, true)?;
    ctx.relu(y)?;
    ctx.tap(name, y)?;
    Ok(y)
}

/// h ← h + z·(q − h), z, r = σ(conv([h, x]) + c_z|r), q = tanh(conv([r·h, x]) + cq), with x
/// the concatenation of `inputs`; the new state is written over `h`.
fn gru(
    ctx: &mut Ctx,
    name: &Name,
    h: Map<f32>,
    context: Map<f32>,
    inputs: &[Map<f32>],
) -> Result<(), Error> {
    let n = h.c;
    let mut hx = [h; 4];
    let parts = inputs.len() + 1;
    if parts > hx.len() {
        return Err(Error::Layout);
    }
    hx[1..parts].copy_from_slice(inputs);
    let mark = ctx.arena.mark();
    let gate = |ctx: &mut Ctx, conv: &str, hx: &[Map<f32>], i: usize, f: fn(f32) -> f32| {
        let conv = name.join(conv);
        let g = ctx.conv(&conv, hx, n, 3, 1, true)?;
        ctx.tap(&conv, g)?;
        ctx.arena
            .zip(g, context.channels(i * n, n)?, |g, c| g + c)?;
        ctx.arena.map(g, f)?;
        Ok::<Map<f32>, Error>(g)
    };
    let z = gate(ctx, "convz", &hx[..parts], 0, sigmoid)?;
    let r = gate(ctx, "convr", &hx[..parts], 1, sigmoid)?;
    ctx.arena.zip(r, h, |r, h| r * h)?;
    hx[0] = r;
    let q = gate(ctx, "convq", &hx[..parts], 2, tanh)?;
    ctx.arena.zip(q, h, |q, h| q - h)?;
    ctx.arena.zip(q, z, |d, z| z * d)?;
    ctx.arena.zip(q, h, |d, h| h + d)?;
    ctx.arena.copy(q, h)?;
    ctx.tap(name, h)?;
    ctx.arena.release(mark);
    Ok(())
}

impl State {
    fn level(&self, k: usize) -> Result<(Map<f32>, Map<f32>), Error> {
        match (self.hidden.get(k), self.context.get(k)) {
            (Some(Some(h)), Some(Some(c))) => Ok((*h, *c)),
            _ => Err(Error::Layout),
        }
    }

    /// Updates level k from `below` (the pooled state of level k − 1, or the motion features
    /// and flow for level 0) and the state of level k + 1 resized to level k.
    fn step(&self, ctx: &mut Ctx, k: usize, below: &[Map<f32>]) -> Result<(), Error> {
        let (h, c) = self.level(k)?;
        let mark = ctx.arena.mark();
        let mut inputs = [h; 3];
        inputs[..below.len().min(2)].copy_from_slice(&below[..below.len().min(2)]);
        let mut n = below.len().min(2);
        if k + 1 < self.levels {
            let (above, _) = self.level(k + 1)?;
            inputs[n] = bilinear(&mut ctx.arena, above, h.h, h.w)?;
            n += 1;
        }
        let name = prefix().join("grus").index(k);
        gru(ctx, &name, h, c, &inputs[..n])?;
        ctx.arena.release(mark);
        Ok(())
    }

    /// The slow-fast schedule's extra passes: the `n` coarsest levels (never level 0),
    /// coarse → fine, each from the pooled state of the level below.
    pub fn refresh_coarse(&self, ctx: &mut Ctx, n: usize) -> Result<(), Error> {
        let first = self.levels.saturating_sub(n).max(1);
        for k in (first..self.levels).rev() {
            let (finer, _) = self.level(k - 1)?;
            let mark = ctx.arena.mark();
            let pooled = avg_pool_3x3s2(&mut ctx.arena, finer)?;
            self.step(ctx, k, &[pooled])?;
            ctx.arena.release(mark);
        }
        Ok(())
    }

    /// One update call: every level coarse → fine, then Δflow [1, h, w] and, with `mask`, the
    /// convex-upsampling logits [9·f², h, w] (× 0.25) — in that order above the caller's mark.
    pub fn update(
        &self,
        ctx: &mut Ctx,
        cfg: &Config,
        corr: Map<f32>,
        flow: Map<f32>,
        mask: bool,
    ) -> Result<(Map<f32>, Option<Map<f32>>), Error> {
        self.refresh_coarse(ctx, self.levels - 1)?;
        let mark = ctx.arena.mark();
        let features = motion(ctx, cfg, corr, flow)?;
        self.step(ctx, 0, &[features, flow])?;
        ctx.arena.release(mark);
        let (h0, _) = self.level(0)?;
        let head = |ctx: &mut Ctx, name: &str, out: usize, k2: usize| {
            let p = prefix().join(name);
            let mark = ctx.arena.mark();
            let y = conv_relu(ctx, &p.join("conv1"), &[h0], cfg.update.head_hidden, 3)?;
            let conv2 = p.join("conv2");
            let y = ctx.conv(&conv2, &[y], out, k2, 1, true)?;
            if name == "mask_head" {
                ctx.arena.map(y, |v| v * MASK_SCALE)?;
            }
            ctx.tap(&conv2, y)?;
            ctx.arena.keep(mark, y)
        };
        let delta = head(ctx, "flow_head", 1, 3)?;
        let logits = match mask {
            true => {
                let f = cfg.factor();
                Some(head(ctx, "mask_head", 9 * f * f, 1)?)
            }
            false => None,
        };
        Ok((delta, logits))
    }
}
