//! The stereo branch (RAFT-Stereo; trainer `model/stereo.rs`): correlation pyramid, GRU
//! iterations from D0 = 0 and convex upsampling of the last field to positive disparity.

use crate::Error;
use crate::arena::Map;
use crate::config::Config;
use crate::name::Name;
use crate::net::Stage;
use crate::net::blocks::Ctx;
use crate::net::corr::Pyramid;
use crate::net::update::State;
use crate::net::upsample;

/// Runs `cfg.update.test_iters` refinements and returns the full-resolution disparity of the
/// padded input, allocated above the caller's mark (the iteration temporaries are released).
pub fn iterate(
    ctx: &mut Ctx,
    cfg: &Config,
    pyramid: &Pyramid,
    state: &State,
) -> Result<Map<f32>, Error> {
    let (h, w) = state
        .hidden
        .first()
        .copied()
        .flatten()
        .map(|m| (m.h, m.w))
        .ok_or(Error::Layout)?;
    let flow = ctx.arena.filled(1, h, w, 0.0)?;
    let iters = cfg.update.test_iters;
    for i in 0..iters {
        let last = i + 1 == iters;
        let mark = ctx.arena.mark();
        let corr = pyramid.lookup(ctx, flow)?;
        ctx.tap(&Name::from("stereo.corr"), corr)?;
        if cfg.update.slow_fast {
            // RAFT-Stereo's real-time schedule: the coarse levels get extra passes.
            for n in 1..state.levels {
                state.refresh_coarse(ctx, n)?;
            }
        }
        let (delta, mask) = state.update(ctx, cfg, corr, flow, last)?;
        ctx.arena.zip(flow, delta, |f, d| f + d)?;
        ctx.tap(&Name::from("stereo.flow"), flow)?;
        match mask {
            Some(mask) => {
                ctx.stage(Stage::Upsample);
                let d = upsample::disparity(ctx, flow, mask, cfg.factor())?;
                ctx.tap(&Name::from("stereo.upsample"), d)?;
                return ctx.arena.keep(mark, d);
            }
            None => ctx.arena.release(mark),
        }
    }
    Err(Error::Layout)
}
