//! The stereo branch (RAFT-Stereo; trainer `model/stereo.rs`): correlation pyramid, GRU
//! iterations from D0 = 0 and convex upsampling of the last field to positive disparity.

use crate::Error;
use crate::arith::{Arith, Disp};
use crate::config::Config;
use crate::name::Name;
use crate::net::Stage;
use crate::net::blocks::Ctx;
use crate::net::update::State;

/// Runs `cfg.update.test_iters` refinements and returns the full-resolution disparity of the
/// padded input, allocated above the caller's mark (the iteration temporaries are released).
pub fn iterate<A: Arith>(
    ctx: &mut Ctx,
    cfg: &Config,
    pyramid: &A::Pyramid,
    state: &State<A>,
) -> Result<Disp<A>, Error> {
    let (h, w) = state
        .hidden
        .first()
        .copied()
        .flatten()
        .map(|m| (m.h, m.w))
        .ok_or(Error::LAYOUT)?;
    let up = A::upsampling(ctx)?;
    let flow = ctx.arena.filled(1, h, w, A::Disp::default())?;
    let iters = cfg.update.test_iters;
    for i in 0..iters {
        let last = i + 1 == iters;
        let mark = ctx.arena.mark();
        let corr = A::lookup(ctx, pyramid, flow)?;
        ctx.tap(&Name::from("stereo.corr"), corr)?;
        if cfg.update.slow_fast {
            // RAFT-Stereo's real-time schedule: the coarse levels get extra passes.
            for n in 1..state.levels {
                state.refresh_coarse(ctx, n)?;
            }
        }
        let (delta, mask) = state.update(ctx, cfg, corr, flow, last)?;
        A::add_delta(ctx, flow, delta)?;
        ctx.tap(&Name::from("stereo.flow"), flow)?;
        match mask {
            Some(mask) => {
                ctx.stage(Stage::Upsample);
                let d = A::upsample(ctx, &up, (flow, mask), cfg.factor())?;
                ctx.tap(&Name::from("stereo.upsample"), d)?;
                return ctx.arena.keep(mark, d);
            }
            None => ctx.arena.release(mark),
        }
    }
    Err(Error::LAYOUT)
}
