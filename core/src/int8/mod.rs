//! The integer network (docs/int8-scheme.md, scheme `s3m-int8/1`): the f32 network's order and
//! wiring (`net/`), every step in integers from the integers of an int8 weight file: i8 maps
//! with zero points, Q3.12/Q0.15 GRU gates and states, a Q16.16 disparity field, tables for
//! σ, tanh and exp, and one rounding rule per operator. No float is computed before the
//! outputs are written (disparity q/2^16, logits q − z).
//!
//! One module per concept, as `net/`, over the shared typed-map [`crate::arena`]: [`ops`]
//! (kernels and primitives), [`blocks`] (context, conv, add, residual blocks), [`encoder`],
//! [`corr`], [`update`], [`stereo`], [`upsample`], [`ffa`], [`decoder`], [`input`]. Every
//! layer output the scheme lists is handed to the observer as a tap.

pub mod blocks;
pub mod corr;
pub mod decoder;
pub mod encoder;
pub mod ffa;
pub mod input;
pub mod ops;
pub mod stereo;
pub mod update;
pub mod upsample;

#[cfg(test)]
mod tests;

use crate::Error;
use crate::arena::{Arena, Map};
use crate::config::Config;
use crate::file::{Precision, WeightFile};
use crate::name::Name;
use crate::net::encoder::deepest_layer;
use crate::net::input::{Image, Padding, check_outputs, check_pair};
use crate::net::{Observer, Outputs, Stage, Stats};
use blocks::QCtx;

/// Allocation granule of the int8 scratch in bytes: every map starts 16-aligned.
pub const ALIGN: usize = 16;

/// The size every tensor lookup is checked at when a model is loaded (as `net::Model`).
const PLAN_PROBE: usize = 64;

/// A validated int8 weight file, ready to run. Borrows the file's bytes; nothing is copied.
#[derive(Debug)]
pub struct Int8Model<'a> {
    file: WeightFile<'a>,
}

impl<'a> Int8Model<'a> {
    /// Validates the whole file once: what `WeightFile::parse` checks, that it is an int8 file,
    /// and the presence, dtype, shape and range of every integer the configured network reads
    /// (by planning a forward), and that it reads every tensor of the file.
    pub fn new(bytes: &'a [u8]) -> Result<Self, Error> {
        Self::from_file(WeightFile::parse(bytes)?)
    }

    /// [`Int8Model::new`] of an already parsed file.
    pub fn from_file(file: WeightFile<'a>) -> Result<Self, Error> {
        if file.precision() != Precision::Int8 {
            return Err(Error::BadMetadata { key: "precision" });
        }
        let model = Self { file };
        let pad = Padding::new(PLAN_PROBE, PLAN_PROBE)?;
        let mut observer = ();
        let mut ctx = QCtx::new(&model.file, Arena::planner(ALIGN), &mut observer);
        forward(&mut ctx, &pad, None, None)?;
        if let Some(name) = ctx.unused() {
            return Err(Error::UnusedTensor {
                name: Name::from(name),
            });
        }
        Ok(model)
    }

    pub fn config(&self) -> &Config {
        self.file.config()
    }

    pub fn file(&self) -> &WeightFile<'a> {
        &self.file
    }

    /// Exact scratch size in bytes for an input of `height` × `width` (a multiple of 16).
    pub fn scratch_bytes(&self, height: usize, width: usize) -> Result<usize, Error> {
        let pad = Padding::new(height, width)?;
        let mut observer = ();
        let mut ctx = QCtx::new(&self.file, Arena::planner(ALIGN), &mut observer);
        forward(&mut ctx, &pad, None, None)?;
        Ok(ctx.arena.high_water())
    }

    /// Exact scratch length in f32 elements (the caller's buffer type) for `height` × `width`.
    pub fn scratch_len(&self, height: usize, width: usize) -> Result<usize, Error> {
        Ok(self.scratch_bytes(height, width)?.div_ceil(4))
    }

    /// Runs the network on a rectified pair (RGB8, same size). Single-threaded, no
    /// allocation, deterministic, integer arithmetic only up to the outputs.
    pub fn infer(
        &self,
        left: &Image,
        right: &Image,
        scratch: &mut [f32],
        outputs: &mut Outputs,
        observer: &mut dyn Observer,
    ) -> Result<Stats, Error> {
        let pad = check_pair(left, right)?;
        check_outputs(&pad, self.config(), outputs)?;
        let needed = self.scratch_bytes(pad.height, pad.width)?;
        if scratch.len() * 4 < needed {
            return Err(Error::ScratchTooSmall {
                needed,
                got: scratch.len() * 4,
            });
        }
        let mut ctx = QCtx::new(&self.file, Arena::new(scratch, ALIGN), observer);
        forward(&mut ctx, &pad, Some((left, right)), Some(outputs))?;
        let used = ctx.arena.high_water();
        // The run allocates exactly what the plan did.
        if used != needed {
            return Err(Error::Layout);
        }
        Ok(Stats {
            scratch_high_water: used,
        })
    }
}

