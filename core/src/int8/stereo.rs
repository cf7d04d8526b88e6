//! The stereo branch's iterations in integers (twin of `net/stereo.rs`): F = 0 (Q16.16), per
//! iteration the lookup, the update and F = sat32(F + ΔF), then convex upsampling of the last
//! field.

use crate::Error;
use crate::arena::Map;
use crate::config::Config;
use crate::int8::blocks::QCtx;
use crate::int8::corr::Pyramid;

use crate::int8::update::State;
use crate::int8::upsample;
use crate::name::Name;
use crate::net::Stage;

/// Runs `cfg.update.test_iters` refinements; returns D (Q16.16) of the padded input above the
/// caller's mark.
pub fn iterate(
    ctx: &mut QCtx,
    cfg: &Config,
    pyramid: &Pyramid,
    state: &State,
) -> Result<Map<i32>, Error> {
    let (h, w) = state
        .hidden
        .first()
        .copied()
        .flatten()
        .map(|m| (m.h, m.w))
        .ok_or(Error::Layout)?;
    let exp = ctx.exp_table()?;
    let flow = ctx.arena.filled::<i32>(1, h, w, 0)?;
    let iters = cfg.update.test_iters;
    for i in 0..iters {
        let last = i + 1 == iters;
        let mark = ctx.arena.mark();
        let corr = pyramid.lookup(ctx, flow)?;
        if cfg.update.slow_fast {
            for n in 1..state.levels {
                state.refresh_coarse(ctx, n)?;
            }
        }
        let (delta, mask) = state.update(ctx, cfg, corr, flow, last)?;
        ctx.arena.zip(flow, delta, i32::saturating_add)?;
        ctx.tap(&Name::from("stereo.flow"), flow)?;
        match mask {
            Some(mask) => {
                ctx.stage(Stage::Upsample);
                let d = upsample::disparity(&mut ctx.arena, flow, mask, cfg.factor(), &exp)?;
                ctx.tap(&Name::from("stereo.upsample"), d)?;
                return ctx.arena.keep(mark, d);
            }
            None => ctx.arena.release(mark),
        }
    }
    Err(Error::Layout)
}
