//! The int8 network: its layers read from a [`Source`] in the f32 network's wiring (trainer
//! `model/`, core `net/`), and the forward pass with every tap.

use super::RefError;
use super::ops::{self, Map};
use super::params::{Add, Conv, ConvSpec, OutSpec, Point, PointSpec, Source, Zp};
use super::prim;
use super::taps::{TapKind, Taps};
use crate::config::{BlockKind, Fusion, ModelConfig, Norm};
use crate::model::decoder::node_order;
use crate::model::ffa::LEVELS;

/// A residual block: RAFT-Stereo's (conv1, conv2, all ReLU) or ResNet's (convs.i, ReLU on
/// all but the last), an optional 1×1 shortcut conv and the join Add `name.add` (ReLU).
#[derive(Debug, Clone)]
pub struct Block {
    pub name: String,
    pub convs: Vec<Conv>,
    pub downsample: Option<Conv>,
    pub add: Add,
}

impl Block {
    pub fn run(&self, x: &Map, taps: &mut Taps) -> Map {
        let mut y = self.convs[0].run(&[x], taps);
        for c in &self.convs[1..] {
            y = c.run(&[&y], taps);
        }
        let shortcut = self.downsample.as_ref().map(|d| d.run(&[x], taps));
        let out = ops::add(shortcut.as_ref().unwrap_or(x), &y, &self.add.p, true);
        taps.push(&self.name, &out, TapKind::I8);
        out
    }

    pub fn zero_out(&self) -> i64 {
        self.add.p.zo
    }
}

fn run_blocks(blocks: &[Block], x: &Map, taps: &mut Taps) -> Map {
    let mut y = blocks[0].run(x, taps);
    for b in &blocks[1..] {
        y = b.run(&y, taps);
    }
    y
}

/// A context head: an optional residual block and a 3×3 conv.
#[derive(Debug, Clone)]
pub struct Head {
    pub block: Option<Block>,
    pub conv: Conv,
}

impl Head {
    fn run(&self, x: &Map, taps: &mut Taps) -> Map {
        match &self.block {
            Some(b) => {
                let y = b.run(x, taps);
                self.conv.run(&[&y], taps)
            }
            None => self.conv.run(&[x], taps),
        }
    }
}

#[derive(Debug, Clone)]
pub struct ContextLevel {
    /// `….context.<k>.hidden`: the tap of the initial state.
    pub hidden_name: String,
    pub hidden: Head,
    pub context: Head,
    pub zqr: Conv,
}

#[derive(Debug, Clone)]
pub struct Encoder {
    pub stem: Conv,
    /// layer1 … layer5 as built (two blocks each).
    pub layers: Vec<Vec<Block>>,
    pub matching: Option<(Block, Conv)>,
    pub context: Vec<ContextLevel>,
}

impl Encoder {
    /// F1 … F`deepest` of one image.
    fn backbone(&self, image: &Map, deepest: usize, taps: &mut Taps) -> Vec<Map> {
        let mut x = self.stem.run(&[image], taps);
        let mut out = Vec::new();
        for layer in &self.layers[..deepest] {
            x = run_blocks(layer, &x, taps);
            out.push(x.clone());
        }
        out
    }

    fn matching(&self, f3: &Map, taps: &mut Taps) -> Map {
        let (block, conv) = self.matching.as_ref().expect("a stereo encoder");
        let y = block.run(f3, taps);
        conv.run(&[&y], taps)
    }
}

#[derive(Debug, Clone)]
pub struct Gru {
    pub name: String,
    pub convz: Conv,
    pub convr: Conv,
    pub convq: Conv,
    pub hidden: Point,
    pub pool: Option<Point>,
}

#[derive(Debug, Clone)]
pub struct Update {
    pub corr: Point,
    pub flow: Point,
    /// corr1, corr2, flow1, flow2, fuse.
    pub motion: [Conv; 5],
    pub grus: Vec<Gru>,
    pub flow_head: [Conv; 2],
    pub mask_head: [Conv; 2],
    pub sigmoid: Vec<i64>,
    pub tanh: Vec<i64>,
    pub exp: Vec<i64>,
}

#[derive(Debug, Clone)]
pub enum Fuse {
    /// Segmentation only: F^F = the adapted map.
    None,
    Add(Add),
    Conv(Box<Conv>),
}

#[derive(Debug, Clone)]
pub struct Ffa {
    /// `ffa.disparity`, the E^D stem and its stages (joint task only).
    pub disparity: Option<(Point, Conv, Vec<Vec<Block>>)>,
    pub remap: Vec<Conv>,
    pub encode: Vec<Block>,
    pub fuse: Vec<Fuse>,
}

#[derive(Debug, Clone)]
pub struct Node {
    pub up: Conv,
    pub conv1: Conv,
    pub conv2: Conv,
}

#[derive(Debug, Clone)]
pub struct Decoder {
    pub nodes: Vec<Node>,
    pub classifier: Conv,
}