/// The forward pass; with `pair` and `outputs` absent it only plans (same allocations).
fn forward(
    ctx: &mut QCtx,
    pad: &Padding,
    pair: Option<(&Image, &Image)>,
    outputs: Option<&mut Outputs>,
) -> Result<(), Error> {
    let cfg = *ctx.file.config();
    ctx.stage(Stage::Input);
    let left = input::load(&mut ctx.arena, pad, pair.map(|p| p.0))?;
    let right = match cfg.task.has_stereo() {
        true => Some(input::load(&mut ctx.arena, pad, pair.map(|p| p.1))?),
        false => None,
    };
    ctx.stage(Stage::Encoder);
    let prefix = Name::from(if cfg.task.has_stereo() {
        "stereo.encoder"
    } else {
        "encoder"
    });
    let features = encoder::backbone(ctx, &cfg, &prefix, left, deepest_layer(&cfg))?;
    let mut disparity = match right {
        Some(right) => Some(stereo_branch(ctx, &cfg, &prefix, &features, right)?),
        None => None,
    };
    let logits = match cfg.task.has_semantics() {
        true => {
            ctx.stage(Stage::Ffa);
            let mut fused = ffa::fuse(ctx, &cfg, &features, disparity)?;
            disparity = compact(ctx, disparity, &mut fused)?;
            ctx.stage(Stage::Decoder);
            Some(decoder::logits(ctx, &cfg, fused)?)
        }
        false => None,
    };
    ctx.stage(Stage::Output);
    match outputs {
        Some(out) if !ctx.arena.planning() => {
            input::write_outputs(ctx, pad, disparity, logits, out)
        }
        _ => Ok(()),
    }
}

/// Only the disparity and the fused maps outlive the FFA module: they move to the bottom of
/// the scratch before the decoder runs (as the f32 path).
fn compact(
    ctx: &mut QCtx,
    disparity: Option<Map<i32>>,
    fused: &mut [Map<i8>; ffa::LEVELS],
) -> Result<Option<Map<i32>>, Error> {
    let moved = match disparity {
        Some(d) => {
            let to = d.at(0);
            ctx.arena.copy(d, to)?;
            Some(to)
        }
        None => None,
    };
    let base = moved.map_or(0, |d| d.end().next_multiple_of(ALIGN));
    let shift = ctx.arena.keep_span(base, fused[0].off)?;
    for m in fused.iter_mut() {
        m.off -= shift;
    }
    Ok(moved)
}

/// Matching features, correlation, context and iterations: the padded input's disparity
/// (Q16.16), allocated right after the left features.
fn stereo_branch(
    ctx: &mut QCtx,
    cfg: &Config,
    prefix: &Name,
    features: &encoder::Features,
    right: Map<i8>,
) -> Result<Map<i32>, Error> {
    let mark = ctx.arena.mark();
    let f3r = encoder::right_layer3(ctx, cfg, prefix, right)?;
    let fmap2 = encoder::matching(ctx, cfg, prefix, f3r)?;
    let fmap2 = ctx.arena.keep(mark, fmap2)?;
    let f3 = features[2].ok_or(Error::Layout)?;
    let fmap1 = encoder::matching(ctx, cfg, prefix, f3)?;
    ctx.stage(Stage::Correlation);
    let start = ctx.arena.mark();
    let mut pyramid = corr::pyramid(&mut ctx.arena, fmap1, fmap2, &cfg.corr)?;
    let shift = ctx.arena.keep_span(mark, start)?;
    pyramid.shift_down(shift);
    let mut state = update::State {
        hidden: [None; update::MAX_LEVELS],
        context: [None; update::MAX_LEVELS],
        levels: cfg.update.gru_levels,
    };
    for k in 0..cfg.update.gru_levels {
        let f = features
            .get(2 + k)
            .copied()
            .flatten()
            .ok_or(Error::Layout)?;
        let (h, c) = encoder::context_level(ctx, cfg, prefix, k, f)?;
        state.hidden[k] = Some(h);
        state.context[k] = Some(c);
    }
    ctx.stage(Stage::Update);
    let d = stereo::iterate(ctx, cfg, &pyramid, &state)?;
    ctx.arena.keep(mark, d)
}
