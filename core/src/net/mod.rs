//! The whole S3M-Net forward pass (paper Fig. 1), written once for both arithmetics
//! ([`crate::arith`]: f32 and the int8 scheme), from a weight file in a byte slice and one
//! caller-provided scratch buffer: joint encoder, correlation pyramid, GRU iterations, convex
//! upsampling, FFA and the dense-skip decoder. One module per concept, each mirroring the
//! trainer's module of the same name and reading its weights by the trainer's paths; the
//! correlation volume is each arithmetic's own kernel (`ops::corr`, `int8::ops::corr`).

pub mod blocks;
pub mod decoder;
pub mod encoder;
pub mod ffa;
pub mod input;
pub mod stereo;
pub mod update;
pub mod upsample;

use crate::Error;
use crate::arena::Arena;
use crate::arith::{Arith, Describe, Disp, F32, Feat, GraphOp, Int8, Pyramid, QuantOp, Trace};
use crate::config::Config;
use crate::exec::{Executor, Serial};
use crate::file::{Precision, TensorTable, WeightFile};
use crate::name::Name;
use blocks::Ctx;
use input::{Image, Padding};

/// Where the forward pass is, for callers that time stages (the core has no clock).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Normalising and padding the pair.
    Input,
    /// The joint encoder (both images), the matching and context heads.
    Encoder,
    /// The all-pairs correlation volume and its pyramid.
    Correlation,
    /// The GRU iterations.
    Update,
    /// Convex upsampling of the last disparity field.
    Upsample,
    /// The FFA module (E^D, remap, encode, fusion).
    Ffa,
    /// The dense-skip decoder.
    Decoder,
    /// Cropping and writing the outputs.
    Output,
}