/// The whole int8 network.
#[derive(Debug, Clone)]
pub struct Net {
    pub cfg: ModelConfig,
    pub encoder: Encoder,
    pub update: Option<Update>,
    pub ffa: Option<Ffa>,
    pub decoder: Option<Decoder>,
}

/// Reads the layers in the network's order, tracking every map's zero point so that
/// mismatches (an input read with another padding fill, concat parts of different zero points)
/// are reported.
struct Builder<'s> {
    src: &'s mut dyn Source,
}

impl Builder<'_> {
    #[allow(clippy::too_many_arguments)]
    fn conv(
        &mut self,
        name: &str,
        cin: usize,
        cout: usize,
        k: usize,
        stride: usize,
        z_in: i64,
        out: OutSpec,
    ) -> Result<Conv, RefError> {
        self.src.conv(&ConvSpec {
            name,
            cin,
            cout,
            k,
            stride,
            z_in,
            out,
        })
    }

    fn relu(
        &mut self,
        name: &str,
        cin: usize,
        cout: usize,
        k: usize,
        stride: usize,
        z_in: i64,
    ) -> Result<Conv, RefError> {
        let out = OutSpec::Int8 {
            relu: true,
            zp: Zp::Relu,
        };
        self.conv(name, cin, cout, k, stride, z_in, out)
    }

    /// The zero point of a concat of maps of `zps` (the first; a warning if they differ).
    fn concat(&mut self, name: &str, zps: &[i64]) -> i64 {
        if zps.iter().any(|&z| z != zps[0]) {
            self.src.warn(format!(
                "{name}: the parts of its input concat have zero points {zps:?}"
            ));
        }
        zps[0]
    }

    fn join(
        &mut self,
        name: &str,
        convs: Vec<Conv>,
        downsample: Option<Conv>,
        z_in: i64,
    ) -> Result<Block, RefError> {
        let zx = downsample.as_ref().map_or(z_in, Conv::zero_out);
        let zy = convs[convs.len() - 1].zero_out();
        let add = self.src.add(name, zx, zy, Zp::Relu)?;
        Ok(Block {
            name: name.to_string(),
            convs,
            downsample,
            add,
        })
    }

    fn shortcut(
        &mut self,
        name: &str,
        cin: usize,
        cout: usize,
        stride: usize,
        z_in: i64,
    ) -> Result<Option<Conv>, RefError> {
        if stride == 1 && cin == cout {
            return Ok(None);
        }
        let out = OutSpec::Int8 {
            relu: false,
            zp: Zp::Free,
        };
        let c = self.conv(
            &format!("{name}.downsample.conv"),
            cin,
            cout,
            1,
            stride,
            z_in,
            out,
        )?;
        Ok(Some(c))
    }

    /// RAFT-Stereo's residual block.
    fn residual(
        &mut self,
        name: &str,
        cin: usize,
        cout: usize,
        stride: usize,
        z_in: i64,
    ) -> Result<Block, RefError> {
        let c1 = self.relu(&format!("{name}.conv1"), cin, cout, 3, stride, z_in)?;
        let c2 = self.relu(&format!("{name}.conv2"), cout, cout, 3, 1, c1.zero_out())?;
        let ds = self.shortcut(name, cin, cout, stride, z_in)?;
        self.join(name, vec![c1, c2], ds, z_in)
    }

    /// A ResNet basic or bottleneck block.
    fn resnet(
        &mut self,
        name: &str,
        kind: BlockKind,
        cin: usize,
        width: usize,
        stride: usize,
        z_in: i64,
    ) -> Result<Block, RefError> {
        let cout = kind.out_channels(width);
        let shapes: &[(usize, usize, usize, usize)] = match kind {
            BlockKind::Basic => &[(cin, width, 3, stride), (width, width, 3, 1)],
            BlockKind::Bottleneck => &[
                (cin, width, 1, 1),
                (width, width, 3, stride),
                (width, cout, 1, 1),
            ],
        };
        let mut convs: Vec<Conv> = Vec::new();
        for (i, &(ci, co, k, s)) in shapes.iter().enumerate() {
            let last = i + 1 == shapes.len();
            let out = OutSpec::Int8 {
                relu: !last,
                zp: if last { Zp::Free } else { Zp::Relu },
            };
            let z = convs.last().map_or(z_in, Conv::zero_out);
            convs.push(self.conv(&format!("{name}.convs.{i}"), ci, co, k, s, z, out)?);
        }
        let ds = self.shortcut(name, cin, cout, stride, z_in)?;
        self.join(name, convs, ds, z_in)
    }

    fn encoder(
        &mut self,
        cfg: &ModelConfig,
        prefix: &str,
    ) -> Result<(Encoder, Vec<i64>), RefError> {
        let e = &cfg.encoder;
        let w = e.widths;
        let widths = [w[0], w[1], w[2], w[3], w[3]];
        // The input's padding fill is 0 (docs/int8-scheme.md, "The input").
        let stem = self.relu(
            &format!("{prefix}.stem.conv"),
            3,
            w[0],
            7,
            cfg.layer_stride(0),
            0,
        )?;
        let deepest = (1..=5).rev().find(|&k| cfg.has_layer(k)).unwrap_or(3);
        let (mut cin, mut z) = (w[0], stem.zero_out());
        let mut layers = Vec::new();
        // zf[k − 1]: the zero point of F_k.
        let mut zf = Vec::new();
        for k in 1..=deepest {
            let name = format!("{prefix}.layer{k}");
            let b0 = self.residual(
                &format!("{name}.0"),
                cin,
                widths[k - 1],
                cfg.layer_stride(k),
                z,
            )?;
            let b1 = self.residual(
                &format!("{name}.1"),
                widths[k - 1],
                widths[k - 1],
                1,
                b0.zero_out(),
            )?;
            (cin, z) = (widths[k - 1], b1.zero_out());
            zf.push(z);
            layers.push(vec![b0, b1]);
        }
        let stereo = cfg.task.has_stereo();
        let matching = match stereo {
            true => {
                let block =
                    self.residual(&format!("{prefix}.matching_block"), w[2], w[2], 1, zf[2])?;
                let name = format!("{prefix}.matching_conv");
                let out = OutSpec::Int8 {
                    relu: false,
                    zp: Zp::Sym,
                };
                let conv = self.conv(
                    &name,
                    w[2],
                    e.matching_channels,
                    3,
                    1,
                    block.zero_out(),
                    out,
                )?;
                if conv.zero_out() != 0 {
                    self.src.warn(format!(
                        "{name}.zero: the matching features are symmetric, but z_out = {}",
                        conv.zero_out()
                    ));
                }
                Some((block, conv))
            }
            false => None,
        };
        let hidden = cfg.update.hidden;
        let mut context = Vec::new();
        for k in 0..cfg.stereo_levels() {
            let (cin, z) = (if k == 0 { w[2] } else { w[3] }, zf[2 + k]);
            let level = format!("{prefix}.context.{k}");
            let head = |b: &mut Self, part: &str, out: OutSpec| -> Result<Head, RefError> {
                let name = format!("{level}.{part}");
                let block = match k < 2 {
                    true => Some(b.residual(&format!("{name}.block"), cin, cin, 1, z)?),
                    false => None,
                };
                let zc = block.as_ref().map_or(z, Block::zero_out);
                let conv = b.conv(&format!("{name}.conv"), cin, hidden, 3, 1, zc, out)?;
                Ok(Head { block, conv })
            };
            let h = head(self, "hidden", OutSpec::Q12)?;
            let relu = OutSpec::Int8 {
                relu: true,
                zp: Zp::Relu,
            };
            let c = head(self, "context", relu)?;
            let zqr = self.conv(
                &format!("{level}.zqr"),
                hidden,
                3 * hidden,
                3,
                1,
                c.conv.zero_out(),
                OutSpec::Q12,
            )?;
            context.push(ContextLevel {
                hidden_name: format!("{level}.hidden"),
                hidden: h,
                context: c,
                zqr,
            });
        }
        let enc = Encoder {
            stem,
            layers,
            matching,
            context,
        };
        Ok((enc, zf))
    }

    fn update(&mut self, cfg: &ModelConfig) -> Result<Update, RefError> {
        let u = &cfg.update;
        let (levels, hidden) = (u.gru_levels, u.hidden);
        let sigmoid = self.src.table("tables.sigmoid")?;
        let tanh = self.src.table("tables.tanh")?;
        let exp = self.src.exp_table()?;
        let d = cfg.encoder.matching_channels as f64;
        // Typical magnitudes for the random generator: features ~30, c0 ~ √D·900 plus a
        // mean term.
        let corr_gains = (0..cfg.corr.levels)
            .map(|k| 30.0 / (d.sqrt() * 3600.0 * 2f64.powf(k as f64 / 2.0) * 65536.0))
            .collect();
        let corr = self.src.point(&PointSpec {
            name: "stereo.corr",
            gains: corr_gains,
            zp: Zp::Free,
        })?;
        let mut points = Vec::new();
        for k in 0..levels {
            points.push(self.src.point(&PointSpec {
                name: &format!("stereo.update.grus.{k}.hidden"),
                gains: vec![100.0 / 32768.0],
                zp: Zp::Free,
            })?);
        }
        let zg: Vec<i64> = points.iter().map(|p| p.zero).collect();
        let flow = self.src.point(&PointSpec {
            name: "stereo.flow",
            gains: vec![8.0 / 65536.0],
            zp: Zp::Fixed(zg[0]),
        })?;
        let m = u.motion;
        let p = "stereo.update.motion";
        let corr1 = self.relu(
            &format!("{p}.corr1"),
            cfg.corr.channels(),
            m[0],
            1,
            1,
            corr.zero,
        )?;
        let corr2 = self.relu(&format!("{p}.corr2"), m[0], m[1], 3, 1, corr1.zero_out())?;
        let flow1 = self.relu(&format!("{p}.flow1"), 1, m[2], 7, 1, flow.zero)?;
        let flow2 = self.relu(&format!("{p}.flow2"), m[2], m[3], 3, 1, flow1.zero_out())?;
        let name = format!("{p}.fuse");
        let z = self.concat(&name, &[corr2.zero_out(), flow2.zero_out()]);
        let out = OutSpec::Int8 {
            relu: true,
            zp: Zp::Fixed(zg[0]),
        };
        let fuse = self.conv(&name, m[1] + m[3], u.motion_channels() - 1, 3, 1, z, out)?;
        let mut grus = Vec::new();
        for (k, hidden_point) in points.into_iter().enumerate() {
            let name = format!("stereo.update.grus.{k}");
            let pool = match k {
                0 => None,
                _ => Some(self.src.point(&PointSpec {
                    name: &format!("{name}.pool"),
                    gains: vec![100.0 / (3.0 * 32768.0)],
                    zp: Zp::Fixed(zg[k]),
                })?),
            };
            let mut zps = vec![zg[k]];
            let mut cin = hidden;
            match &pool {
                None => {
                    zps.extend([fuse.zero_out(), flow.zero]);
                    cin += u.motion_channels();
                }
                Some(p) => {
                    zps.push(p.zero);
                    cin += hidden;
                }
            }
            if k + 1 < levels {
                zps.push(zg[k]);
                cin += hidden;
            }
            let z = self.concat(&name, &zps);
            let gate = |b: &mut Self, g: &str| {
                b.conv(&format!("{name}.{g}"), cin, hidden, 3, 1, z, OutSpec::Q12)
            };
            let (convz, convr, convq) = (
                gate(self, "convz")?,
                gate(self, "convr")?,
                gate(self, "convq")?,
            );
            grus.push(Gru {
                name,
                convz,
                convr,
                convq,
                hidden: hidden_point,
                pool,
            });
        }
        let hh = u.head_hidden;
        let f = cfg.factor();
        let head = |b: &mut Self,
                    name: &str,
                    out: usize,
                    k2: usize,
                    spec: OutSpec|
         -> Result<[Conv; 2], RefError> {
            let c1 = b.relu(
                &format!("stereo.update.{name}.conv1"),
                hidden,
                hh,
                3,
                1,
                zg[0],
            )?;
            let c2 = b.conv(
                &format!("stereo.update.{name}.conv2"),
                hh,
                out,
                k2,
                1,
                c1.zero_out(),
                spec,
            )?;
            Ok([c1, c2])
        };
        let flow_head = head(self, "flow_head", 1, 3, OutSpec::Q16)?;
        let logits = OutSpec::Int8 {
            relu: false,
            zp: Zp::Free,
        };
        let mask_head = head(self, "mask_head", 9 * f * f, 1, logits)?;
        Ok(Update {
            corr,
            flow,
            motion: [corr1, corr2, flow1, flow2, fuse],
            grus,
            flow_head,
            mask_head,
            sigmoid,
            tanh,
            exp,
        })
    }

    /// The FFA module; returns it and the zero points of the fused levels.
    fn ffa(&mut self, cfg: &ModelConfig, zf: &[i64]) -> Result<(Ffa, Vec<i64>), RefError> {
        let ch = cfg.level_channels();
        let de = &cfg.ffa.disparity_encoder;
        let joint = cfg.task.has_stereo();
        let disparity = match joint {
            true => {
                let point = self.src.point(&PointSpec {
                    name: "ffa.disparity",
                    // (A random network's disparities are small: 16 px spans the range.)
                    gains: vec![255.0 / (65536.0 * 16.0)],
                    zp: Zp::Fixed(-128),
                })?;
                let p = "ffa.disparity_encoder";
                let stem = self.relu(&format!("{p}.stem"), 1, de.stem, 7, 2, point.zero)?;
                let (mut cin, mut z) = (de.stem, stem.zero_out());
                let mut stages = Vec::new();
                for s in 0..4 {
                    let mut blocks = Vec::new();
                    for b in 0..de.blocks[s] {
                        let stride = if s > 0 && b == 0 { 2 } else { 1 };
                        let name = format!("{p}.stages.{s}.{b}");
                        let block = self.resnet(&name, de.block, cin, de.widths[s], stride, z)?;
                        (cin, z) = (de.block.out_channels(de.widths[s]), block.zero_out());
                        blocks.push(block);
                    }
                    stages.push(blocks);
                }
                Some((point, stem, stages))
            }
            false => None,
        };
        // E^D_l's zero points.
        let ze: Vec<i64> = match &disparity {
            Some((_, stem, stages)) => std::iter::once(stem.zero_out())
                .chain(stages.iter().map(|s| s[s.len() - 1].zero_out()))
                .collect(),
            None => Vec::new(),
        };
        let (mut remap, mut encode, mut fuse, mut zl) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for level in 0..LEVELS {
            let z_adapted = match level {
                0..3 => {
                    let tap = cfg.ffa.taps[level];
                    let stride = if cfg.feature_scale(tap) * 2 == 2 << level {
                        2
                    } else {
                        1
                    };
                    let name = format!("ffa.remap.{level}.conv");
                    let c = self.relu(
                        &name,
                        cfg.feature_channels(tap),
                        ch[level],
                        3,
                        stride,
                        zf[tap - 1],
                    )?;
                    let z = c.zero_out();
                    remap.push(c);
                    z
                }
                _ => {
                    let width = match de.block {
                        BlockKind::Basic => ch[level],
                        BlockKind::Bottleneck => ch[level] / 4,
                    };
                    let name = format!("ffa.encode.{}", level - 3);
                    let b = self.resnet(&name, de.block, ch[level - 1], width, 2, zl[level - 1])?;
                    let z = b.zero_out();
                    encode.push(b);
                    z
                }
            };
            let (f, z) = match (joint, cfg.ffa.fusion) {
                (false, _) => (Fuse::None, z_adapted),
                (true, Fusion::Add) => {
                    let a = self.src.add(
                        &format!("ffa.add.{level}"),
                        z_adapted,
                        ze[level],
                        Zp::Fixed(-128),
                    )?;
                    let z = a.p.zo;
                    (Fuse::Add(a), z)
                }
                (true, Fusion::Concat) => {
                    let name = format!("ffa.fuse.{level}");
                    let zin = self.concat(&name, &[z_adapted, ze[level]]);
                    let out = OutSpec::Int8 {
                        relu: false,
                        zp: Zp::Fixed(-128),
                    };
                    let c = self.conv(&name, 2 * ch[level], ch[level], 1, 1, zin, out)?;
                    let z = c.zero_out();
                    (Fuse::Conv(Box::new(c)), z)
                }
            };
            fuse.push(f);
            zl.push(z);
        }
        let ffa = Ffa {
            disparity,
            remap,
            encode,
            fuse,
        };
        Ok((ffa, zl))
    }

    fn decoder(&mut self, cfg: &ModelConfig, zl: &[i64]) -> Result<Decoder, RefError> {
        let f = cfg.level_channels();
        // zp[i − 1][j]: the zero point of x_{i,j}.
        let mut zp: Vec<Vec<i64>> = zl.iter().map(|&z| vec![z]).collect();
        let mut nodes = Vec::new();
        for (k, (i, j)) in node_order().enumerate() {
            let p = format!("decoder.nodes.{k}");
            let level = zp[i - 1][0];
            let fixed = OutSpec::Int8 {
                relu: true,
                zp: Zp::Fixed(level),
            };
            let up = self.conv(
                &format!("{p}.up.conv"),
                f[i],
                f[i - 1],
                3,
                1,
                zp[i][j - 1],
                fixed,
            )?;
            let name = format!("{p}.conv1.conv");
            let mut parts = zp[i - 1][..j].to_vec();
            parts.push(up.zero_out());
            let z = self.concat(&name, &parts);
            let conv1 = self.relu(&name, (j + 1) * f[i - 1], f[i - 1], 3, 1, z)?;
            let conv2 = self.conv(
                &format!("{p}.conv2.conv"),
                f[i - 1],
                f[i - 1],
                3,
                1,
                conv1.zero_out(),
                fixed,
            )?;
            zp[i - 1].push(conv2.zero_out());
            nodes.push(Node { up, conv1, conv2 });
        }
        let out = OutSpec::Int8 {
            relu: false,
            zp: Zp::Free,
        };
        let classifier = self.conv(
            "decoder.classifier",
            f[0],
            cfg.classes,
            3,
            1,
            zp[0][LEVELS - 1],
            out,
        )?;
        Ok(Decoder { nodes, classifier })
    }
}

