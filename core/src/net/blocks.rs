//! The building blocks the trainer's `model/blocks.rs` defines, reading their weights by the
//! trainer's module paths: conv (+ bias), norm layers, conv → norm → ReLU, RAFT-Stereo's
//! residual block and ResNet's basic and bottleneck blocks.

use crate::Error;
use crate::arena::{Arena, Map};
use crate::config::{BlockKind, Norm};
use crate::file::{Reads, Tensor, WeightFile};
use crate::name::Name;
use crate::net::{Observer, Stage, TapData};
use crate::ops::act::relu;
use crate::ops::conv::conv2d;
use crate::ops::norm::{BatchNorm, batch_norm, instance_norm};

/// What every stage of the forward pass works with: the weights, the scratch stack, which
/// tensors were read (so loading can refuse a file with weights the config does not use) and
/// the caller's observer.
pub struct Ctx<'f, 's, 'o> {
    pub file: &'f WeightFile<'f>,
    pub arena: Arena<'s>,
    reads: Reads,
    observer: &'o mut dyn Observer,
}

impl<'f, 's, 'o> Ctx<'f, 's, 'o> {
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

    /// Hands layer `name`'s output `m` to an observer that wants taps (docs/int8-scheme.md).
    pub fn tap(&mut self, name: &Name, m: Map<f32>) -> Result<(), Error> {
        if self.arena.planning() || !self.observer.wants_taps() {
            return Ok(());
        }
        let data = self.arena.get(m)?;
        self.observer
            .tap(name.as_str(), [m.c, m.h, m.w], TapData::F32(data));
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

    /// A k×k convolution `name` (`.weight` [cout, Σc, k, k], `.bias` [cout] if `bias`) over
    /// the channel concatenation of `inputs`.
    pub fn conv(
        &mut self,
        name: &Name,
        inputs: &[Map<f32>],
        cout: usize,
        k: usize,
        stride: usize,
        bias: bool,
    ) -> Result<Map<f32>, Error> {
        let cin = inputs.iter().map(|m| m.c).sum();
        let weight = self.tensor(&name.join("weight"), &[cout, cin, k, k])?;
        let b = match bias {
            true => Some(self.tensor(&name.join("bias"), &[cout])?),
            false => None,
        };
        conv2d(&mut self.arena, inputs, &weight, b.as_ref(), stride)
    }

    /// The trainer's `NormLayer` `name` in place on `x`.
    pub fn norm(&mut self, name: &Name, norm: Norm, x: Map<f32>) -> Result<(), Error> {
        match norm {
            Norm::Batch => {
                let bn = name.join("batch");
                let c = [x.c];
                let gamma = self.tensor(&bn.join("gamma"), &c)?;
                let beta = self.tensor(&bn.join("beta"), &c)?;
                let mean = self.tensor(&bn.join("running_mean"), &c)?;
                let var = self.tensor(&bn.join("running_var"), &c)?;
                let bn = BatchNorm {
                    gamma: &gamma,
                    beta: &beta,
                    mean: &mean,
                    var: &var,
                    epsilon: self.file.norm_epsilon(),
                };
                batch_norm(&mut self.arena, x, &bn)
            }
            Norm::Instance => instance_norm(&mut self.arena, x, self.file.norm_epsilon()),
            Norm::None => Ok(()),
        }
    }

    pub fn relu(&mut self, x: Map<f32>) -> Result<(), Error> {
        self.arena.map(x, relu)
    }

    /// `ConvNormRelu` `name`: `.conv` (with bias) → `.norm` → ReLU.
    pub fn conv_norm_relu(
        &mut self,
        name: &Name,
        inputs: &[Map<f32>],
        cout: usize,
        k: usize,
        stride: usize,
        norm: Norm,
    ) -> Result<Map<f32>, Error> {
        let conv = name.join("conv");
        let y = self.conv(&conv, inputs, cout, k, stride, true)?;
        self.norm(&name.join("norm"), norm, y)?;
        self.relu(y)?;
        self.tap(&conv, y)?;
        Ok(y)
    }

    /// The 1×1 projection `name.downsample` of a block that changes stride or width, else `x`.
    fn shortcut(
        &mut self,
        name: &Name,
        x: Map<f32>,
        cout: usize,
        stride: usize,
        bias: bool,
        norm: Norm,
    ) -> Result<Map<f32>, Error> {
        if stride == 1 && x.c == cout {
            return Ok(x);
        }
        let d = name.join("downsample");
        let conv = d.join("conv");
        let s = self.conv(&conv, &[x], cout, 1, stride, bias)?;
        self.norm(&d.join("norm"), norm, s)?;
        self.tap(&conv, s)?;
        Ok(s)
    }

    /// Block `name`'s relu(shortcut + y) into `y`, then only `y` kept above `mark`.
    fn join_residual(
        &mut self,
        name: &Name,
        mark: usize,
        shortcut: Map<f32>,
        y: Map<f32>,
    ) -> Result<Map<f32>, Error> {
        self.arena.zip(y, shortcut, |y, s| relu(s + y))?;
        self.tap(name, y)?;
        self.arena.keep(mark, y)
    }

    /// RAFT-Stereo's `ResidualBlock` `name`: conv1 → norm1 → ReLU → conv2 → norm2 → ReLU,
    /// ReLU(shortcut + y). The shortcut norm is of the block's kind.
    pub fn residual_block(
        &mut self,
        name: &Name,
        x: Map<f32>,
        cout: usize,
        norm: Norm,
        stride: usize,
    ) -> Result<Map<f32>, Error> {
        let mark = self.arena.mark();
        let mut y = x;
        for (i, s) in [(1, stride), (2, 1)] {
            let (mut conv, mut bn) = (name.join("conv"), name.join("norm"));
            conv.push_index(i);
            bn.push_index(i);
            y = self.conv(&conv, &[y], cout, 3, s, true)?;
            self.norm(&bn, norm, y)?;
            self.relu(y)?;
            self.tap(&conv, y)?;
        }
        let s = self.shortcut(name, x, cout, stride, true, norm)?;
        self.join_residual(name, mark, s, y)
    }

    /// A stack of residual blocks (`name.0`, `name.1`, …), the first with the stride.
    pub fn residual_layer(
        &mut self,
        name: &Name,
        x: Map<f32>,
        cout: usize,
        norm: Norm,
        stride: usize,
    ) -> Result<Map<f32>, Error> {
        let y = self.residual_block(&name.index(0), x, cout, norm, stride)?;
        self.residual_block(&name.index(1), y, cout, norm, 1)
    }

    /// torchvision's `BasicBlock`/`Bottleneck` `name` (v1.5: stride on the 3×3), convs
    /// without bias (`convs.i`), BN after each (`norms.i`), ReLU after all but the last.
    pub fn resnet_block(
        &mut self,
        name: &Name,
        x: Map<f32>,
        kind: BlockKind,
        width: usize,
        stride: usize,
    ) -> Result<Map<f32>, Error> {
        let cout = kind.out_channels(width);
        let (convs, norms) = (name.join("convs"), name.join("norms"));
        // (out, kernel, stride) of each conv
        let shapes: &[(usize, usize, usize)] = match kind {
            BlockKind::Basic => &[(width, 3, stride), (width, 3, 1)],
            BlockKind::Bottleneck => &[(width, 1, 1), (width, 3, stride), (cout, 1, 1)],
        };
        let mark = self.arena.mark();
        let mut y = x;
        for (i, &(o, k, s)) in shapes.iter().enumerate() {
            let conv = convs.index(i);
            y = self.conv(&conv, &[y], o, k, s, false)?;
            self.norm(&norms.index(i), Norm::Batch, y)?;
            if i + 1 < shapes.len() {
                self.relu(y)?;
            }
            self.tap(&conv, y)?;
        }
        let s = self.shortcut(name, x, cout, stride, false, Norm::Batch)?;
        self.join_residual(name, mark, s, y)
    }
}