/// One layer output (a "tap", docs/int8-scheme.md): real values from the f32 network,
/// integers from the int8 one, in the same order and with the same names.
#[derive(Debug, Clone, Copy)]
pub enum TapData<'a> {
    F32(&'a [f32]),
    I8(&'a [i8]),
    I16(&'a [i16]),
    I32(&'a [i32]),
}

/// Told when each stage starts and, if it wants them, every layer output; in
/// [`Model::describe`]'s walk, every quantised operation; in [`Model::trace`]'s, every graph
/// operation.
pub trait Observer {
    fn stage(&mut self, stage: Stage);
    /// Whether `tap` should be called (taps cost a call per layer, nothing otherwise).
    fn wants_taps(&self) -> bool {
        false
    }
    /// Layer `name`'s output, [c, h, w] row-major.
    fn tap(&mut self, _name: &str, _shape: [usize; 3], _data: TapData<'_>) {}
    /// Operation `op` of the describing walk; the id its output is known by in later
    /// operations' inputs (below 2^24).
    fn quantised(&mut self, _op: &QuantOp<'_>) -> u32 {
        0
    }
    /// Operation `op` of the tracing walk, writing a map of `shape` [c, h, w]; the base b of
    /// its output's stamps (b … b + c − 1 are then the operation's, b > 0,
    /// b + c ≤ [`crate::arith::MAX_STAMP`]).
    fn traced(&mut self, _op: &GraphOp<'_>, _shape: [usize; 3]) -> u32 {
        0
    }
}

impl Observer for () {
    fn stage(&mut self, _: Stage) {}
}

/// Caller-owned outputs at the input's size; `None` skips one. A model without a stereo or a
/// semantic branch leaves the corresponding buffers untouched.
#[derive(Default)]
pub struct Outputs<'o> {
    /// Positive disparity in pixels, row-major H×W.
    pub disparity: Option<&'o mut [f32]>,
    /// Arg-max class per pixel, H×W.
    pub labels: Option<&'o mut [u8]>,
    /// Class logits, [classes, H, W].
    pub logits: Option<&'o mut [f32]>,
}

/// What one inference used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stats {
    /// Most scratch bytes in use at any time (equals `Model::scratch_bytes`).
    pub scratch_high_water: usize,
    /// Multiply-accumulates its convolutions ran (equals `Model::conv_macs`).
    pub conv_macs: u64,
}

/// A validated weight file, ready to run: f32 and f16 files run the float arithmetic, int8
/// files the integer one ([`crate::int8`]). Borrows the file's bytes and its
/// [`TensorTable`]; nothing is copied.
#[derive(Debug)]
pub struct Model<'a> {
    file: WeightFile<'a>,
}

/// The size every tensor lookup is checked at when a model is loaded.
const PLAN_PROBE: usize = 64;

/// `$run::<A>($args)` with `A` the arithmetic of `$file`'s precision.
macro_rules! by_precision {
    ($file:expr, $run:ident($($arg:expr),*)) => {
        match $file.precision() {
            Precision::Int8 => $run::<Int8>($($arg),*),
            Precision::F32 | Precision::F16 => $run::<F32>($($arg),*),
        }
    };
}

impl<'a> Model<'a> {
    /// Validates the whole file once: header, metadata, checksum, config, and the presence,
    /// dtype, shape (and for int8, range) of every tensor the configured network reads (by
    /// planning a forward), and that it reads every tensor of the file. The tensor table
    /// goes into the caller's `table` (70 KiB: a static on an ECU), which the model borrows.
    pub fn new(bytes: &'a [u8], table: &'a mut TensorTable) -> Result<Self, Error> {
        Self::from_file(WeightFile::parse(bytes, table)?)
    }

    /// [`Model::new`] of an already parsed file.
    pub fn from_file(file: WeightFile<'a>) -> Result<Self, Error> {
        by_precision!(file, validate(&file))?;
        Ok(Self { file })
    }

    pub fn config(&self) -> &Config {
        self.file.config()
    }

    pub fn file(&self) -> &WeightFile<'a> {
        &self.file
    }

    /// Exact scratch length in f32 elements (the caller's buffer type) for `height` × `width`.
    pub fn scratch_len(&self, height: usize, width: usize) -> Result<usize, Error> {
        Ok(self.scratch_bytes(height, width)?.div_ceil(4))
    }

    /// Exact scratch size in bytes for an input of `height` × `width` (for int8 files a
    /// multiple of 16), run on one worker.
    pub fn scratch_bytes(&self, height: usize, width: usize) -> Result<usize, Error> {
        self.scratch_bytes_on(height, width, &Serial)
    }

    /// [`Model::scratch_bytes`] for a run on `exec`'s workers (each has its own rows).
    pub fn scratch_bytes_on(
        &self,
        height: usize,
        width: usize,
        exec: &dyn Executor,
    ) -> Result<usize, Error> {
        Ok(by_precision!(self.file, plan(&self.file, height, width, exec))?.bytes)
    }

    /// Multiply-accumulates of the network's convolutions for an input of `height` ×
    /// `width` (what one inference runs of them; the correlation, resizes and element-wise
    /// work are not counted).
    pub fn conv_macs(&self, height: usize, width: usize) -> Result<u64, Error> {
        Ok(by_precision!(self.file, plan(&self.file, height, width, &Serial))?.macs)
    }

    /// Runs the network on a rectified pair (RGB8, same size) on one worker. No allocation,
    /// deterministic; an int8 file's network computes in integers only up to the outputs.
    pub fn infer(
        &self,
        left: &Image,
        right: &Image,
        scratch: &mut [f32],
        outputs: &mut Outputs,
        observer: &mut dyn Observer,
    ) -> Result<Stats, Error> {
        self.infer_on(left, right, scratch, outputs, observer, &Serial)
    }

    /// [`Model::infer`] with the convolutions split over `exec`'s workers, in a scratch of
    /// [`Model::scratch_bytes_on`]: outputs bit-identical for any number of workers.
    pub fn infer_on(
        &self,
        left: &Image,
        right: &Image,
        scratch: &mut [f32],
        outputs: &mut Outputs,
        observer: &mut dyn Observer,
        exec: &dyn Executor,
    ) -> Result<Stats, Error> {
        let pair = (left, right);
        by_precision!(
            self.file,
            infer(&self.file, pair, scratch, (outputs, observer), exec)
        )
    }
}

impl Model<'_> {
    /// Scratch length in f32 elements for [`Model::describe`].
    pub fn describe_len(&self) -> Result<usize, Error> {
        Ok(
            plan::<Describe>(&self.file, PLAN_PROBE, PLAN_PROBE, &Serial)?
                .bytes
                .div_ceil(4),
        )
    }

    /// Walks a float file's network the way its int8 network will run, telling `observer`
    /// of every quantised operation in order ([`QuantOp`]): what the int8 exporter
    /// quantises, derived from the one graph. `scratch` holds at least
    /// [`Model::describe_len`] values.
    pub fn describe(&self, scratch: &mut [f32], observer: &mut dyn Observer) -> Result<(), Error> {
        let pad = Padding::new(PLAN_PROBE, PLAN_PROBE)?;
        let needed = self.describe_len()?;
        float_walk::<Describe>(&self.file, &pad, (needed, scratch), observer, None)
    }
}

impl Model<'_> {
    /// Scratch length in f32 elements for [`Model::trace`] at `height` × `width`.
    pub fn trace_len(&self, height: usize, width: usize) -> Result<usize, Error> {
        Ok(plan::<Trace>(&self.file, height, width, &Serial)?
            .bytes
            .div_ceil(4))
    }

    /// Walks a float file's network for an input of `height` × `width`, telling `observer` of
    /// every operation in order ([`GraphOp`]): the dataflow graph the ONNX exporter writes,
    /// derived from the one graph. `scratch` holds at least [`Model::trace_len`] values.
    pub fn trace(
        &self,
        (height, width): (usize, usize),
        scratch: &mut [f32],
        observer: &mut dyn Observer,
    ) -> Result<(), Error> {
        let pad = Padding::new(height, width)?;
        let needed = self.trace_len(height, width)?;
        let outputs = Some(&mut Outputs::default());
        float_walk::<Trace>(&self.file, &pad, (needed, scratch), observer, outputs)
    }
}

