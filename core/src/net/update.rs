//! RAFT-Stereo's multi-level GRU update operator (architecture §3; trainer `model/update.rs`):
//! the motion encoder, one convolutional GRU per level wired coarse → fine, the flow and mask
//! heads. The disparity field has one channel (the x-flow), as in the trainer.

use crate::Error;
use crate::arith::{Arith, Conv, Disp, Feat, Gate, State as StateMap};
use crate::config::Config;
use crate::name::Name;
use crate::net::blocks::Ctx;

/// Most GRU levels (the config allows 1–3).
pub const MAX_LEVELS: usize = 3;

/// The GRU states and their gate context ([cz | cr | cq], 3·hidden channels), finest first.
pub struct State<A: Arith> {
    pub hidden: [Option<StateMap<A>>; MAX_LEVELS],
    pub context: [Option<StateMap<A>>; MAX_LEVELS],
    pub levels: usize,
}

/// The update operator's weights live under this path.
fn prefix() -> Name {
    Name::from("stereo.update")
}

/// Level k's path `stereo.update.grus.<k>`.
fn level_name(k: usize) -> Name {
    prefix().join("grus").index(k)
}

/// A k×k conv with bias and ReLU, tapped.
fn conv_relu<A: Arith>(
    ctx: &mut Ctx,
    name: &Name,
    inputs: &[Feat<A>],
    cout: usize,
    k: usize,
) -> Result<Feat<A>, Error> {
    A::conv(ctx, name, inputs, Conv::new(cout, k).relu())
}

/// Motion features of the finest GRU: relu(fuse([c, f])) with c and f the correlation and
/// flow branches; the GRU reads them followed by the flow features.
fn motion<A: Arith>(
    ctx: &mut Ctx,
    cfg: &Config,
    corr: Feat<A>,
    flow: Feat<A>,
) -> Result<Feat<A>, Error> {
    let m = cfg.update.motion;
    let p = prefix().join("motion");
    let mark = ctx.arena.mark();
    let c = conv_relu::<A>(ctx, &p.join("corr1"), &[corr], m[0], 1)?;
    let c = conv_relu::<A>(ctx, &p.join("corr2"), &[c], m[1], 3)?;
    let f = conv_relu::<A>(ctx, &p.join("flow1"), &[flow], m[2], 7)?;
    let f = conv_relu::<A>(ctx, &p.join("flow2"), &[f], m[3], 3)?;
    let out = cfg.update.motion_channels() - 1;
    let fused = conv_relu::<A>(ctx, &p.join("fuse"), &[c, f], out, 3)?;
    ctx.arena.keep(mark, fused)
}

/// h ← h + z·(q − h), z, r = σ(conv([h, x]) + c_z|r), q = tanh(conv([r·h, x]) + cq), with x
/// the concatenation of `inputs` and `h8` the state as conv input; the new state is written
/// over `h`.
fn gru<A: Arith>(
    ctx: &mut Ctx,
    name: &Name,
    (h, h8, scale): (StateMap<A>, Feat<A>, A::Scale),
    context: StateMap<A>,
    inputs: &[Feat<A>],
) -> Result<(), Error> {
    let n = h.c;
    let mut hx = [h8; 4];
    let hx = hx.get_mut(..inputs.len() + 1).ok_or(Error::LAYOUT)?;
    for (d, &s) in hx.iter_mut().skip(1).zip(inputs) {
        *d = s;
    }
    let gates = A::gates(ctx)?;
    let mark = ctx.arena.mark();
    let gate = |ctx: &mut Ctx, conv: &str, hx: &[Feat<A>], i: usize, act: Gate| {
        let g = A::state_conv(ctx, &name.join(conv), hx, n)?;
        A::activate(ctx, &gates, g, context.channels(i * n, n)?, act)?;
        Ok::<_, Error>(g)
    };
    let z = gate(ctx, "convz", hx, 0, Gate::Sigmoid)?;
    let r = gate(ctx, "convr", hx, 1, Gate::Sigmoid)?;
    *hx.first_mut().ok_or(Error::LAYOUT)? = A::reset(ctx, r, h, &scale)?;
    let q = gate(ctx, "convq", hx, 2, Gate::Tanh)?;
    A::blend(ctx, q, h, z)?;
    ctx.arena.copy(q, h)?;
    ctx.tap(name, h)?;
    ctx.arena.release(mark);
    Ok(())
}