impl Net {
    /// Reads every layer of `cfg`'s network from `src`.
    pub fn load(cfg: &ModelConfig, src: &mut dyn Source) -> Result<Net, RefError> {
        cfg.validate().map_err(|e| RefError::Metadata {
            key: "config",
            problem: e.to_string(),
        })?;
        let instance = cfg.encoder.norm == Norm::Instance
            || (cfg.task.has_stereo() && cfg.encoder.matching_norm == Norm::Instance);
        if instance {
            return Err(RefError::Unsupported(
                "instance norm is not in s3m-int8/1 (the `paper` preset's matching head)".into(),
            ));
        }
        let mut b = Builder { src };
        let prefix = if cfg.task.has_stereo() {
            "stereo.encoder"
        } else {
            "encoder"
        };
        let (encoder, zf) = b.encoder(cfg, prefix)?;
        let update = match cfg.task.has_stereo() {
            true => Some(b.update(cfg)?),
            false => None,
        };
        let (ffa, decoder) = match cfg.task.has_semantics() {
            true => {
                let (ffa, zl) = b.ffa(cfg, &zf)?;
                let decoder = b.decoder(cfg, &zl)?;
                (Some(ffa), Some(decoder))
            }
            false => (None, None),
        };
        Ok(Net {
            cfg: cfg.clone(),
            encoder,
            update,
            ffa,
            decoder,
        })
    }
}

