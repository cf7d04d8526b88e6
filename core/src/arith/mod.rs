//! The two arithmetics of the one network graph ([`crate::net`]). The graph — which layer feeds
//! which, in which order, what is tapped, kept or released in the arena — is written once,
//! generic over [`Arith`]; an arithmetic says what the maps hold and how each named operation
//! computes:
//!
//! - [`F32`]: real values in f32 maps, the trainer's float operators (kernels in
//!   [`crate::ops`]), batch and instance norms applied after their convs.
//! - [`Int8`]: the integer scheme of docs/int8-scheme.md (kernels in [`crate::int8::ops`]):
//!   i8 feature maps with zero points, norms folded into the convs, Q3.12 gates and Q0.15
//!   states (i16), a Q16.16 disparity field (i32), σ/tanh/exp tables and requant points.
//!
//! Two more walk the f32 network for the exporters: [`Describe`] tells the int8 exporter what
//! it quantises (`Model::describe`), [`Trace`] writes the network down as a dataflow graph for
//! the ONNX exporter (`Model::trace`).
//!
//! An operation is as coarse as the point where the two genuinely differ (an int8 conv's
//! output format, a table lookup against a float function, a requant point where f32 has
//! nothing to do) and no coarser. Both are zero-sized types: the graph is monomorphised per
//! arithmetic, so nothing is dispatched at run time.

mod describe;
mod f32;
mod int8;
mod trace;

pub use self::describe::{ConvOut, Describe, MAX_INPUTS, QuantOp};
pub use self::f32::F32;
pub use self::int8::Int8;
pub use self::trace::{Binary, GraphOp, MAX_STAMP, Trace, Unary, Value};

use crate::Error;
use crate::arena::{Elem, Map};
use crate::config::{CorrConfig, Norm};
use crate::name::Name;
use crate::net::Outputs;
use crate::net::blocks::Ctx;
use crate::net::input::{Image, Padding};
use core::ops::Range;

/// A conv layer as the graph asks for it: `cout` k×k filters with `stride`, a bias unless
/// [`Conv::no_bias`], the norm layer that follows it in the trainer (applied by f32, folded
/// into the weights by int8), an optional ReLU, and a tap of the output under the conv's name
/// unless [`Conv::untapped`].
#[derive(Debug, Clone, Copy)]
pub struct Conv<'n> {
    pub cout: usize,
    pub k: usize,
    pub stride: usize,
    pub bias: bool,
    pub norm: Option<(&'n Name, Norm)>,
    pub relu: bool,
    pub tap: bool,
}

impl<'n> Conv<'n> {
    pub const fn new(cout: usize, k: usize) -> Self {
        Self {
            cout,
            k,
            stride: 1,
            bias: true,
            norm: None,
            relu: false,
            tap: true,
        }
    }

    pub const fn stride(self, stride: usize) -> Self {
        Self { stride, ..self }
    }

    /// Followed by the norm layer `name` of kind `norm`.
    pub const fn norm(self, name: &'n Name, norm: Norm) -> Self {
        Self {
            norm: Some((name, norm)),
            ..self
        }
    }

    pub const fn relu_if(self, relu: bool) -> Self {
        Self { relu, ..self }
    }

    pub const fn relu(self) -> Self {
        self.relu_if(true)
    }

    pub const fn bias_if(self, bias: bool) -> Self {
        Self { bias, ..self }
    }

    pub const fn no_bias(self) -> Self {
        self.bias_if(false)
    }

    pub const fn untapped(self) -> Self {
        Self { tap: false, ..self }
    }
}

/// The correlation pyramid's handle, which the arena may move.
pub trait Pyramid {
    /// After the arena moved the pyramid `by` bytes down.
    fn shift_down(&mut self, by: usize);
}

/// The float pyramid of the exporters' walks ([`Describe`], [`Trace`]) with the number their
/// observer knows it by, and the lookup's configuration.
pub struct TaggedPyramid {
    inner: crate::ops::corr::Pyramid,
    tag: u32,
    cfg: CorrConfig,
}

