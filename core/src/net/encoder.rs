//! The joint encoder (architecture §1; trainer `model/encoder.rs`): one residual CNN shared by
//! both images. The core runs it per image: the left image through every layer the variant
//! needs (its maps F1…F5 feed the context heads and the FFA taps), the right image through
//! layer3 only (the matching features).

use crate::Error;
use crate::arena::Map;
use crate::config::Config;
use crate::name::Name;
use crate::net::blocks::Ctx;
use crate::ops::act::tanh;

/// The left image's shared maps F1…F5 (`None` where the variant does not build the layer).
pub type Features = [Option<Map<f32>>; 5];

/// Runs the stem and layers 1..=`deepest`, keeping every layer's output (F1, F2, …); the
/// stem's output is overwritten by F1.
pub fn backbone(
    ctx: &mut Ctx,
    cfg: &Config,
    prefix: &Name,
    image: Map<f32>,
    deepest: usize,
) -> Result<Features, Error> {
    const LAYERS: [&str; 5] = ["layer1", "layer2", "layer3", "layer4", "layer5"];
    let e = &cfg.encoder;
    let w = e.widths;
    let widths = [w[0], w[1], w[2], w[3], w[3]];
    let mut f: Features = [None; 5];
    let mut mark = ctx.arena.mark();
    let mut x = ctx.conv_norm_relu(
        &prefix.join("stem"),
        &[image],
        w[0],
        7,
        cfg.layer_stride(0),
        e.norm,
    )?;
    for k in 1..=deepest.min(5) {
        let y = ctx.residual_layer(
            &prefix.join(LAYERS[k - 1]),
            x,
            widths[k - 1],
            e.norm,
            cfg.layer_stride(k),
        )?;
        x = ctx.arena.keep(mark, y)?;
        f[k - 1] = Some(x);
        mark = ctx.arena.mark();
    }
    Ok(f)
}

/// The deepest shared map the variant builds (layer5 only with three GRU levels).
pub fn deepest_layer(cfg: &Config) -> usize {
    (1..=5).rev().find(|&k| cfg.has_layer(k)).unwrap_or(3)
}

/// The right image's layer3 map alone: the temporaries below it are released.
pub fn right_layer3(
    ctx: &mut Ctx,
    cfg: &Config,
    prefix: &Name,
    image: Map<f32>,
) -> Result<Map<f32>, Error> {
    let mark = ctx.arena.mark();
    let f = backbone(ctx, cfg, prefix, image, 3)?;
    let f3 = f[2].ok_or(Error::Layout)?;
    ctx.arena.keep(mark, f3)
}

/// The matching-feature head on a layer3 map: a residual block of the matching norm and a
/// 3×3 conv to the correlation's D channels.
pub fn matching(
    ctx: &mut Ctx,
    cfg: &Config,
    prefix: &Name,
    f3: Map<f32>,
) -> Result<Map<f32>, Error> {
    let e = &cfg.encoder;
    let mark = ctx.arena.mark();
    let y = ctx.residual_block(
        &prefix.join("matching_block"),
        f3,
        e.widths[2],
        e.matching_norm,
        1,
    )?;
    let conv = prefix.join("matching_conv");
    let y = ctx.conv(&conv, &[y], e.matching_channels, 3, 1, true)?;
    ctx.tap(&conv, y)?;
    ctx.arena.keep(mark, y)
}

/// GRU level k's initial state tanh(hidden head) and gate context [cz | cr | cq] (one map of
/// 3·hidden channels), from F(3 + k).
pub fn context_level(
    ctx: &mut Ctx,
    cfg: &Config,
    prefix: &Name,
    k: usize,
    x: Map<f32>,
) -> Result<(Map<f32>, Map<f32>), Error> {
    let hidden = cfg.update.hidden;
    let level = prefix.join("context").index(k);
    // RAFT's "08"/"16" heads are a residual block and a conv, the "32" head the conv alone.
    let head = |ctx: &mut Ctx, name: &Name, relu: bool| -> Result<Map<f32>, Error> {
        let mark = ctx.arena.mark();
        let y = if k < 2 {
            ctx.residual_block(&name.join("block"), x, x.c, cfg.encoder.norm, 1)?
        } else {
            x
        };
        let conv = name.join("conv");
        let y = ctx.conv(&conv, &[y], hidden, 3, 1, true)?;
        if relu {
            ctx.relu(y)?;
        }
        ctx.tap(&conv, y)?;
        ctx.arena.keep(mark, y)
    };
    let hidden_head = level.join("hidden");
    let h = head(ctx, &hidden_head, false)?;
    ctx.arena.map(h, tanh)?;
    ctx.tap(&hidden_head, h)?;
    let mark = ctx.arena.mark();
    let c = head(ctx, &level.join("context"), true)?;
    let zqr_name = level.join("zqr");
    let zqr = ctx.conv(&zqr_name, &[c], 3 * hidden, 3, 1, true)?;
    ctx.tap(&zqr_name, zqr)?;
    let zqr = ctx.arena.keep(mark, zqr)?;
    Ok((h, zqr))
}
