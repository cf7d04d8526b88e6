//! The joint encoder in integers (twin of `net/encoder.rs`; one set of scales for both
//! images): stem and residual layers, the matching head (symmetric output), and per GRU level
//! the hidden head (Q3.12 → tanh table → Q0.15 state) and the context head (int8 with ReLU →
//! `zqr`, Q3.12 [cz | cr | cq]).

use crate::Error;
use crate::arena::Map;
use crate::config::Config;
use crate::int8::blocks::QCtx;

use crate::name::Name;

/// The left image's shared maps F1…F5 (`None` where the variant does not build the layer).
pub type Features = [Option<Map<i8>>; 5];

/// Runs the stem and layers 1..=`deepest`, keeping every layer's output.
pub fn backbone(
    ctx: &mut QCtx,
    cfg: &Config,
    prefix: &Name,
    image: Map<i8>,
    deepest: usize,
) -> Result<Features, Error> {
    const LAYERS: [&str; 5] = ["layer1", "layer2", "layer3", "layer4", "layer5"];
    let e = &cfg.encoder;
    let w = e.widths;
    let widths = [w[0], w[1], w[2], w[3], w[3]];
    let mut f: Features = [None; 5];
    let mut mark = ctx.arena.mark();
    let stem = prefix.join("stem");
    let mut x = ctx.conv_norm_relu(&stem, &[image], w[0], 7, cfg.layer_stride(0))?;
    for k in 1..=deepest.min(5) {
        let layer = prefix.join(LAYERS[k - 1]);
        let y = ctx.residual_layer(&layer, x, widths[k - 1], e.norm, cfg.layer_stride(k))?;
        x = ctx.arena.keep(mark, y)?;
        f[k - 1] = Some(x);
        mark = ctx.arena.mark();
    }
    Ok(f)
}

/// The right image's layer3 map alone.
pub fn right_layer3(
    ctx: &mut QCtx,
    cfg: &Config,
    prefix: &Name,
    image: Map<i8>,
) -> Result<Map<i8>, Error> {
    let mark = ctx.arena.mark();
    let f = backbone(ctx, cfg, prefix, image, 3)?;
    let f3 = f[2].ok_or(Error::Layout)?;
    ctx.arena.keep(mark, f3)
}

/// The matching-feature head on a layer3 map: a residual block and a 3×3 conv to D channels
/// (symmetric: its zero point is 0).
pub fn matching(
    ctx: &mut QCtx,
    cfg: &Config,
    prefix: &Name,
    f3: Map<i8>,
) -> Result<Map<i8>, Error> {
    let e = &cfg.encoder;
    let mark = ctx.arena.mark();
    let block = prefix.join("matching_block");
    let y = ctx.residual_block(&block, f3, e.widths[2], e.matching_norm, 1)?;
    let conv = prefix.join("matching_conv");
    let y = ctx.conv8(&conv, &[y], e.matching_channels, 3, 1, false)?;
    ctx.arena.keep(mark, y)
}

/// GRU level k's initial state (Q0.15) and gate context [cz | cr | cq] (Q3.12), from F(3 + k).
pub fn context_level(
    ctx: &mut QCtx,
    cfg: &Config,
    prefix: &Name,
    k: usize,
    x: Map<i8>,
) -> Result<(Map<i16>, Map<i16>), Error> {
    let hidden = cfg.update.hidden;
    let level = prefix.join("context").index(k);
    // RAFT's "08"/"16" heads are a residual block and a conv, the "32" head the conv alone.
    let block = |ctx: &mut QCtx, name: &Name| match k < 2 {
        true => ctx.residual_block(&name.join("block"), x, x.c, cfg.encoder.norm, 1),
        false => Ok(x),
    };
    let head = level.join("hidden");
    let mark = ctx.arena.mark();
    let y = block(ctx, &head)?;
    let h = ctx.conv12(&head.join("conv"), &[y], hidden, 3)?;
    let h = ctx.arena.keep(mark, h)?;
    let tanh = ctx.table("tables.tanh")?;
    ctx.arena.map(h, |v| tanh.apply(v))?;
    ctx.tap(&head, h)?;
    let mark = ctx.arena.mark();
    let head = level.join("context");
    let y = block(ctx, &head)?;
    let c = ctx.conv8(&head.join("conv"), &[y], hidden, 3, 1, true)?;
    let zqr = ctx.conv12(&level.join("zqr"), &[c], 3 * hidden, 3)?;
    let zqr = ctx.arena.keep(mark, zqr)?;
    Ok((h, zqr))
}