impl Pyramid for TaggedPyramid {
    fn shift_down(&mut self, by: usize) {
        self.inner.shift_down(by);
    }
}

/// Which activation a GRU gate applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gate {
    Sigmoid,
    Tanh,
}

/// Feature maps of an arithmetic.
pub type Feat<A> = Map<<A as Arith>::Feat>;
/// GRU state and gate maps of an arithmetic.
pub type State<A> = Map<<A as Arith>::State>;
/// Disparity field maps of an arithmetic.
pub type Disp<A> = Map<<A as Arith>::Disp>;

/// Per-layer results are `Result<_, Error>`.
type R<T> = Result<T, Error>;

/// One arithmetic of the network: its map types and the graph's named operations. Every
/// operation allocates its outputs in `ctx.arena` (also when planning, when it computes
/// nothing) and reads its weights through `ctx`.
pub trait Arith: Sized {
    /// Feature maps: the convs' inputs, the correlation features, mask logits.
    type Feat: Elem;
    /// GRU states, gate context and gates.
    type State: Elem;
    /// The disparity field and the full-resolution disparity.
    type Disp: Elem;
    type Pyramid: Pyramid;
    /// How a GRU level's state becomes conv input (int8: its requant point).
    type Scale: Copy;
    /// The GRU's σ and tanh.
    type Gates;
    /// What convex upsampling needs (int8: its exp table).
    type Upsampling: Sync;
    /// The decoder's output as the output writer reads it.
    type Logits: Copy;
    /// The arena's allocation granule in bytes.
    const GRANULE: usize;

    /// The padded [3, H', W'] input map of `image` (planning when `None`).
    fn load(ctx: &mut Ctx, pad: &Padding, image: Option<&Image>) -> R<Feat<Self>>;
    /// Crops the padded maps back to the input and writes the requested outputs.
    fn write_outputs(
        ctx: &mut Ctx,
        pad: &Padding,
        disparity: Option<Disp<Self>>,
        logits: Option<Self::Logits>,
        out: &mut Outputs,
    ) -> R<()>;

    /// Whether a residual block may have norm layers of kind `norm`.
    fn check_norm(norm: Norm) -> R<()>;
    /// Whether the network may have RAFT-Stereo's separate feature encoder.
    fn check_feature_encoder() -> R<()>;
    /// Conv `name` over the channel concatenation of `inputs`.
    fn conv(ctx: &mut Ctx, name: &Name, inputs: &[Feat<Self>], conv: Conv) -> R<Feat<Self>>;
    /// `name`: x + y (ReLU'd with `relu`) written over x (`into_x`) or y, tapped as `name`.
    fn add(
        ctx: &mut Ctx,
        name: &Name,
        xy: (Feat<Self>, Feat<Self>),
        into_x: bool,
        relu: bool,
    ) -> R<Feat<Self>>;
    /// Bilinear (aligned corners) rows `rows` of `x` resized to h × w.
    fn resize_rows(
        ctx: &mut Ctx,
        x: Feat<Self>,
        h: usize,
        w: usize,
        rows: Range<usize>,
    ) -> R<Feat<Self>>;
    /// ResNet's 3×3/2 max pool.
    fn max_pool(ctx: &mut Ctx, x: Feat<Self>) -> R<Feat<Self>>;

    /// A tapped 3×3 conv to a state-format map (hidden heads, `zqr`, the gates).
    fn state_conv(ctx: &mut Ctx, name: &Name, inputs: &[Feat<Self>], cout: usize)
    -> R<State<Self>>;
    /// tanh of the hidden head in place: the GRU's initial state.
    fn tanh_state(ctx: &mut Ctx, h: State<Self>) -> R<()>;
    /// The gate context `zqr` from the context head's output `c` (allocated after `mark`).
    /// f32 first moves `c` down to `mark` over the head's block output; int8 leaves it above:
    /// each keeps the scratch plan its files and firmware were sized with.
    fn context_gates(
        ctx: &mut Ctx,
        mark: usize,
        c: Feat<Self>,
        zqr: &Name,
        cout: usize,
    ) -> R<State<Self>>;

