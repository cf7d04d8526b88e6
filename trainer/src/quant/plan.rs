//! What the exporter quantises, walked from the config in the float network's order and with
//! its tensor paths (docs/int8-scheme.md "The network"): every conv with the tensor it reads,
//! the norm folded into it and what it writes; every add; every requant point; and which
//! int8 tensors must share one scale (concat inputs, GRU inputs, decoder levels).
//!
//! Int8 tensors are named by their tap where they have one; the GRU inputs of level k are
//! `stereo.update.grus.<k>.input`.

use s3m_core::config::{BlockKind, Config, Fusion, Norm};
use s3m_core::net::decoder::node_order;
use s3m_core::net::encoder::deepest_layer;
use s3m_core::net::ffa::LEVELS;
use std::collections::BTreeMap;

/// The network input (fixed scale 2/255, zero point −0.5; docs/int8-scheme.md "The input").
pub const INPUT: &str = "input";

/// What a conv writes.
#[derive(Debug, Clone, PartialEq)]
pub enum Out {
    /// An int8 tensor (by name), after a ReLU or not.
    Int8 { tensor: String, relu: bool },
    /// Q3.12 (GRU gates, context terms, the hidden head before tanh).
    Q12,
    /// Q16.16 (the disparity field's update).
    Q16,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Conv {
    /// The conv's path (its `.weight` in the float file).
    pub name: String,
    /// The int8 tensor it reads (all inputs of a concat share it, see [`Plan::same`]).
    pub input: String,
    /// The BatchNorm folded into it (its path, without `.batch`), if any.
    pub norm: Option<String>,
    pub out: Out,
    /// A constant factor on the conv's output in the float network (the mask head's 0.25).
    pub factor: f64,
}

/// A residual join (ReLU) or the FFA's fusion add (none).
#[derive(Debug, Clone, PartialEq)]
pub struct Add {
    pub name: String,
    pub x: String,
    pub y: String,
    pub relu: bool,
}

/// Requant points: a wide tensor into an int8 one.
#[derive(Debug, Clone, PartialEq)]
pub enum Point {
    /// `stereo.corr`: the lookup's i64 blends of level sums of fmap·fmap.
    Corr {
        fmap: String,
        levels: usize,
        channels: usize,
    },
    /// `stereo.flow`: the Q16.16 field into level 0's GRU inputs.
    Flow,
    /// `grus.<k>.hidden`: a Q0.15 state into level k's GRU inputs.
    Hidden(usize),
    /// `grus.<k>.pool`: 3×3 window sums of level k − 1's Q0.15 state into level k's inputs.
    Pool(usize),
    /// `ffa.disparity`: the Q16.16 disparity over max_disparity into E^D's input.
    Disparity { max: f64 },
}

impl Point {
    /// The point's tensor path prefix in the weight file.
    pub fn name(&self) -> String {
        match self {
            Point::Corr { .. } => "stereo.corr".into(),
            Point::Flow => "stereo.flow".into(),
            Point::Hidden(k) => format!("{}.hidden", gru(*k)),
            Point::Pool(k) => format!("{}.pool", gru(*k)),
            Point::Disparity { .. } => "ffa.disparity".into(),
        }
    }

    /// The int8 tensor it writes.
    pub fn output(&self) -> String {
        match self {
            Point::Corr { .. } => "stereo.corr".into(),
            Point::Flow => gru_input(0),
            Point::Hidden(k) | Point::Pool(k) => gru_input(*k),
            Point::Disparity { .. } => "ffa.disparity".into(),
        }
    }
}

/// The quantisation plan of one config.
#[derive(Debug, Clone, Default)]
pub struct Plan {
    pub convs: Vec<Conv>,
    pub adds: Vec<Add>,
    pub points: Vec<Point>,
    /// Pairs of int8 tensors that share one scale and zero point.
    pub same: Vec<(String, String)>,
    /// Real ranges a tensor must cover beyond what calibration saw (the GRU inputs hold a
    /// state in [−1, 1]), and taps whose calibrated range it covers (the field, for level 0).
    pub covers: Vec<(String, Cover)>,
    /// Int8 tensors quantised symmetrically (the matching features).
    pub symmetric: Vec<String>,
    /// Whether the network has a stereo branch (tables, mask, field).
    pub stereo: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Cover {
    Range(f64, f64),
    Tap(String),
}

fn gru(k: usize) -> String {
    format!("stereo.update.grus.{k}")
}

fn gru_input(k: usize) -> String {
    format!("{}.input", gru(k))
}

/// Which tensors the float file holds (so optional projections are found, not re-derived).
pub trait Tensors {
    fn has(&self, name: &str) -> bool;
}

impl<T> Tensors for BTreeMap<String, T> {
    fn has(&self, name: &str) -> bool {
        self.contains_key(name)
    }
}

struct Walk<'a> {
    plan: Plan,
    file: &'a dyn Tensors,
}

impl Walk<'_> {
    fn conv(&mut self, name: &str, input: &str, norm: Option<String>, relu: bool) -> String {
        self.plan.convs.push(Conv {
            name: name.into(),
            input: input.into(),
            norm,
            out: Out::Int8 {
                tensor: name.into(),
                relu,
            },
            factor: 1.0,
        });
        name.into()
    }

