//! An s3m weight file into the trainer's Burn network, for `s3m bench` (the trainer has no
//! loader of its own: it exports, and reloads burnpack checkpoints).
//!
//! The header is read with serde_json ([`Header`], independent of the core's reader), every
//! tensor widened to f32 (F16 files included: Burn then computes in f32 with exactly the
//! weights the file holds, as the core does) and applied by module path with burn-store's
//! `ModuleSnapshot::apply`, which is what `load_from(&mut SafetensorsStore)` does underneath.
//! The store itself is not used: burn's `safetensors` feature is not enabled in this
//! workspace (the trainer needs only `store`), and enabling it here would rebuild Burn and the
//! trainer separately for the tools; the store would also keep F16 tensors as F16 parameters.

use crate::inspect::Header;
use burn::store::ModuleSnapshot;
use burn::store::burn_pack::{DType, Tensor as PackTensor};
use burn::tensor::TensorData;
use s3m_trainer::model::network::S3mNet;

/// Loads the weights of an s3m weight file (`bytes`) into `model`, which must have the
/// file's config: every tensor of the model must be in the file with its shape, and every
/// tensor of the file must belong to the model.
pub fn load_weights(mut model: S3mNet, bytes: &[u8]) -> Result<S3mNet, String> {
    let header = Header::parse(bytes)?;
    let mut tensors = Vec::with_capacity(header.tensors.len());
    for t in &header.tensors {
        let data = header
            .data(bytes, t)
            .ok_or_else(|| format!("tensor `{}`: data outside the file", t.name))?;
        let elements: usize = t.shape.iter().product();
        let size = match t.dtype.as_str() {
            "F32" => 4,
            "F16" => 2,
            other => {
                return Err(format!(
                    "tensor `{}`: dtype {other} is not F32 or F16",
                    t.name
                ));
            }
        };
        if data.len() != elements * size {
            return Err(format!(
                "tensor `{}`: {} bytes do not hold shape {:?} of {}",
                t.name,
                data.len(),
                t.shape,
                t.dtype
            ));
        }
        let values: Vec<f32> = match size {
            4 => data
                .as_chunks::<4>()
                .0
                .iter()
                .map(|b| f32::from_le_bytes(*b))
                .collect(),
            _ => data
                .as_chunks::<2>()
                .0
                .iter()
                .map(|b| half::f16::from_le_bytes(*b).to_f32())
                .collect(),
        };
        let bytes = TensorData::new(values, t.shape.clone()).into_bytes();
        tensors.push(PackTensor::new(
            t.name.clone(),
            DType::F32,
            t.shape.clone(),
            None,
            bytes,
        ));
    }
    let result = model.apply(tensors, None, None, false);
    if !result.errors.is_empty() || !result.missing.is_empty() || !result.unused.is_empty() {
        let mut problems: Vec<String> = result.errors.iter().map(|e| e.to_string()).collect();
        problems.extend(
            result
                .missing
                .iter()
                .map(|(name, _)| format!("`{name}` missing from the file")),
        );
        problems.extend(
            result
                .unused
                .iter()
                .map(|name| format!("`{name}` is not a tensor of the model")),
        );
        let n = problems.len();
        problems.truncate(5);
        return Err(format!(
            "the file does not fit the network ({n} problems): {}",
            problems.join("; ")
        ));
    }
    Ok(model)
}