/// Walk `A` of a float file's network at `pad` in a scratch of at least `needed` values.
fn float_walk<A: Arith>(
    file: &WeightFile,
    pad: &Padding,
    (needed, scratch): (usize, &mut [f32]),
    observer: &mut dyn Observer,
    outputs: Option<&mut Outputs>,
) -> Result<(), Error> {
    if file.precision() == Precision::Int8 {
        return Err(Error::BadMetadata { key: "precision" });
    }
    if scratch.len() < needed {
        return Err(Error::ScratchTooSmall {
            needed: needed * 4,
            got: scratch.len() * 4,
        });
    }
    let mut ctx = Ctx::new(file, Arena::new(scratch, A::GRANULE), observer);
    forward::<A>(&mut ctx, pad, None, outputs)
}

/// Checks `file` against arithmetic `A`'s network: every tensor it reads is present, of its
/// dtype, shape and range (by planning a forward), and it reads every tensor of the file.
fn validate<A: Arith>(file: &WeightFile) -> Result<(), Error> {
    let pad = Padding::new(PLAN_PROBE, PLAN_PROBE)?;
    let mut quiet = ();
    let mut ctx = Ctx::new(file, Arena::planner(A::GRANULE), &mut quiet);
    forward::<A>(&mut ctx, &pad, None, None)?;
    match ctx.unused() {
        Some(name) => Err(Error::UnusedTensor {
            name: Name::from(name),
        }),
        None => Ok(()),
    }
}

/// Exact scratch bytes of `A`'s network for an input of `height` × `width`.
/// What the walk of a network planned for one size and worker count counts.
struct Planned {
    bytes: usize,
    macs: u64,
}

fn plan<A: Arith>(
    file: &WeightFile,
    height: usize,
    width: usize,
    exec: &dyn Executor,
) -> Result<Planned, Error> {
    let pad = Padding::new(height, width)?;
    let mut quiet = ();
    let arena = Arena::planner(A::GRANULE).with_executor(exec);
    let mut ctx = Ctx::new(file, arena, &mut quiet);
    forward::<A>(&mut ctx, &pad, None, None)?;
    Ok(Planned {
        bytes: ctx.arena.high_water(),
        macs: ctx.arena.macs(),
    })
}

/// Runs `A`'s network on a checked pair, in a scratch of at least the planned size.
fn infer<A: Arith>(
    file: &WeightFile,
    (left, right): (&Image, &Image),
    scratch: &mut [f32],
    (outputs, observer): (&mut Outputs, &mut dyn Observer),
    exec: &dyn Executor,
) -> Result<Stats, Error> {
    let pad = input::check_pair(left, right)?;
    input::check_outputs(&pad, file.config(), outputs)?;
    let needed = plan::<A>(file, pad.height, pad.width, exec)?.bytes;
    if scratch.len() * 4 < needed {
        return Err(Error::ScratchTooSmall {
            needed,
            got: scratch.len() * 4,
        });
    }
    let arena = Arena::new(scratch, A::GRANULE).with_executor(exec);
    let mut ctx = Ctx::new(file, arena, observer);
    forward::<A>(&mut ctx, &pad, Some((left, right)), Some(outputs))?;
    let used = ctx.arena.high_water();
    // The run allocates exactly what the plan did.
    if used != needed {
        return Err(ctx.locate(Error::LAYOUT));
    }
    Ok(Stats {
        scratch_high_water: used,
        conv_macs: ctx.arena.macs(),
    })
}

/// The forward pass; with `pair` and `outputs` absent it only plans (same allocations). A
/// layout violation comes back with the stage and layer it was found in.
fn forward<A: Arith>(
    ctx: &mut Ctx,
    pad: &Padding,
    pair: Option<(&Image, &Image)>,
    outputs: Option<&mut Outputs>,
) -> Result<(), Error> {
    stages::<A>(ctx, pad, pair, outputs).map_err(|e| ctx.locate(e))
}