    fn conv_q(&mut self, name: &str, input: &str, out: Out) {
        self.plan.convs.push(Conv {
            name: name.into(),
            input: input.into(),
            norm: None,
            out,
            factor: 1.0,
        });
    }

    fn same(&mut self, a: &str, b: &str) {
        self.plan.same.push((a.into(), b.into()));
    }

    fn add(&mut self, name: &str, x: &str, y: &str, relu: bool) -> String {
        self.plan.adds.push(Add {
            name: name.into(),
            x: x.into(),
            y: y.into(),
            relu,
        });
        name.into()
    }

    /// The block's projection shortcut if the file has one, else its input.
    fn shortcut(&mut self, block: &str, x: &str, norm: Option<String>) -> String {
        let conv = format!("{block}.downsample.conv");
        match self.file.has(&format!("{conv}.weight")) {
            true => self.conv(&conv, x, norm, false),
            false => x.into(),
        }
    }

    /// RAFT-Stereo's residual block `b`.
    fn residual_block(&mut self, b: &str, x: &str, norm: Norm) -> String {
        let n = |s: &str| folded(norm, format!("{b}.{s}"));
        let y = self.conv(&format!("{b}.conv1"), x, n("norm1"), true);
        let y = self.conv(&format!("{b}.conv2"), &y, n("norm2"), true);
        let s = self.shortcut(b, x, n("downsample.norm"));
        self.add(b, &s, &y, true)
    }

    /// torchvision's basic/bottleneck block `b` (BN after every conv).
    fn resnet_block(&mut self, b: &str, x: &str, kind: BlockKind) -> String {
        let convs = match kind {
            BlockKind::Basic => 2,
            BlockKind::Bottleneck => 3,
        };
        let mut y = x.to_string();
        for i in 0..convs {
            let norm = Some(format!("{b}.norms.{i}"));
            y = self.conv(&format!("{b}.convs.{i}"), &y, norm, i + 1 < convs);
        }
        let s = self.shortcut(b, x, Some(format!("{b}.downsample.norm")));
        self.add(b, &s, &y, true)
    }
}

/// The norm path to fold, or none for `Norm::None` (instance norm is refused by [`plan`]).
fn folded(norm: Norm, path: String) -> Option<String> {
    (norm == Norm::Batch).then_some(path)
}