    /// The all-pairs correlation pyramid of the matching features.
    fn pyramid(
        ctx: &mut Ctx,
        fmap1: Feat<Self>,
        fmap2: Feat<Self>,
        cfg: &CorrConfig,
    ) -> R<Self::Pyramid>;
    /// The correlation features at the field `flow` (untapped).
    fn lookup(ctx: &mut Ctx, pyramid: &Self::Pyramid, flow: Disp<Self>) -> R<Feat<Self>>;
    /// The field's update `flow ← flow + delta`.
    fn add_delta(ctx: &mut Ctx, flow: Disp<Self>, delta: Disp<Self>) -> R<()>;
    fn upsampling(ctx: &mut Ctx) -> R<Self::Upsampling>;
    /// −(convex upsampling of f·`flow`) by the mask logits `mask`: the full-resolution
    /// disparity, pixel by pixel through [`Arith::convex`].
    fn upsample(
        ctx: &mut Ctx,
        up: &Self::Upsampling,
        (flow, mask): (Disp<Self>, Feat<Self>),
        f: usize,
    ) -> R<Disp<Self>> {
        crate::net::upsample::disparity::<Self>(&mut ctx.arena, up, (flow, mask), f)
    }
    /// One full-resolution disparity from the field's 3×3 neighbourhood `nb` (zero outside)
    /// and the sub-pixel's 9 mask logits: −Σ softmax(logits)·f·nb.
    fn convex(
        up: &Self::Upsampling,
        f: usize,
        nb: &[Self::Disp; 9],
        logits: &[Self::Feat; 9],
    ) -> Self::Disp;

    /// The field as the motion encoder's input.
    fn flow_features(ctx: &mut Ctx, flow: Disp<Self>) -> R<Feat<Self>>;
    /// GRU level `level`'s state `h` as conv input, and how its neighbours' states convert.
    fn state_features(ctx: &mut Ctx, level: &Name, h: State<Self>) -> R<(Feat<Self>, Self::Scale)>;
    /// The coarser level's state resized to h × w as conv input of the level of `scale`.
    fn resize_state(
        ctx: &mut Ctx,
        above: State<Self>,
        hw: (usize, usize),
        scale: &Self::Scale,
    ) -> R<Feat<Self>>;
    /// The finer level's state pooled 3×3/2 as input of level `level`.
    fn pool_state(ctx: &mut Ctx, level: &Name, finer: State<Self>) -> R<Feat<Self>>;
    fn gates(ctx: &mut Ctx) -> R<Self::Gates>;
    /// Gate `g` ← act(g + context), in place.
    fn activate(
        ctx: &mut Ctx,
        gates: &Self::Gates,
        g: State<Self>,
        context: State<Self>,
        act: Gate,
    ) -> R<()>;
    /// The reset state r·h as conv input (r is overwritten).
    fn reset(ctx: &mut Ctx, r: State<Self>, h: State<Self>, scale: &Self::Scale) -> R<Feat<Self>>;
    /// The GRU's new state h + z·(q − h), written over q.
    fn blend(ctx: &mut Ctx, q: State<Self>, h: State<Self>, z: State<Self>) -> R<()>;
    /// The flow head's last conv `name` (3×3 to one channel): Δflow, tapped.
    fn flow_delta(ctx: &mut Ctx, name: &Name, y: Feat<Self>) -> R<Disp<Self>>;
    /// The mask head's last conv `name` (1×1 to `cout`): the upsampling logits, tapped.
    fn mask_logits(ctx: &mut Ctx, name: &Name, y: Feat<Self>, cout: usize) -> R<Feat<Self>>;

    /// The FFA's disparity input D / max_disparity.
    fn disparity_features(ctx: &mut Ctx, disparity: Disp<Self>, max: f32) -> R<Feat<Self>>;
    /// The classifier `name`'s output map `logits`, as the output writer reads it.
    fn logits(ctx: &mut Ctx, name: &Name, logits: Feat<Self>) -> R<Self::Logits>;
}