/// What one forward pass gives at the padded size.
pub struct Forward {
    pub taps: Taps,
    /// D [1, H', W'], Q16.16.
    pub disparity: Option<Map>,
    /// The classifier's int8 output [classes, H', W'].
    pub logits: Option<Map>,
    pub notes: Vec<String>,
}

impl Net {
    /// The forward pass on the padded input maps (q = v − 128, [3, H', W']).
    pub fn forward(&self, left: &Map, right: &Map) -> Forward {
        let cfg = &self.cfg;
        let mut taps = Taps::default();
        let mut notes = Vec::new();
        let deepest = self.encoder.layers.len();
        let features = self.encoder.backbone(left, deepest, &mut taps);
        let disparity = self.update.as_ref().map(|u| {
            // The core's order: the right image's layer3 and matching features, then the
            // left's matching features, then the context levels.
            let f3r = self
                .encoder
                .backbone(right, 3, &mut taps)
                .pop()
                .expect("layer3");
            let fmap2 = self.encoder.matching(&f3r, &mut taps);
            let fmap1 = self.encoder.matching(&features[2], &mut taps);
            let mut hidden = Vec::new();
            let mut context = Vec::new();
            for (k, level) in self.encoder.context.iter().enumerate() {
                let x = &features[2 + k];
                let pre = level.hidden.run(x, &mut taps);
                let h = lut(&pre, &u.tanh);
                taps.push(&level.hidden_name, &h, TapKind::I16);
                hidden.push(h);
                let c = level.context.run(x, &mut taps);
                let zqr = level.zqr.run(&[&c], &mut taps);
                let n = cfg.update.hidden;
                context.push([0, 1, 2].map(|i| zqr.channels(i * n, n)));
            }
            iterate(
                cfg, u, &fmap1, &fmap2, hidden, &context, &mut taps, &mut notes,
            )
        });
        let logits = match (&self.ffa, &self.decoder) {
            (Some(ffa), Some(decoder)) => {
                let fused = run_ffa(cfg, ffa, &features, disparity.as_ref(), &mut taps);
                Some(run_decoder(decoder, fused, &mut taps))
            }
            _ => None,
        };
        Forward {
            taps,
            disparity,
            logits,
            notes,
        }
    }
}