/// Why a config has no s3m-int8/1 network.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{0} uses instance norm, which s3m-int8/1 does not define (docs/int8-scheme.md); \
     train with batch norm there to export int8"
)]
pub struct Unsupported(pub &'static str);

/// The plan of `cfg`, reading optional tensors' presence from `file`.
pub fn plan(cfg: &Config, file: &dyn Tensors) -> Result<Plan, Unsupported> {
    if cfg.encoder.norm == Norm::Instance {
        return Err(Unsupported("the encoder (encoder.norm)"));
    }
    if cfg.task.has_stereo() && cfg.encoder.matching_norm == Norm::Instance {
        return Err(Unsupported("the matching head (encoder.matching_norm)"));
    }
    let mut w = Walk {
        plan: Plan {
            stereo: cfg.task.has_stereo(),
            ..Plan::default()
        },
        file,
    };
    let p = if cfg.task.has_stereo() {
        "stereo.encoder"
    } else {
        "encoder"
    };
    let norm = cfg.encoder.norm;
    // Shared maps F1…F5 (the right image runs the same layers, so the same tensors).
    let mut x = w.conv(
        &format!("{p}.stem.conv"),
        INPUT,
        folded(norm, format!("{p}.stem.norm")),
        true,
    );
    let mut layers = Vec::new();
    for k in 1..=deepest_layer(cfg) {
        for b in 0..2 {
            x = w.residual_block(&format!("{p}.layer{k}.{b}"), &x, norm);
        }
        layers.push(x.clone());
    }
    if cfg.task.has_stereo() {
        stereo(&mut w, cfg, p, &layers);
    }
    if cfg.task.has_semantics() {
        let fused = ffa(&mut w, cfg, &layers, cfg.task.has_stereo());
        decoder(&mut w, fused);
    }
    Ok(w.plan)
}

fn stereo(w: &mut Walk, cfg: &Config, p: &str, layers: &[String]) {
    let mb = w.residual_block(
        &format!("{p}.matching_block"),
        &layers[2],
        cfg.encoder.matching_norm,
    );
    let fmap = w.conv(&format!("{p}.matching_conv"), &mb, None, false);
    w.plan.symmetric.push(fmap.clone());
    let levels = cfg.update.gru_levels;
    for k in 0..levels {
        let l = format!("{p}.context.{k}");
        let head = |w: &mut Walk, name: &str| match k < 2 {
            true => w.residual_block(&format!("{name}.block"), &layers[2 + k], cfg.encoder.norm),
            false => layers[2 + k].clone(),
        };
        let x = head(w, &format!("{l}.hidden"));
        w.conv_q(&format!("{l}.hidden.conv"), &x, Out::Q12);
        let x = head(w, &format!("{l}.context"));
        let c = w.conv(&format!("{l}.context.conv"), &x, None, true);
        w.conv_q(&format!("{l}.zqr"), &c, Out::Q12);
    }
    w.plan.points.push(Point::Corr {
        fmap,
        levels: cfg.corr.levels,
        channels: cfg.encoder.matching_channels,
    });
    w.plan.points.push(Point::Flow);
    let u = "stereo.update";
    let corr = w.conv(&format!("{u}.motion.corr1"), "stereo.corr", None, true);
    let corr = w.conv(&format!("{u}.motion.corr2"), &corr, None, true);
    let flow = w.conv(&format!("{u}.motion.flow1"), &gru_input(0), None, true);
    let flow = w.conv(&format!("{u}.motion.flow2"), &flow, None, true);
    w.same(&corr, &flow);
    let fuse = w.conv(&format!("{u}.motion.fuse"), &corr, None, true);
    w.same(&fuse, &gru_input(0));
    w.plan
        .covers
        .push((gru_input(0), Cover::Tap("stereo.flow".into())));
    for k in 0..levels {
        let input = gru_input(k);
        w.plan.covers.push((input.clone(), Cover::Range(-1.0, 1.0)));
        w.plan.points.push(Point::Hidden(k));
        if k > 0 {
            w.plan.points.push(Point::Pool(k));
        }
        for gate in ["convz", "convr", "convq"] {
            w.conv_q(&format!("{}.{gate}", gru(k)), &input, Out::Q12);
        }
    }
    for head in ["flow_head", "mask_head"] {
        let y = w.conv(&format!("{u}.{head}.conv1"), &gru_input(0), None, true);
        match head {
            "flow_head" => w.conv_q(&format!("{u}.{head}.conv2"), &y, Out::Q16),
            _ => {
                let name = format!("{u}.{head}.conv2");
                w.conv(&name, &y, None, false);
                // RAFT's ×0.25 "to balance gradients" is part of the logits.
                w.plan.convs.last_mut().expect("just pushed").factor = 0.25;
            }
        }
    }
}

/// The FFA module; returns the fused maps F^F_1..5.
fn ffa(w: &mut Walk, cfg: &Config, layers: &[String], joint: bool) -> Vec<String> {
    let e = &cfg.ffa.disparity_encoder;
    let mut encoded = Vec::new();
    if joint {
        w.plan.points.push(Point::Disparity {
            max: f64::from(cfg.max_disparity),
        });
        let d = "ffa.disparity_encoder";
        let stem = w.conv(
            &format!("{d}.stem"),
            "ffa.disparity",
            Some(format!("{d}.stem_norm")),
            true,
        );
        // The max pool keeps the stem's scale.
        encoded.push(stem.clone());
        let mut x = stem;
        for s in 0..4 {
            for b in 0..e.blocks[s] {
                x = w.resnet_block(&format!("{d}.stages.{s}.{b}"), &x, e.block);
            }
            encoded.push(x.clone());
        }
    }
    let mut fused: Vec<String> = Vec::new();
    for level in 0..LEVELS {
        let adapted = match level {
            0..3 => {
                let tap = cfg.ffa.taps[level];
                let name = format!("ffa.remap.{level}");
                w.conv(
                    &format!("{name}.conv"),
                    &layers[tap - 1],
                    Some(format!("{name}.norm")),
                    true,
                )
            }
            _ => w.resnet_block(
                &format!("ffa.encode.{}", level - 3),
                &fused[level - 1],
                e.block,
            ),
        };
        let out = match (joint, cfg.ffa.fusion) {
            (false, _) => adapted,
            (true, Fusion::Add) => w.add(
                &format!("ffa.add.{level}"),
                &adapted,
                &encoded[level],
                false,
            ),
            (true, Fusion::Concat) => {
                w.same(&adapted, &encoded[level]);
                w.conv(&format!("ffa.fuse.{level}"), &adapted, None, false)
            }
        };
        fused.push(out);
    }
    fused
}

/// The dense-skip decoder: every map of level i shares x_{i,0}'s scale.
fn decoder(w: &mut Walk, fused: Vec<String>) {
    // grid[i − 1][j] = x_{i,j}
    let mut grid: Vec<Vec<String>> = fused.into_iter().map(|f| vec![f]).collect();
    for (k, (i, j)) in node_order().enumerate() {
        let node = format!("decoder.nodes.{k}");
        let below = grid[i][j - 1].clone();
        let level = grid[i - 1][0].clone();
        let up = w.conv(
            &format!("{node}.up.conv"),
            &below,
            Some(format!("{node}.up.norm")),
            true,
        );
        w.same(&up, &level);
        let x = w.conv(
            &format!("{node}.conv1.conv"),
            &level,
            Some(format!("{node}.conv1.norm")),
            true,
        );
        let x = w.conv(
            &format!("{node}.conv2.conv"),
            &x,
            Some(format!("{node}.conv2.norm")),
            true,
        );
        w.same(&x, &level);
        grid[i - 1].push(x);
    }
    let top = grid[0][LEVELS - 1].clone();
    w.conv("decoder.classifier", &top, None, false);
}
