//! The context every stage works with, and the building blocks the trainer's
//! `model/blocks.rs` defines, read by the trainer's module paths: conv → norm → ReLU,
//! RAFT-Stereo's residual block and ResNet's basic and bottleneck blocks, for either
//! arithmetic.

use crate::Error;
use crate::arena::{Arena, Elem, Map};
use crate::arith::{Arith, Conv, Feat, GraphOp, QuantOp};
use crate::config::{BlockKind, Norm};
use crate::error::Site;
use crate::file::{Reads, Tensor, WeightFile};
use crate::name::Name;
use crate::net::{Observer, Stage};

/// What every stage of the forward pass works with: the weights, the scratch stack, which
/// tensors were read (so loading can refuse a file with weights the config does not use),
/// the caller's observer, and where the pass is (for [`Error::Layout`]).
pub struct Ctx<'f, 's, 'o> {
    pub file: &'f WeightFile<'f>,
    pub arena: Arena<'s>,
    reads: Reads,
    observer: &'o mut dyn Observer,
    site: Site,
}

impl<'f, 's, 'o> Ctx<'f, 's, 'o> {
    pub fn new(file: &'f WeightFile<'f>, arena: Arena<'s>, observer: &'o mut dyn Observer) -> Self {
        Self {
            file,
            arena,
            reads: Reads::default(),
            observer,
            site: Site {
                stage: None,
                layer: Name::new(),
            },
        }
    }

    pub fn stage(&mut self, stage: Stage) {
        self.site.stage = Some(stage);
        self.observer.stage(stage);
    }

    /// `e` with the stage and last named layer of the pass filled in, if it is a layout
    /// violation not yet located (kernels know neither).
    pub fn locate(&self, e: Error) -> Error {
        match e {
            Error::Layout(Site { stage: None, .. }) => Error::Layout(self.site),
            e => e,
        }
    }

    /// Hands layer `name`'s output `m` to an observer that wants taps (docs/int8-scheme.md).
    pub fn tap<T: Elem>(&mut self, name: &Name, m: Map<T>) -> Result<(), Error> {
        self.site.layer = *name;
        if self.arena.planning() || !self.observer.wants_taps() {
            return Ok(());
        }
        let data = self.arena.get(m)?;
        self.observer
            .tap(name.as_str(), [m.c, m.h, m.w], T::tap(data));
        Ok(())
    }

    /// Tells the observer of quantised operation `op` (the describing walk); its id.
    pub fn quantised(&mut self, op: &QuantOp) -> u32 {
        self.observer.quantised(op)
    }

    /// Tells the observer of graph operation `op` writing a map of `shape` (the tracing walk);
    /// the base of its output's stamps.
    pub fn traced(&mut self, op: &GraphOp, shape: [usize; 3]) -> u32 {
        self.observer.traced(op, shape)
    }

    /// The tensor `name` of exactly `shape`, marked as read.
    pub fn tensor(&mut self, name: &Name, shape: &[usize]) -> Result<Tensor<'f>, Error> {
        self.site.layer = *name;
        self.reads.tensor(self.file, name, shape)
    }

    /// The first tensor of the file that no lookup read.
    pub fn unused(&self) -> Option<&'f str> {
        self.reads.first_unread(self.file)
    }
}

/// `x` resized (bilinear, aligned corners) to h × w.
pub fn resize<A: Arith>(ctx: &mut Ctx, x: Feat<A>, h: usize, w: usize) -> Result<Feat<A>, Error> {
    A::resize_rows(ctx, x, h, w, 0..h)
}

/// `ConvNormRelu` `name`: `.conv` (with bias) → `.norm` → ReLU.
pub fn conv_norm_relu<A: Arith>(
    ctx: &mut Ctx,
    name: &Name,
    inputs: &[Feat<A>],
    (cout, k, stride): (usize, usize, usize),
    norm: Norm,
) -> Result<Feat<A>, Error> {
    let bn = name.join("norm");
    let conv = Conv::new(cout, k).stride(stride).norm(&bn, norm).relu();
    A::conv(ctx, &name.join("conv"), inputs, conv)
}

/// The 1×1 projection `name.downsample` of a block that changes stride or width, else `x`.
fn shortcut<A: Arith>(
    ctx: &mut Ctx,
    name: &Name,
    x: Feat<A>,
    (cout, stride): (usize, usize),
    (bias, norm): (bool, Norm),
) -> Result<Feat<A>, Error> {
    if stride == 1 && x.c == cout {
        return Ok(x);
    }
    let d = name.join("downsample");
    let bn = d.join("norm");
    let conv = Conv::new(cout, 1)
        .stride(stride)
        .bias_if(bias)
        .norm(&bn, norm);
    A::conv(ctx, &d.join("conv"), &[x], conv)
}

