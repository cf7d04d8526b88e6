//! The int8 context and building blocks (the twins of `net/blocks.rs`): every conv is the
//! scheme's Conv with its BatchNorm folded, read by the trainer's conv path `P`
//! (`P.weight`, `P.bias`, `P.requant`, `P.zero`); residual joins are the scheme's Add `B.add`.
//! Every Conv and Add is tapped under its name as it is computed.

use crate::Error;
use crate::arena::{Arena, Map};
use crate::config::{BlockKind, Norm};
use crate::file::{Reads, Tensor, WeightFile};
use crate::int8::ops::Int;
use crate::int8::ops::conv::{ConvParams, conv};
use crate::int8::ops::eltwise::{self, AddParams, Point};
use crate::int8::ops::table::{ExpTable, Table};
use crate::int8::ops::{Requant, zero_point};
use crate::name::Name;
use crate::net::{Observer, Stage};

/// What every stage of the int8 forward pass works with: the weights, the scratch stack, which
/// tensors were read and the caller's observer.
pub struct QCtx<'f, 's, 'o> {
    pub file: &'f WeightFile<'f>,
    pub arena: Arena<'s>,
    reads: Reads,
    observer: &'o mut dyn Observer,
}

/// What a conv's output is (docs/int8-scheme.md, Conv).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Int8 { relu: bool },
    Q12,
    Q16,
}

impl<'f, 's, 'o> QCtx<'f, 's, 'o> {
    pub fn new(file: &'f WeightFile<'f>, arena: Arena<'s>, observer: &'o mut dyn Observer) -> Self {
        Self {
            file,
            arena,
            reads: Reads::default(),
            observer,
        }
    }

    pub fn stage(&mut self, stage: Stage) {
        self.observer.stage(stage);
    }

    /// Hands layer `name`'s output `m` to an observer that wants taps.
    pub fn tap<T: Int>(&mut self, name: &Name, m: Map<T>) -> Result<(), Error> {
        if self.arena.planning() || !self.observer.wants_taps() {
            return Ok(());
        }
        let data = self.arena.get(m)?;
        self.observer
            .tap(name.as_str(), [m.c, m.h, m.w], T::tap(data));
        Ok(())
    }