/// σ or tanh through its table, elementwise (Q3.12 → Q0.15): the gathers on the host, the
/// interpolation's rounding on I64 tensors.
pub fn lut(x: &Map, table: &[i64]) -> Map {
    let n = x.v.len();
    let (mut base, mut slope) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for &v in &x.v {
        let u = prim::sat16(v) + 32768;
        let (j, f) = ((u >> 7) as usize, u & 127);
        if j + 1 < prim::TABLE_LEN {
            base.push(table[j]);
            slope.push((table[j + 1] - table[j]) * f);
        } else {
            base.push(table[prim::TABLE_LEN - 1]);
            slope.push(0);
        }
    }
    let shape = [x.c, x.h, x.w];
    let y = ops::ints(base, shape) + ops::rshr(ops::ints(slope, shape), 7);
    Map::from_tensor(y)
}

/// The pyramid: level k as [h·w, w_k] rows of sums, built while the width allows.
struct Pyramid {
    levels: Vec<(usize, Vec<i64>)>,
}

impl Pyramid {
    fn new(fmap1: &Map, fmap2: &Map, levels: usize) -> Pyramid {
        let mut c = ops::correlation(fmap1, fmap2);
        let mut out = vec![(fmap1.w, c.clone())];
        while out.len() < levels && out[out.len() - 1].0 >= 2 {
            c = ops::halve_columns(c);
            out.push((c.dims()[2], c.clone()));
        }
        Pyramid {
            levels: out.into_iter().map(|(w, t)| (w, ops::host(t))).collect(),
        }
    }
}