/// Block `name`'s relu(shortcut + y) into `y`, then only `y` kept above `mark`.
fn join<A: Arith>(
    ctx: &mut Ctx,
    name: &Name,
    mark: usize,
    shortcut: Feat<A>,
    y: Feat<A>,
) -> Result<Feat<A>, Error> {
    let y = A::add(ctx, name, (shortcut, y), false, true)?;
    ctx.arena.keep(mark, y)
}

/// RAFT-Stereo's `ResidualBlock` `name`: conv1 → norm1 → ReLU → conv2 → norm2 → ReLU,
/// ReLU(shortcut + y). The shortcut norm is of the block's kind.
pub fn residual_block<A: Arith>(
    ctx: &mut Ctx,
    name: &Name,
    x: Feat<A>,
    (cout, stride): (usize, usize),
    norm: Norm,
) -> Result<Feat<A>, Error> {
    A::check_norm(norm)?;
    let mark = ctx.arena.mark();
    let mut y = x;
    for (i, s) in [(1, stride), (2, 1)] {
        let (mut conv, mut bn) = (name.join("conv"), name.join("norm"));
        conv.push_index(i);
        bn.push_index(i);
        let c = Conv::new(cout, 3).stride(s).norm(&bn, norm).relu();
        y = A::conv(ctx, &conv, &[y], c)?;
    }
    let s = shortcut::<A>(ctx, name, x, (cout, stride), (true, norm))?;
    join::<A>(ctx, name, mark, s, y)
}

/// torchvision's `BasicBlock`/`Bottleneck` `name` (v1.5: stride on the 3×3), convs
/// without bias (`convs.i`), BN after each (`norms.i`), ReLU after all but the last.
pub fn resnet_block<A: Arith>(
    ctx: &mut Ctx,
    name: &Name,
    x: Feat<A>,
    kind: BlockKind,
    (width, stride): (usize, usize),
) -> Result<Feat<A>, Error> {
    let cout = kind.out_channels(width);
    let (convs, norms) = (name.join("convs"), name.join("norms"));
    // (out, kernel, stride) of each conv
    let shapes: &[(usize, usize, usize)] = match kind {
        BlockKind::Basic => &[(width, 3, stride), (width, 3, 1)],
        BlockKind::Bottleneck => &[(width, 1, 1), (width, 3, stride), (cout, 1, 1)],
    };
    let mark = ctx.arena.mark();
    let mut y = x;
    for (i, &(o, k, s)) in shapes.iter().enumerate() {
        let bn = norms.index(i);
        let conv = Conv::new(o, k).stride(s).no_bias().norm(&bn, Norm::Batch);
        y = A::conv(
            ctx,
            &convs.index(i),
            &[y],
            conv.relu_if(i + 1 < shapes.len()),
        )?;
    }
    let s = shortcut::<A>(ctx, name, x, (cout, stride), (false, Norm::Batch))?;
    join::<A>(ctx, name, mark, s, y)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::Model;
    use crate::error::Site;
    use crate::file::TensorTable;
    use std::string::ToString;

    fn bundled(name: &str) -> std::vec::Vec<u8> {
        let path = std::format!("{}/../models/{name}", env!("CARGO_MANIFEST_DIR"));
        std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
    }

    #[test]
    fn layout_errors_carry_the_stage_and_layer() {
        let bytes = bundled("edge-synthetic-int8.safetensors");
        let mut table = TensorTable::new();
        let file = WeightFile::parse(&bytes, &mut table).unwrap();
        let mut quiet = ();
        let mut ctx = Ctx::new(&file, Arena::planner(4), &mut quiet);
        assert_eq!(ctx.locate(Error::LAYOUT), Error::LAYOUT);
        ctx.stage(Stage::Decoder);
        let layer = Name::from("decoder.nodes.3.conv1");
        ctx.tap(&layer, Map::<f32>::new(0, 1, 1, 1)).unwrap();
        let site = Site {
            stage: Some(Stage::Decoder),
            layer,
        };
        assert_eq!(ctx.locate(Error::LAYOUT), Error::Layout(site));
        // Located once, where it happened; other errors pass through.
        ctx.stage(Stage::Output);
        assert_eq!(ctx.locate(Error::Layout(site)), Error::Layout(site));
        assert_eq!(ctx.locate(Error::NoClasses), Error::NoClasses);
        assert_eq!(
            Error::Layout(site).to_string(),
            "internal scratch layout violated (a defect of s3m-core) in stage Decoder at layer \
             `decoder.nodes.3.conv1`"
        );
    }

    /// `Model::new` keeps only small values on the stack: the 70 KiB table is the caller's.
    #[test]
    fn a_model_is_small_and_its_table_is_borrowed() {
        assert!(size_of::<TensorTable>() > 64 * 1024);
        assert!(size_of::<Model>() <= 2048, "{} B", size_of::<Model>());
        let bytes = bundled("edge-synthetic-f16.safetensors");
        let mut table = TensorTable::new();
        let model = Model::new(&bytes, &mut table).unwrap();
        assert!(model.file().tensor_count() > 100);
    }
}