impl<A: Arith> State<A> {
    fn level(&self, k: usize) -> Result<(StateMap<A>, StateMap<A>), Error> {
        match (self.hidden.get(k), self.context.get(k)) {
            (Some(Some(h)), Some(Some(c))) => Ok((*h, *c)),
            _ => Err(Error::LAYOUT),
        }
    }

    /// Updates level k from `below` (the pooled state of level k − 1, or the motion features
    /// and flow features for level 0) and the state of level k + 1 resized to level k.
    fn step(&self, ctx: &mut Ctx, k: usize, below: &[Feat<A>]) -> Result<(), Error> {
        let (h, c) = self.level(k)?;
        let name = level_name(k);
        let mark = ctx.arena.mark();
        let (h8, scale) = A::state_features(ctx, &name, h)?;
        let mut inputs = [h8; 3];
        let mut n = 0;
        for (d, &s) in inputs.iter_mut().zip(below.iter().take(2)) {
            *d = s;
            n += 1;
        }
        if k + 1 < self.levels {
            let (above, _) = self.level(k + 1)?;
            *inputs.get_mut(n).ok_or(Error::LAYOUT)? =
                A::resize_state(ctx, above, (h.h, h.w), &scale)?;
            n += 1;
        }
        let inputs = inputs.get(..n).ok_or(Error::LAYOUT)?;
        gru::<A>(ctx, &name, (h, h8, scale), c, inputs)?;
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
            let pooled = A::pool_state(ctx, &level_name(k), finer)?;
            self.step(ctx, k, &[pooled])?;
            ctx.arena.release(mark);
        }
        Ok(())
    }

    /// One update call: every level coarse → fine, then Δflow [1, h, w] and, with `mask`, the
    /// convex-upsampling logits [9·f², h, w], in that order above the caller's mark.
    pub fn update(
        &self,
        ctx: &mut Ctx,
        cfg: &Config,
        corr: Feat<A>,
        flow: Disp<A>,
        mask: bool,
    ) -> Result<(Disp<A>, Option<Feat<A>>), Error> {
        self.refresh_coarse(ctx, self.levels - 1)?;
        let mark = ctx.arena.mark();
        let flow8 = A::flow_features(ctx, flow)?;
        let features = motion::<A>(ctx, cfg, corr, flow8)?;
        self.step(ctx, 0, &[features, flow8])?;
        ctx.arena.release(mark);
        let (h0, _) = self.level(0)?;
        let (h8, _) = A::state_features(ctx, &level_name(0), h0)?;
        // Each head: conv1 (ReLU) on the finest state, then its last conv `conv2`.
        let head = |ctx: &mut Ctx, name: &str| {
            let p = prefix().join(name);
            let conv1 = p.join("conv1");
            let y = conv_relu::<A>(ctx, &conv1, &[h8], cfg.update.head_hidden, 3)?;
            Ok::<_, Error>((p.join("conv2"), y))
        };
        let mark = ctx.arena.mark();
        let (conv2, y) = head(ctx, "flow_head")?;
        let delta = A::flow_delta(ctx, &conv2, y)?;
        let delta = ctx.arena.keep(mark, delta)?;
        let logits = match mask {
            true => {
                let f = cfg.factor();
                let mark = ctx.arena.mark();
                let (conv2, y) = head(ctx, "mask_head")?;
                let m = A::mask_logits(ctx, &conv2, y, 9 * f * f)?;
                Some(ctx.arena.keep(mark, m)?)
            }
            false => None,
        };
        Ok((delta, logits))
    }
}