    /// The tensor `name` of exactly `shape`, marked as read.
    pub fn tensor(&mut self, name: &Name, shape: &[usize]) -> Result<Tensor<'f>, Error> {
        self.reads.tensor(self.file, name, shape)
    }

    /// The first tensor of the file that no lookup read.
    pub fn unused(&self) -> Option<&'f str> {
        self.reads.first_unread(self.file)
    }

    /// Conv `name`'s integers over `cin` input channels, every value checked (also when
    /// planning, so loading refuses a bad file); and its output zero point.
    fn conv_params(
        &mut self,
        name: &Name,
        cin: usize,
        cout: usize,
        k: usize,
    ) -> Result<(ConvParams<'f>, i32), Error> {
        let weight = self
            .tensor(&name.join("weight"), &[cout, cin, k, k])?
            .i8s()?;
        let bias = self.tensor(&name.join("bias"), &[cout])?;
        let _ = bias.i32s()?; // the dtype, checked when planning too
        let requant = self.tensor(&name.join("requant"), &[cout, 2])?;
        let zero = self.tensor(&name.join("zero"), &[2])?;
        let bad = |t: &Tensor| Error::QuantParam {
            name: Name::from(t.name),
        };
        let mut rq = requant.i32s()?;
        while let (Some(m), Some(t)) = (rq.next(), rq.next()) {
            Requant::new(m, t).ok_or_else(|| bad(&requant))?;
        }
        let z_in = zero_point(zero.i32_at(0)?).ok_or_else(|| bad(&zero))?;
        let z_out = zero_point(zero.i32_at(1)?).ok_or_else(|| bad(&zero))?;
        let p = ConvParams {
            weight,
            bias,
            requant,
            cout,
            cin,
            k,
            fill: z_in,
        };
        Ok((p, z_out))
    }

    /// Conv `name` ([cout, Σc, k, k]) over the concatenation of `inputs`, tapped.
    fn conv_of<T: Int>(
        &mut self,
        name: &Name,
        inputs: &[Map<i8>],
        (cout, k, stride): (usize, usize, usize),
        (kind, tap): (Kind, bool),
        out: impl Fn(i64, i32) -> T,
    ) -> Result<Map<T>, Error> {
        let cin = inputs.iter().map(|m| m.c).sum();
        let (p, z_out) = self.conv_params(name, cin, cout, k)?;
        if !matches!(kind, Kind::Int8 { .. }) && z_out != 0 {
            return Err(Error::QuantParam {
                name: name.join("zero"),
            });
        }
        let y = conv(&mut self.arena, inputs, &p, stride, |v| out(v, z_out))?;
        if tap {
            self.tap(name, y)?;
        }
        Ok(y)
    }

    /// An int8 conv: `clamp(requant + z_out, lo, 127)`, lo = z_out with `relu`, else −128.
    pub fn conv8(
        &mut self,
        name: &Name,
        inputs: &[Map<i8>],
        cout: usize,
        k: usize,
        stride: usize,
        relu: bool,
    ) -> Result<Map<i8>, Error> {
        let kind = (Kind::Int8 { relu }, true);
        self.conv_of(name, inputs, (cout, k, stride), kind, move |v, z| {
            int8(v, z, relu)
        })
    }

    /// [`QCtx::conv8`] (stride 1, no ReLU) without its tap: the classifier's bands.
    pub fn conv8_untapped(
        &mut self,
        name: &Name,
        inputs: &[Map<i8>],
        cout: usize,
        k: usize,
    ) -> Result<Map<i8>, Error> {
        let kind = (Kind::Int8 { relu: false }, false);
        self.conv_of(name, inputs, (cout, k, 1), kind, |v, z| int8(v, z, false))
    }

    /// A Q3.12 conv (stride 1): `sat16(requant)`.
    pub fn conv12(
        &mut self,
        name: &Name,
        inputs: &[Map<i8>],
        cout: usize,
        k: usize,
    ) -> Result<Map<i16>, Error> {
        self.conv_of(name, inputs, (cout, k, 1), (Kind::Q12, true), |v, _| {
            i16::sat(v)
        })
    }

    /// A Q16.16 conv (stride 1): `sat32(requant)`.
    pub fn conv16(
        &mut self,
        name: &Name,
        inputs: &[Map<i8>],
        cout: usize,
        k: usize,
    ) -> Result<Map<i32>, Error> {
        self.conv_of(name, inputs, (cout, k, 1), (Kind::Q16, true), |v, _| {
            i32::sat(v)
        })
    }

    /// The requant point `name` (level `level` of its (m, t) list).
    pub fn point(&mut self, name: &Name, levels: usize, level: usize) -> Result<Point, Error> {
        let requant = self.tensor(&name.join("requant"), &[levels, 2])?;
        let zero = self.tensor(&name.join("zero"), &[1])?;
        for l in 0..levels {
            Point::read(&requant, &zero, l)?;
        }
        Point::read(&requant, &zero, level)
    }

    /// Point `name` applied to `v`, a new int8 map.
    pub fn requant_point<T: Int>(&mut self, name: &Name, v: Map<T>) -> Result<Map<i8>, Error> {
        let p = self.point(name, 1, 0)?;
        eltwise::point(&mut self.arena, &p, v)
    }

    /// Add `name` (`name.add`) of x and y written over x or y (see [`eltwise::add`]), tapped
    /// as `tap`.
    pub fn add(
        &mut self,
        name: &Name,
        tap: &Name,
        (x, y): (Map<i8>, Map<i8>),
        into_x: bool,
        relu: bool,
    ) -> Result<Map<i8>, Error> {
        let t = self.tensor(&name.join("add"), &[9])?;
        let p = AddParams::read(&t)?;
        let out = eltwise::add(&mut self.arena, &p, x, y, into_x, relu)?;
        self.tap(tap, out)?;
        Ok(out)
    }

    /// A σ/tanh table (`tables.sigmoid`, `tables.tanh`).
    pub fn table(&mut self, name: &str) -> Result<Table, Error> {
        let t = self.tensor(&Name::from(name), &[crate::int8::ops::table::ENTRIES])?;
        Table::read(&t)
    }

    /// The convex upsampling's exp table.
    pub fn exp_table(&mut self) -> Result<ExpTable, Error> {
        let name = Name::from("stereo.upsample.exp");
        let t = self.tensor(&name, &[crate::int8::ops::table::EXP_ENTRIES])?;
        ExpTable::read(&t)
    }

    /// `ConvNormRelu` `name`: the conv `name.conv` with its norm folded, ReLU.
    pub fn conv_norm_relu(
        &mut self,
        name: &Name,
        inputs: &[Map<i8>],
        cout: usize,
        k: usize,
        stride: usize,
    ) -> Result<Map<i8>, Error> {
        self.conv8(&name.join("conv"), inputs, cout, k, stride, true)
    }

    /// The 1×1 projection `name.downsample.conv` of a block that changes stride or width
    /// (no ReLU), else `x`.
    fn shortcut(
        &mut self,
        name: &Name,
        x: Map<i8>,
        cout: usize,
        stride: usize,
    ) -> Result<Map<i8>, Error> {
        if stride == 1 && x.c == cout {
            return Ok(x);
        }
        let conv = name.join("downsample").join("conv");
        self.conv8(&conv, &[x], cout, 1, stride, false)
    }

    /// Block `name`'s join relu(shortcut ⊕ y) into `y`, then only `y` kept above `mark`.
    fn join(
        &mut self,
        name: &Name,
        mark: usize,
        shortcut: Map<i8>,
        y: Map<i8>,
    ) -> Result<Map<i8>, Error> {
        let y = self.add(name, name, (shortcut, y), false, true)?;
        self.arena.keep(mark, y)
    }

    /// RAFT-Stereo's `ResidualBlock` `name`: conv1 (ReLU) → conv2 (ReLU), joined with the
    /// shortcut. The block's norms are folded; instance norm is not in the scheme.
    pub fn residual_block(
        &mut self,
        name: &Name,
        x: Map<i8>,
        cout: usize,
        norm: Norm,
        stride: usize,
    ) -> Result<Map<i8>, Error> {
        if norm == Norm::Instance {
            return Err(INSTANCE_NORM);
        }
        let mark = self.arena.mark();
        let y = self.conv8(&name.join("conv1"), &[x], cout, 3, stride, true)?;
        let y = self.conv8(&name.join("conv2"), &[y], cout, 3, 1, true)?;
        let s = self.shortcut(name, x, cout, stride)?;
        self.join(name, mark, s, y)
    }

    /// A stack of two residual blocks (`name.0`, `name.1`), the first with the stride.
    pub fn residual_layer(
        &mut self,
        name: &Name,
        x: Map<i8>,
        cout: usize,
        norm: Norm,
        stride: usize,
    ) -> Result<Map<i8>, Error> {
        let y = self.residual_block(&name.index(0), x, cout, norm, stride)?;
        self.residual_block(&name.index(1), y, cout, norm, 1)
    }

    /// torchvision's `BasicBlock`/`Bottleneck` `name`: convs `convs.i` (norms folded), ReLU
    /// after all but the last, joined with the shortcut.
    pub fn resnet_block(
        &mut self,
        name: &Name,
        x: Map<i8>,
        kind: BlockKind,
        width: usize,
        stride: usize,
    ) -> Result<Map<i8>, Error> {
        let cout = kind.out_channels(width);
        let convs = name.join("convs");
        let shapes: &[(usize, usize, usize)] = match kind {
            BlockKind::Basic => &[(width, 3, stride), (width, 3, 1)],
            BlockKind::Bottleneck => &[(width, 1, 1), (width, 3, stride), (cout, 1, 1)],
        };
        let mark = self.arena.mark();
        let mut y = x;
        for (i, &(o, k, s)) in shapes.iter().enumerate() {
            y = self.conv8(&convs.index(i), &[y], o, k, s, i + 1 < shapes.len())?;
        }
        let s = self.shortcut(name, x, cout, stride)?;
        self.join(name, mark, s, y)
    }
}

/// The int8 output rule: `clamp(v + z_out, lo, 127)`, lo = z_out after a ReLU, else −128.
fn int8(v: i64, z_out: i32, relu: bool) -> i8 {
    let lo = if relu { z_out } else { -128 };
    v.saturating_add(z_out.into()).clamp(lo.into(), 127) as i8
}

/// The one network piece s3m-int8/1 leaves out.
pub const INSTANCE_NORM: Error = Error::Unsupported {
    what: "instance norm (the paper preset's matching head) is not in s3m-int8/1",
};
