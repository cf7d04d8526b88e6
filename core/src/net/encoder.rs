//! The joint encoder (architecture §1; trainer `model/encoder.rs`): one residual CNN shared by
//! both images (and, in int8, one set of scales). The core runs it per image: the left image
//! through every layer the variant needs (its maps F1…F5 feed the context heads and the FFA
//! taps), the right image through layer3 only (the matching features). With RAFT-Stereo's
//! separate feature encoder (`encoder.shared_backbone` false) the left image alone goes
//! through it, and the matching features of both come from [`feature_encoder`].

use crate::Error;
use crate::arith::{Arith, Conv, Feat, State};
use crate::config::{Config, Norm};
use crate::name::Name;
use crate::net::blocks::{Ctx, conv_norm_relu, residual_block};

/// The left image's shared maps F1…F5 (`None` where the variant does not build the layer).
pub type Features<A> = [Option<Feat<A>>; 5];

/// Runs the stem and layers 1..=`deepest` (two residual blocks `layerK.0`, `layerK.1` each,
/// the first with the layer's stride) with `norm`, keeping every layer's output (F1, F2, …);
/// the stem's output is overwritten by F1.
pub fn backbone<A: Arith>(
    ctx: &mut Ctx,
    cfg: &Config,
    prefix: &Name,
    image: Feat<A>,
    (deepest, norm): (usize, Norm),
) -> Result<Features<A>, Error> {
    const LAYERS: [&str; 5] = ["layer1", "layer2", "layer3", "layer4", "layer5"];
    let w = cfg.encoder.widths;
    let widths = [w[0], w[1], w[2], w[3], w[3]];
    let mut f: Features<A> = [None; 5];
    let mut mark = ctx.arena.mark();
    let stem = prefix.join("stem");
    let mut x = conv_norm_relu::<A>(ctx, &stem, &[image], (w[0], 7, cfg.layer_stride(0)), norm)?;
    let layers = LAYERS.iter().zip(widths).zip(f.iter_mut());
    for (k, ((layer, width), out)) in (1..=deepest.min(5)).zip(layers) {
        let layer = prefix.join(layer);
        let shape = (width, cfg.layer_stride(k));
        let y = residual_block::<A>(ctx, &layer.index(0), x, shape, norm)?;
        let y = residual_block::<A>(ctx, &layer.index(1), y, (width, 1), norm)?;
        x = ctx.arena.keep(mark, y)?;
        *out = Some(x);
        mark = ctx.arena.mark();
    }
    Ok(f)
}

/// The deepest shared map the variant builds (layer5 only with three GRU levels).
pub fn deepest_layer(cfg: &Config) -> usize {
    (1..=5).rev().find(|&k| cfg.has_layer(k)).unwrap_or(3)
}

/// The right image's layer3 map alone: the temporaries below it are released.
pub fn right_layer3<A: Arith>(
    ctx: &mut Ctx,
    cfg: &Config,
    prefix: &Name,
    image: Feat<A>,
) -> Result<Feat<A>, Error> {
    let mark = ctx.arena.mark();
    let f = backbone::<A>(ctx, cfg, prefix, image, (3, cfg.encoder.norm))?;
    let f3 = f[2].ok_or(Error::LAYOUT)?;
    ctx.arena.keep(mark, f3)
}

/// RAFT-Stereo's separate feature encoder (`fnet`) on one image: stem and layers 1–3 in the
/// matching norm, then a 1×1 conv (`feature.head`) to the correlation's D channels; only
/// its output is kept.
pub fn feature_encoder<A: Arith>(
    ctx: &mut Ctx,
    cfg: &Config,
    prefix: &Name,
    image: Feat<A>,
) -> Result<Feat<A>, Error> {
    A::check_feature_encoder()?;
    let e = &cfg.encoder;
    let prefix = prefix.join("feature");
    let mark = ctx.arena.mark();
    let f = backbone::<A>(ctx, cfg, &prefix, image, (3, e.matching_norm))?;
    let f3 = f[2].ok_or(Error::LAYOUT)?;
    let conv = Conv::new(e.matching_channels, 1);
    let y = A::conv(ctx, &prefix.join("head"), &[f3], conv)?;
    ctx.arena.keep(mark, y)
}

/// The matching-feature head on a layer3 map: a residual block of the matching norm and a
/// 3×3 conv to the correlation's D channels (int8: symmetric, its zero point is 0).
pub fn matching<A: Arith>(
    ctx: &mut Ctx,
    cfg: &Config,
    prefix: &Name,
    f3: Feat<A>,
) -> Result<Feat<A>, Error> {
    let e = &cfg.encoder;
    let mark = ctx.arena.mark();
    let block = prefix.join("matching_block");
    let y = residual_block::<A>(ctx, &block, f3, (e.widths[2], 1), e.matching_norm)?;
    let conv = Conv::new(e.matching_channels, 3);
    let y = A::conv(ctx, &prefix.join("matching_conv"), &[y], conv)?;
    ctx.arena.keep(mark, y)
}

/// GRU level k's initial state tanh(hidden head) and gate context [cz | cr | cq] (one map of
/// 3·hidden channels), from F(3 + k).
pub fn context_level<A: Arith>(
    ctx: &mut Ctx,
    cfg: &Config,
    prefix: &Name,
    k: usize,
    x: Feat<A>,
) -> Result<(State<A>, State<A>), Error> {
    let hidden = cfg.update.hidden;
    let level = prefix.join("context").index(k);
    // RAFT's "08"/"16" heads are a residual block and a conv, the "32" head the conv alone.
    let block = |ctx: &mut Ctx, name: &Name| match k < 2 {
        true => residual_block::<A>(ctx, &name.join("block"), x, (x.c, 1), cfg.encoder.norm),
        false => Ok(x),
    };
    let head = level.join("hidden");
    let mark = ctx.arena.mark();
    let y = block(ctx, &head)?;
    let h = A::state_conv(ctx, &head.join("conv"), &[y], hidden)?;
    let h = ctx.arena.keep(mark, h)?;
    A::tanh_state(ctx, h)?;
    ctx.tap(&head, h)?;
    let mark = ctx.arena.mark();
    let head = level.join("context");
    let y = block(ctx, &head)?;
    let c = A::conv(ctx, &head.join("conv"), &[y], Conv::new(hidden, 3).relu())?;
    let zqr = A::context_gates(ctx, mark, c, &level.join("zqr"), 3 * hidden)?;
    let zqr = ctx.arena.keep(mark, zqr)?;
    Ok((h, zqr))
}
