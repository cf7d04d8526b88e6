//! What the exporter quantises (docs/int8-scheme.md "The network"): every conv with the tensor
//! it reads, the norm folded into it and what it writes; every add; every requant point; and
//! which int8 tensors must share one scale (the inputs of every concatenation: decoder nodes,
//! GRU inputs, concat fusion).
//!
//! The plan is not a second description of the network: [`derive`] collects it from the
//! core's describing walk of the float file ([`Model::describe`]), the graph the core runs,
//! so a change of topology is made once, in the core. Int8 tensors are named by their tap
//! where they have one; the GRU inputs of level k are `stereo.update.grus.<k>.input`.

use s3m_core::arith::{ConvOut, QuantOp};
use s3m_core::config::Norm;
use s3m_core::{Model, Observer, Stage};
use std::collections::BTreeSet;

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

/// Why a config has no s3m-int8/1 network.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{0} uses instance norm, which s3m-int8/1 does not define (docs/int8-scheme.md); \
     train with batch norm there to export int8"
)]
pub struct Unsupported(pub &'static str);

/// Names the describing walk's tensors and collects its operations into a [`Plan`] (each
/// layer once, however often the walk runs it).
struct Sink {
    plan: Plan,
    /// The int8 tensor of each id the walk handed out.
    names: Vec<String>,
    convs: BTreeSet<String>,
    adds: BTreeSet<String>,
    points: BTreeSet<String>,
    error: Option<Unsupported>,
}

impl Sink {
    fn name(&self, id: u32) -> String {
        self.names.get(id as usize).cloned().unwrap_or_default()
    }

    fn point(&mut self, point: Point) -> String {
        let output = point.output();
        if self.points.insert(point.name()) {
            self.plan.points.push(point);
        }
        output
    }

    fn cover(&mut self, tensor: String, cover: Cover) {
        let entry = (tensor, cover);
        if !self.plan.covers.contains(&entry) {
            self.plan.covers.push(entry);
        }
    }

    fn conv(&mut self, c: Conv, inputs: &[u32]) -> String {
        let output = match &c.out {
            Out::Int8 { tensor, .. } => tensor.clone(),
            // Wide outputs are no int8 tensor; later ops never read them by id.
            Out::Q12 | Out::Q16 => c.name.clone(),
        };
        if self.convs.insert(c.name.clone()) {
            for &other in inputs.get(1..).unwrap_or_default() {
                let pair = (c.input.clone(), self.name(other));
                if pair.0 != pair.1 && !self.plan.same.contains(&pair) {
                    self.plan.same.push(pair);
                }
            }
            self.plan.convs.push(c);
        }
        output
    }

    /// The tensor `op` writes (its name for the ids of later operations).
    fn op(&mut self, op: &QuantOp) -> String {
        match *op {
            QuantOp::Input => INPUT.into(),
            QuantOp::Conv {
                name,
                inputs,
                norm,
                out,
                factor,
            } => {
                let norm = match norm {
                    Some((_, Norm::Instance)) => {
                        self.error
                            .get_or_insert(Unsupported(instance_norm_owner(name)));
                        None
                    }
                    Some((n, Norm::Batch)) => Some(n.to_string()),
                    Some((_, Norm::None)) | None => None,
                };
                let out = match out {
                    ConvOut::Int8 { relu } => Out::Int8 {
                        tensor: name.into(),
                        relu,
                    },
                    ConvOut::Q12 => Out::Q12,
                    ConvOut::Q16 => Out::Q16,
                };
                let input = inputs.first().map_or_else(String::new, |&i| self.name(i));
                let conv = Conv {
                    name: name.into(),
                    input,
                    norm,
                    out,
                    factor: f64::from(factor),
                };
                self.conv(conv, inputs)
            }
            QuantOp::Add { name, x, y, relu } => {
                if self.adds.insert(name.into()) {
                    self.plan.adds.push(Add {
                        name: name.into(),
                        x: self.name(x),
                        y: self.name(y),
                        relu,
                    });
                }
                name.into()
            }
            QuantOp::Corr {
                fmap,
                levels,
                channels,
            } => {
                let fmap = self.name(fmap);
                if !self.plan.symmetric.contains(&fmap) {
                    self.plan.symmetric.push(fmap.clone());
                }
                self.point(Point::Corr {
                    fmap,
                    levels,
                    channels,
                })
            }
            QuantOp::Flow => {
                let input = self.point(Point::Flow);
                self.cover(input.clone(), Cover::Tap("stereo.flow".into()));
                input
            }
            QuantOp::Hidden { level } => {
                let input = self.point(Point::Hidden(level_index(level)));
                self.cover(input.clone(), Cover::Range(-1.0, 1.0));
                input
            }
            QuantOp::Pool { level } => self.point(Point::Pool(level_index(level))),
            QuantOp::Disparity { max } => self.point(Point::Disparity {
                max: f64::from(max),
            }),
        }
    }
}

/// k of `stereo.update.grus.<k>`.
fn level_index(level: &str) -> usize {
    level
        .rsplit('.')
        .next()
        .and_then(|k| k.parse().ok())
        .unwrap_or(0)
}

/// The config field whose instance norm conv `name` would need folded (s3m-int8/1 folds only
/// batch norm).
fn instance_norm_owner(name: &str) -> &'static str {
    match name.contains("matching") {
        true => "the matching head (encoder.matching_norm)",
        false => "the encoder (encoder.norm)",
    }
}

impl Observer for Sink {
    fn stage(&mut self, _: Stage) {}