/// The lookup at the field F [1, h, w] (docs/int8-scheme.md, "Lookup"), through the
/// `stereo.corr` point: [levels·(2r+1), h, w] int8. Counts the values whose v·m leaves i64.
fn lookup(
    pyr: &Pyramid,
    field: &Map,
    point: &Point,
    radius: usize,
    levels: usize,
    overflows: &mut usize,
) -> Map {
    let (h, w) = (field.h, field.w);
    let taps = 2 * radius + 1;
    let r = radius as i64;
    let mut out = Map::filled(levels * taps, h, w, 0);
    for y in 0..h {
        for x in 0..w {
            let big_x = ((x as i64) << 16) + field.at(0, y, x);
            for k in 0..levels {
                let (m, t) = point.mt[k];
                for d in -r..=r {
                    let v = match pyr.levels.get(k) {
                        Some((wk, c)) => {
                            let xk = big_x >> k;
                            let (i0, f) = (xk >> 16, xk & 0xFFFF);
                            let row = &c[(y * w + x) * wk..(y * w + x + 1) * wk];
                            let at = |i: i64| {
                                if (0..*wk as i64).contains(&i) {
                                    row[i as usize]
                                } else {
                                    0
                                }
                            };
                            at(i0 + d) * (65536 - f) + at(i0 + d + 1) * f
                        }
                        None => 0,
                    };
                    if !prim::fits_i64(v, m) {
                        *overflows += 1;
                    }
                    let q = prim::sat8(prim::requant_wide(v, m, t) + point.zero);
                    let ch = k * taps + (d + r) as usize;
                    out.v[(ch * h + y) * w + x] = q;
                }
            }
        }
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn iterate(
    cfg: &ModelConfig,
    u: &Update,
    fmap1: &Map,
    fmap2: &Map,
    mut hidden: Vec<Map>,
    context: &[[Map; 3]],
    taps: &mut Taps,
    notes: &mut Vec<String>,
) -> Map {
    let levels = hidden.len();
    let pyr = Pyramid::new(fmap1, fmap2, cfg.corr.levels);
    let mut field = Map::filled(1, fmap1.h, fmap1.w, 0);
    let iters = cfg.update.test_iters;
    let mut overflows = 0;
    for i in 0..iters {
        let last = i + 1 == iters;
        let corr = lookup(
            &pyr,
            &field,
            &u.corr,
            cfg.corr.radius,
            cfg.corr.levels,
            &mut overflows,
        );
        taps.push("stereo.corr", &corr, TapKind::I8);
        if cfg.update.slow_fast {
            for n in 1..levels {
                refresh(u, &mut hidden, context, n, taps);
            }
        }
        refresh(u, &mut hidden, context, levels - 1, taps);
        let f8 = u.flow.apply(&field);
        let [corr1, corr2, flow1, flow2, fuse] = &u.motion;
        let c = corr1.run(&[&corr], taps);
        let c = corr2.run(&[&c], taps);
        let f = flow1.run(&[&f8], taps);
        let f = flow2.run(&[&f], taps);
        let motion = fuse.run(&[&c, &f], taps);
        step(u, 0, &mut hidden, context, vec![motion, f8], taps);
        let h8 = u.grus[0].hidden.apply(&hidden[0]);
        let y = u.flow_head[0].run(&[&h8], taps);
        let delta = u.flow_head[1].run(&[&y], taps);
        let mask = last.then(|| {
            let y = u.mask_head[0].run(&[&h8], taps);
            u.mask_head[1].run(&[&y], taps)
        });
        let sum = (field.tensor() + delta.tensor()).clamp(i64::from(i32::MIN), i64::from(i32::MAX));
        field = Map::from_tensor(sum);
        taps.push("stereo.flow", &field, TapKind::I32);
        if let Some(mask) = mask {
            if overflows > 0 {
                notes.push(format!(
                    "stereo.corr: {overflows} lookup products v·m needed more than i64 (the exact i128 path)"
                ));
            }
            let d = convex_upsample(&field, &mask, &u.exp, cfg.factor());
            taps.push("stereo.upsample", &d, TapKind::I32);
            return d;
        }
    }
    unreachable!("test_iters ≥ 1 (validated)")
}

/// The slow-fast passes: the `n` coarsest levels (never level 0), coarse → fine.
fn refresh(u: &Update, hidden: &mut [Map], context: &[[Map; 3]], n: usize, taps: &mut Taps) {
    let levels = hidden.len();
    let first = levels.saturating_sub(n).max(1);
    for k in (first..levels).rev() {
        let pool = u.grus[k]
            .pool
            .as_ref()
            .expect("levels above 0 have a pool point");
        let pooled = pool.apply(&ops::window_sums(&hidden[k - 1]));
        step(u, k, hidden, context, vec![pooled], taps);
    }
}

/// GRU level k from `below` (pool8, or motion and F8) and, if level k + 1 exists, its state
/// resized to level k.
fn step(
    u: &Update,
    k: usize,
    hidden: &mut [Map],
    context: &[[Map; 3]],
    mut parts: Vec<Map>,
    taps: &mut Taps,
) {
    let g = &u.grus[k];
    let h = &hidden[k];
    if k + 1 < hidden.len() {
        let above = ops::bilinear(&hidden[k + 1], h.h, h.w);
        parts.push(g.hidden.apply(&above));
    }
    let h8 = g.hidden.apply(h);
    let gate = |conv: &Conv, first: &Map, c: &Map, table: &[i64], taps: &mut Taps| {
        let inputs: Vec<&Map> = std::iter::once(first).chain(parts.iter()).collect();
        let pre = conv.run(&inputs, taps);
        lut(
            &Map::from_tensor(ops::add_sat16(pre.tensor(), c.tensor())),
            table,
        )
    };
    let [cz, cr, cq] = &context[k];
    let z = gate(&g.convz, &h8, cz, &u.sigmoid, taps);
    let r = gate(&g.convr, &h8, cr, &u.sigmoid, taps);
    let rh = Map::from_tensor(ops::rshr(r.tensor() * h.tensor(), 15));
    let rh8 = g.hidden.apply(&rh);
    let q = gate(&g.convq, &rh8, cq, &u.tanh, taps);
    let new = Map::from_tensor(ops::gru_blend(h.tensor(), z.tensor(), q.tensor()));
    taps.push(&g.name, &new, TapKind::I16);
    hidden[k] = new;
}

/// Convex upsampling of the field (docs/int8-scheme.md): the positive disparity D
/// [1, f·h, f·w], Q16.16.
fn convex_upsample(field: &Map, mask: &Map, exp: &[i64], f: usize) -> Map {
    let (h, w) = (field.h, field.w);
    let (hf, wf) = (f * h, f * w);
    let mut num = vec![0i64; hf * wf];
    let mut den = vec![0i64; hf * wf];
    for y in 0..h {
        for x in 0..w {
            for s in 0..f * f {
                let logit = |k: usize| mask.at(k * f * f + s, y, x);
                let mx = (0..9).map(logit).max().expect("nine logits");
                let (mut n, mut d) = (0i64, 0i64);
                for k in 0..9 {
                    let e = exp[(mx - logit(k)) as usize];
                    let (yy, xx) = (y as i64 + k as i64 / 3 - 1, x as i64 + k as i64 % 3 - 1);
                    let fk = if (0..h as i64).contains(&yy) && (0..w as i64).contains(&xx) {
                        field.at(0, yy as usize, xx as usize)
                    } else {
                        0
                    };
                    n += e * (f as i64 * fk);
                    d += e;
                }
                let at = (y * f + s / f) * wf + x * f + s % f;
                num[at] = n;
                den[at] = d;
            }
        }
    }
    let n = hf * wf;
    let q = ops::div_round(ops::ints(num, [n]), ops::ints(den, [n]));
    // D is Q16.16 i32: the weighted mean of f·F can leave i32 only for a field near i32's
    // limits; it saturates (see the module docs).
    let d = q.neg().clamp(i64::from(i32::MIN), i64::from(i32::MAX));
    Map::new(1, hf, wf, ops::host(d))
}

fn run_ffa(
    cfg: &ModelConfig,
    ffa: &Ffa,
    features: &[Map],
    disparity: Option<&Map>,
    taps: &mut Taps,
) -> Vec<Map> {
    let encoded: Option<Vec<Map>> = ffa.disparity.as_ref().map(|(point, stem, stages)| {
        let d = disparity.expect("the joint task has a disparity");
        let d8 = point.apply(d);
        taps.push(&point.name, &d8, TapKind::I8);
        let stem = stem.run(&[&d8], taps);
        let mut x = ops::max_pool(&stem);
        let mut out = vec![stem];
        for stage in stages {
            x = run_blocks(stage, &x, taps);
            out.push(x.clone());
        }
        out
    });
    let mut fused: Vec<Map> = Vec::with_capacity(LEVELS);
    for level in 0..LEVELS {
        let adapted = match level {
            0..3 => ffa.remap[level].run(&[&features[cfg.ffa.taps[level] - 1]], taps),
            _ => ffa.encode[level - 3].run(&fused[level - 1], taps),
        };
        let out = match (&ffa.fuse[level], &encoded) {
            (Fuse::Add(a), Some(e)) => {
                let y = ops::add(&adapted, &e[level], &a.p, false);
                taps.push(&a.name, &y, TapKind::I8);
                y
            }
            (Fuse::Conv(c), Some(e)) => c.run(&[&adapted, &e[level]], taps),
            _ => adapted,
        };
        fused.push(out);
    }
    fused
}

fn run_decoder(decoder: &Decoder, fused: Vec<Map>, taps: &mut Taps) -> Map {
    let mut grid: Vec<Vec<Map>> = fused.into_iter().map(|x| vec![x]).collect();
    for ((i, j), node) in node_order().zip(&decoder.nodes) {
        let (h, w) = (grid[i - 1][0].h, grid[i - 1][0].w);
        let up = ops::bilinear(&grid[i][j - 1], h, w);
        let up = node.up.run(&[&up], taps);
        let mut parts: Vec<&Map> = grid[i - 1][..j].iter().collect();
        parts.push(&up);
        let x = node.conv1.run(&parts, taps);
        let x = node.conv2.run(&[&x], taps);
        grid[i - 1].push(x);
    }
    let top = &grid[0][LEVELS - 1];
    let up = ops::bilinear(top, 2 * top.h, 2 * top.w);
    decoder.classifier.run(&[&up], taps)
}
