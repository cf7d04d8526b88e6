//! Public weights in: PyTorch checkpoints (`.pth`/`.pt`, read by burn-store's
//! `pytorch_reader`, no PyTorch needed) mapped onto s3m's modules. Every tensor of the target
//! module is matched by name and shape before anything is applied, and a file that does not
//! fit is refused with each missing, reshaped and unexpected tensor named ([`Mismatch`]).
//!
//! - [`resnet`]: E^D from a torchvision ImageNet ResNet (decision 3).
//! - [`raft_stereo`]: the stereo branch from a RAFT-Stereo checkpoint.
//! - [`run`]: either or both written as a run (`s3m-train import`).

pub mod raft_stereo;
pub mod resnet;
pub mod run;

use burn::module::Module;
use burn::store::ModuleSnapshot;
use burn::store::burn_pack::{DType as PackDType, Tensor as PackTensor};
use burn::store::pytorch_reader::{DType, PytorchReader, Tensor as TorchTensor};
use burn::tensor::TensorData;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::{Path, PathBuf};

/// A checkpoint's tensors by name. Names are the file's `state_dict()` names, with the
/// wrappers real checkpoints carry taken off: a top-level `state_dict` or `model` key and
/// DataParallel's `module.` prefix (each only when every tensor has it).
pub struct Checkpoint {
    pub path: PathBuf,
    tensors: BTreeMap<String, TorchTensor>,
}

impl Checkpoint {
    pub fn open(path: &Path) -> Result<Self, String> {
        let reader = PytorchReader::new(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut tensors: BTreeMap<String, TorchTensor> =
            reader.into_tensors().into_iter().collect();
        for prefix in ["state_dict.", "model.", "module."] {
            if tensors.keys().all(|k| k.starts_with(prefix)) {
                tensors = tensors
                    .into_iter()
                    .map(|(k, t)| (k[prefix.len()..].to_string(), t))
                    .collect();
            }
        }
        if tensors.is_empty() {
            return Err(format!("{}: holds no tensors", path.display()));
        }
        Ok(Self {
            path: path.to_path_buf(),
            tensors,
        })
    }

    pub fn shape(&self, name: &str) -> Option<&[usize]> {
        self.tensors.get(name).map(TorchTensor::shape)
    }

    /// The tensors by name, for edits before an import (a module renamed, say).
    pub fn tensors_mut(&mut self) -> &mut BTreeMap<String, TorchTensor> {
        &mut self.tensors
    }

    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.tensors.keys().map(String::as_str)
    }

    /// The tensor `name` widened to f32 (files of f64, f32, f16 or bf16).
    pub fn read_f32(&self, name: &str) -> Result<Vec<f32>, String> {
        let t = self
            .tensors
            .get(name)
            .ok_or_else(|| format!("{}: no tensor `{name}`", self.path.display()))?;
        let bytes = t
            .read()
            .map_err(|e| format!("{}: {e}", self.path.display()))?;
        let values = match t.dtype() {
            DType::F32 => bytes
                .as_chunks::<4>()
                .0
                .iter()
                .map(|b| f32::from_le_bytes(*b))
                .collect(),
            DType::F64 => bytes
                .as_chunks::<8>()
                .0
                .iter()
                .map(|b| f64::from_le_bytes(*b) as f32)
                .collect(),
            DType::F16 => bytes
                .as_chunks::<2>()
                .0
                .iter()
                .map(|b| half::f16::from_le_bytes(*b).to_f32())
                .collect(),
            DType::BF16 => bytes
                .as_chunks::<2>()
                .0
                .iter()
                .map(|b| half::bf16::from_le_bytes(*b).to_f32())
                .collect(),
            other => {
                return Err(format!(
                    "{}: tensor `{name}` is {other:?}, not a float",
                    self.path.display()
                ));
            }
        };
        Ok(values)
    }
}

/// Where one tensor of the target module comes from.
pub struct Source {
    /// The checkpoint's name for it.
    pub name: String,
    /// The shape the file must give it.
    pub shape: Vec<usize>,
    pub transform: Transform,
}

/// How a file's tensor becomes the module's.
pub enum Transform {
    /// As it is.
    Copy,
    /// Summed over dimension 1 (input channels) down to one channel: a 3-channel stem
    /// applied to a grey image replicated to RGB computes exactly this.
    SumInputs,
    /// Dimension 0 (output channels) rebuilt: entry i is the file's row `pick[i]`, or zeros.
    Rows(Vec<Option<usize>>),
    /// Dimension 1 (input channels) rebuilt the same way.
    Inputs(Vec<Option<usize>>),
}

impl Transform {
    /// The module's values and shape from the file's.
    fn apply(&self, values: Vec<f32>, shape: &[usize]) -> (Vec<f32>, Vec<usize>) {
        let mut out = shape.to_vec();
        let values = match self {
            Transform::Copy => values,
            Transform::SumInputs => {
                out[1] = 1;
                sum_dim1(&values, shape)
            }
            Transform::Rows(pick) => {
                out[0] = pick.len();
                select(&values, shape, 0, pick)
            }
            Transform::Inputs(pick) => {
                out[1] = pick.len();
                select(&values, shape, 1, pick)
            }
        };
        (values, out)
    }
}

/// Why a checkpoint does not fit a module: every problem, by the checkpoint's names.
#[derive(Debug, Default, PartialEq)]
pub struct Mismatch {
    /// Needed by the module, absent from the file, with the shape it needs.
    pub missing: Vec<(String, Vec<usize>)>,
    /// In both, with the file's shape and the needed one.
    pub reshaped: Vec<(String, Vec<usize>, Vec<usize>)>,
    /// In the file, used by nothing (and not among the tensors the import ignores).
    pub unexpected: Vec<(String, Vec<usize>)>,
}