fn stages<A: Arith>(
    ctx: &mut Ctx,
    pad: &Padding,
    pair: Option<(&Image, &Image)>,
    outputs: Option<&mut Outputs>,
) -> Result<(), Error> {
    let cfg = *ctx.file.config();
    ctx.stage(Stage::Input);
    let left = A::load(ctx, pad, pair.map(|p| p.0))?;
    let right = match cfg.task.has_stereo() {
        true => Some(A::load(ctx, pad, pair.map(|p| p.1))?),
        false => None,
    };
    ctx.stage(Stage::Encoder);
    let prefix = Name::from(if cfg.task.has_stereo() {
        "stereo.encoder"
    } else {
        "encoder"
    });
    let deepest = encoder::deepest_layer(&cfg);
    let features = encoder::backbone::<A>(ctx, &cfg, &prefix, left, (deepest, cfg.encoder.norm))?;
    let mut disparity = match right {
        Some(right) => {
            let pair = (left, right);
            Some(stereo_branch::<A>(ctx, &cfg, &prefix, &features, pair)?)
        }
        None => None,
    };
    let logits = match cfg.task.has_semantics() {
        true => {
            ctx.stage(Stage::Ffa);
            let mut fused = ffa::fuse::<A>(ctx, &cfg, &features, disparity)?;
            disparity = compact::<A>(ctx, disparity, &mut fused)?;
            ctx.stage(Stage::Decoder);
            Some(decoder::logits::<A>(ctx, &cfg, fused)?)
        }
        false => None,
    };
    ctx.stage(Stage::Output);
    match outputs {
        Some(out) if !ctx.arena.planning() => A::write_outputs(ctx, pad, disparity, logits, out),
        _ => Ok(()),
    }
}

/// Only the disparity (an output) and the fused maps outlive the FFA module: they move to
/// the bottom of the scratch, over the inputs, encoder maps and E^D maps, before the decoder
/// (the largest stage) runs.
fn compact<A: Arith>(
    ctx: &mut Ctx,
    disparity: Option<Disp<A>>,
    fused: &mut [Feat<A>; ffa::LEVELS],
) -> Result<Option<Disp<A>>, Error> {
    let moved = match disparity {
        Some(d) => {
            let to = d.at(0);
            ctx.arena.copy(d, to)?;
            Some(to)
        }
        None => None,
    };
    let base = match moved {
        Some(d) => ctx.arena.aligned(d.end()).ok_or(Error::LAYOUT)?,
        None => 0,
    };
    let shift = ctx.arena.keep_span(base, fused[0].off)?;
    for m in fused.iter_mut() {
        m.off -= shift;
    }
    Ok(moved)
}

/// Matching features, correlation, context and iterations: the padded input's disparity,
/// allocated right after the left features (everything else of the branch released).
fn stereo_branch<A: Arith>(
    ctx: &mut Ctx,
    cfg: &Config,
    prefix: &Name,
    features: &encoder::Features<A>,
    (left, right): (Feat<A>, Feat<A>),
) -> Result<Disp<A>, Error> {
    let mark = ctx.arena.mark();
    let (fmap1, fmap2) = match cfg.encoder.shared_backbone {
        true => {
            let f3r = encoder::right_layer3::<A>(ctx, cfg, prefix, right)?;
            let fmap2 = encoder::matching::<A>(ctx, cfg, prefix, f3r)?;
            let fmap2 = ctx.arena.keep(mark, fmap2)?;
            let f3 = features[2].ok_or(Error::LAYOUT)?;
            (encoder::matching::<A>(ctx, cfg, prefix, f3)?, fmap2)
        }
        false => {
            let fmap2 = encoder::feature_encoder::<A>(ctx, cfg, prefix, right)?;
            (
                encoder::feature_encoder::<A>(ctx, cfg, prefix, left)?,
                fmap2,
            )
        }
    };
    ctx.stage(Stage::Correlation);
    let start = ctx.arena.mark();
    let mut pyramid = A::pyramid(ctx, fmap1, fmap2, &cfg.corr)?;
    // The features are dead once the volume exists: the pyramid moves down over them.
    let shift = ctx.arena.keep_span(mark, start)?;
    pyramid.shift_down(shift);
    let mut state = update::State::<A> {
        hidden: [None; update::MAX_LEVELS],
        context: [None; update::MAX_LEVELS],
        levels: cfg.update.gru_levels,
    };
    let levels = cfg.update.gru_levels;
    let hidden = state.hidden.get_mut(..levels).ok_or(Error::LAYOUT)?;
    let context = state.context.get_mut(..levels).ok_or(Error::LAYOUT)?;
    for (k, (hidden, context)) in hidden.iter_mut().zip(context).enumerate() {
        let f = features
            .get(2 + k)
            .copied()
            .flatten()
            .ok_or(Error::LAYOUT)?;
        let (h, c) = encoder::context_level::<A>(ctx, cfg, prefix, k, f)?;
        *hidden = Some(h);
        *context = Some(c);
    }
    ctx.stage(Stage::Update);
    let d = stereo::iterate::<A>(ctx, cfg, &pyramid, &state)?;
    ctx.arena.keep(mark, d)
}