    fn quantised(&mut self, op: &QuantOp<'_>) -> u32 {
        let name = self.op(op);
        self.names.push(name);
        (self.names.len() - 1) as u32
    }
}

/// Why a float file has no quantisation plan.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Unsupported(#[from] Unsupported),
    #[error("the core's walk of the float file: {0}")]
    /// The core's error, as text (it is large: it carries a tensor name inline).
    Walk(String),
}

/// The plan of the float network in `model`, from the core's describing walk of the one
/// graph ([`Model::describe`]).
pub fn derive(model: &Model) -> Result<Plan, PlanError> {
    let mut sink = Sink {
        plan: Plan {
            stereo: model.config().task.has_stereo(),
            ..Plan::default()
        },
        names: Vec::new(),
        convs: BTreeSet::new(),
        adds: BTreeSet::new(),
        points: BTreeSet::new(),
        error: None,
    };
    let mut scratch = vec![
        0.0f32;
        model
            .describe_len()
            .map_err(|e| PlanError::Walk(e.to_string()))?
    ];
    model
        .describe(&mut scratch, &mut sink)
        .map_err(|e| PlanError::Walk(e.to_string()))?;
    match sink.error {
        Some(e) => Err(e.into()),
        None => Ok(sink.plan),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Preset, Task};
    use crate::export::{Precision, export};
    use s3m_core::classes::VKITTI2;

    fn plan_of(preset: Preset, edit: impl Fn(&mut crate::config::ModelConfig)) -> Plan {
        let mut cfg = preset.config(VKITTI2.len());
        edit(&mut cfg);
        let device = burn::tensor::Device::flex();
        let net = crate::model::network::S3mNet::new(&cfg, &device).unwrap();
        let file = export(&net, &VKITTI2, Precision::F32);
        derive(&Model::new(&file, &mut s3m_core::TensorTable::new()).unwrap()).unwrap()
    }

    fn conv<'p>(plan: &'p Plan, name: &str) -> &'p Conv {
        plan.convs.iter().find(|c| c.name == name).unwrap()
    }

    #[test]
    fn the_walk_names_what_each_layer_reads_and_writes() {
        let p = plan_of(Preset::Tiny, |_| {});
        let m = conv(&p, "stereo.encoder.matching_conv");
        assert_eq!(m.input, "stereo.encoder.matching_block");
        assert_eq!(
            m.out,
            Out::Int8 {
                tensor: m.name.clone(),
                relu: false
            }
        );
        let stem = conv(&p, "stereo.encoder.stem.conv");
        assert_eq!(
            (stem.input.as_str(), stem.norm.as_deref()),
            (INPUT, Some("stereo.encoder.stem.norm"))
        );
        assert_eq!(conv(&p, "stereo.update.flow_head.conv2").out, Out::Q16);
        assert_eq!(conv(&p, "stereo.update.mask_head.conv2").factor, 0.25);
        assert_eq!(
            conv(&p, "stereo.update.grus.1.convz").input,
            "stereo.update.grus.1.input"
        );
        assert_eq!(conv(&p, "stereo.update.motion.corr1").input, "stereo.corr");
        assert_eq!(
            conv(&p, "ffa.disparity_encoder.stem").input,
            "ffa.disparity"
        );
        assert_eq!(conv(&p, "decoder.nodes.0.conv1.conv").input, "ffa.add.0");
        for pair in [
            ("stereo.update.motion.corr2", "stereo.update.motion.flow2"),
            ("ffa.add.0", "decoder.nodes.0.up.conv"),
        ] {
            assert!(p.same.contains(&(pair.0.into(), pair.1.into())), "{pair:?}");
        }
        let points: Vec<String> = p.points.iter().map(Point::name).collect();
        for n in [
            "stereo.corr",
            "stereo.flow",
            "stereo.update.grus.0.hidden",
            "stereo.update.grus.1.pool",
            "ffa.disparity",
        ] {
            assert!(points.contains(&n.to_string()), "{n} in {points:?}");
        }
        assert_eq!(p.symmetric, ["stereo.encoder.matching_conv"]);
        // Each layer once, though the walk runs the right image and every iteration again.
        let mut names: Vec<&str> = p.convs.iter().map(|c| c.name.as_str()).collect();
        let n = names.len();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), n);
        assert!(p.stereo);
        let seg = plan_of(Preset::Tiny, |c| c.task = Task::SegmentationOnly);
        assert!(!seg.stereo && seg.points.is_empty());
        assert_eq!(conv(&seg, "encoder.stem.conv").input, INPUT);
    }

    #[test]
    fn instance_norm_is_refused_naming_its_field() {
        type Edit = fn(&mut crate::config::ModelConfig);
        let edits: [(&str, Edit); 2] = [
            ("encoder.norm", |c| c.encoder.norm = Norm::Instance),
            ("encoder.matching_norm", |c| {
                c.encoder.matching_norm = Norm::Instance
            }),
        ];
        for (field, edit) in edits {
            let mut cfg = Preset::Tiny.config(VKITTI2.len());
            edit(&mut cfg);
            let net =
                crate::model::network::S3mNet::new(&cfg, &burn::tensor::Device::flex()).unwrap();
            let file = export(&net, &VKITTI2, Precision::F32);
            let e = derive(&Model::new(&file, &mut s3m_core::TensorTable::new()).unwrap())
                .unwrap_err()
                .to_string();
            assert!(e.contains(field), "{field}: {e}");
        }
    }
}