impl Mismatch {
    fn is_empty(&self) -> bool {
        self.missing.is_empty() && self.reshaped.is_empty() && self.unexpected.is_empty()
    }
}

impl fmt::Display for Mismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (name, shape) in &self.missing {
            write!(f, "\n  missing    `{name}` (needs {shape:?})")?;
        }
        for (name, file, needed) in &self.reshaped {
            write!(
                f,
                "\n  reshaped   `{name}`: the file has {file:?}, needs {needed:?}"
            )?;
        }
        for (name, shape) in &self.unexpected {
            write!(f, "\n  unexpected `{name}` {shape:?}")?;
        }
        Ok(())
    }
}

/// Matches `module`'s tensors (paths relative to it) with `ckpt` through `source`, and
/// returns the problems; `ignored` names the file's tensors the import leaves out on purpose.
pub fn check<M: Module>(
    module: &M,
    ckpt: &Checkpoint,
    source: impl Fn(&str, &[usize]) -> Source,
    ignored: impl Fn(&str) -> bool,
) -> (Vec<(String, Source)>, Mismatch) {
    let mut plan = Vec::new();
    let mut bad = Mismatch::default();
    let mut used = BTreeSet::new();
    for t in module.collect(None, None, false) {
        let src = source(&t.name, t.shape.as_slice());
        match ckpt.shape(&src.name) {
            None => bad.missing.push((src.name.clone(), src.shape.clone())),
            Some(s) if s != src.shape.as_slice() => {
                bad.reshaped
                    .push((src.name.clone(), s.to_vec(), src.shape.clone()))
            }
            Some(_) => {}
        }
        used.insert(src.name.clone());
        plan.push((t.name, src));
    }
    for name in ckpt.names() {
        if !used.contains(name) && !ignored(name) {
            let shape = ckpt.shape(name).unwrap_or_default().to_vec();
            bad.unexpected.push((name.to_string(), shape));
        }
    }
    (plan, bad)
}

/// Loads `ckpt` into `module` (whose tensors are named relative to it) as `source` maps them,
/// or names every tensor that does not fit; `what` names the target in the message.
pub fn load<M: Module>(
    mut module: M,
    ckpt: &Checkpoint,
    what: &str,
    source: impl Fn(&str, &[usize]) -> Source,
    ignored: impl Fn(&str) -> bool,
) -> Result<M, String> {
    let (plan, bad) = check(&module, ckpt, source, ignored);
    if !bad.is_empty() {
        let n = bad.missing.len() + bad.reshaped.len() + bad.unexpected.len();
        return Err(format!(
            "{} does not fit {what} ({n} problems):{bad}",
            ckpt.path.display()
        ));
    }
    let mut tensors = Vec::with_capacity(plan.len());
    for (path, src) in plan {
        let (values, shape) = src.transform.apply(ckpt.read_f32(&src.name)?, &src.shape);
        let bytes = TensorData::new(values, shape.clone()).into_bytes();
        tensors.push(PackTensor::new(path, PackDType::F32, shape, None, bytes));
    }
    let result = module.apply(tensors, None, None, false);
    match result.errors.first() {
        Some(e) => Err(format!("{}: {e}", ckpt.path.display())),
        None => Ok(module),
    }
}

/// Sums a row-major tensor of `shape` over its dimension 1.
fn sum_dim1(values: &[f32], shape: &[usize]) -> Vec<f32> {
    let inner: usize = shape[2..].iter().product();
    values
        .chunks(shape[1] * inner)
        .flat_map(|outer| (0..inner).map(move |i| outer.iter().skip(i).step_by(inner).sum::<f32>()))
        .collect()
}

/// A row-major tensor of `shape` rebuilt along `dim`: index i takes the file's `pick[i]`, or
/// zeros.
fn select(values: &[f32], shape: &[usize], dim: usize, pick: &[Option<usize>]) -> Vec<f32> {
    let inner: usize = shape[dim + 1..].iter().product();
    values
        .chunks(shape[dim] * inner)
        .flat_map(|outer| {
            pick.iter().flat_map(move |p| match p {
                Some(i) => outer[i * inner..(i + 1) * inner].to_vec(),
                None => vec![0.0; inner],
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::{select, sum_dim1};

    #[test]
    fn select_rebuilds_one_dimension_from_picks_and_zeros() {
        // [2, 3, 1]: rows (1,2,3), (4,5,6).
        let v = [1., 2., 3., 4., 5., 6.];
        assert_eq!(
            select(&v, &[2, 3, 1], 0, &[Some(1), None]),
            vec![4., 5., 6., 0., 0., 0.]
        );
        assert_eq!(
            select(&v, &[2, 3, 1], 1, &[Some(2), None, Some(0)]),
            vec![3., 0., 1., 6., 0., 4.]
        );
    }

    #[test]
    fn sum_dim1_adds_the_input_channels_of_each_output_channel() {
        // [2, 3, 1, 2]: out 0 has channels (1,2), (3,4), (5,6); out 1 (10,20), (30,40), (50,60).
        let v = [1., 2., 3., 4., 5., 6., 10., 20., 30., 40., 50., 60.];
        assert_eq!(sum_dim1(&v, &[2, 3, 1, 2]), vec![9., 12., 90., 120.]);
    }
}
