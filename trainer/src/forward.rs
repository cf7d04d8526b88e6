//! The trainer's Burn forward next to the core, for `s3m-train bench --forward`: `s3m bench`'s
//! table with one more engine ([`BurnF32`]) and the MACs per size.
//!
//! [`load_weights`] puts an s3m weight file into the trainer's Burn network (the trainer has
//! no loader of its own: it exports, and reloads burnpack checkpoints). The header is read on
//! the host side ([`Header`], independent of the core's reader), every tensor widened to f32 (F16 files included: Burn then computes in f32 with exactly the
//! weights the file holds, as the core does) and applied by module path with burn-store's
//! `ModuleSnapshot::apply`, which is what `load_from(&mut SafetensorsStore)` does underneath.
//! The store itself is not used: burn's `safetensors` feature is not enabled in this
//! workspace (the trainer needs only `store`), and enabling it here would rebuild Burn and the
//! trainer separately for the tools; the store would also keep F16 tensors as F16 parameters.

use crate::config::ModelConfig;
use crate::model::network::{Mode, S3mNet};
use crate::train::batch::normalise;
use burn::store::ModuleSnapshot;
use burn::store::burn_pack::{DType, Tensor as PackTensor};
use burn::tensor::{Device, Tensor, TensorData};
use image::RgbImage;
use s3m::CliError;
use s3m::bench::{Engine, Extra};
use s3m_data::weights::Header;
use safetensors::Dtype;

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
        let size = match t.dtype {
            Dtype::F32 => 4,
            Dtype::F16 => 2,
            other => {
                return Err(format!(
                    "tensor `{}`: dtype {other} is not F32 or F16 (an int8 file runs on the core only: \
                     give it as --quant)",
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

/// The trainer's Burn forward (test mode), inside a one-thread rayon pool: burn-flex sizes
/// its parallel work by `rayon::current_num_threads()`, which is 1 there.
pub struct BurnF32 {
    pub net: S3mNet,
    pub device: Device,
    pub pool: rayon::ThreadPool,
}

impl BurnF32 {
    /// The network of the file's config with the file's weights.
    pub fn new(bytes: &[u8], config: &ModelConfig) -> Result<Self, CliError> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
        let device = crate::cpu_device();
        let net = pool.install(|| -> Result<S3mNet, CliError> {
            let net = S3mNet::new(config, &device).map_err(|e| e.to_string())?;
            Ok(load_weights(net, bytes)?)
        })?;
        Ok(Self { net, device, pool })
    }
}

impl Engine for BurnF32 {
    fn name(&self) -> String {
        "burn f32".into()
    }

    fn run(&mut self, left: &RgbImage, right: &RgbImage) -> Result<Option<Vec<f32>>, CliError> {
        let (w, h) = (left.width() as usize, left.height() as usize);
        let (net, device) = (&self.net, &self.device);
        self.pool.install(|| {
            let tensor = |img: &RgbImage| {
                Tensor::<4>::from_data(TensorData::new(normalise(img), [1, 3, h, w]), device)
            };
            let out = net.forward(tensor(left), tensor(right), Mode::Test);
            out.disparity()
                .map(|d| {
                    d.clone()
                        .into_data()
                        .try_to_vec::<f32>()
                        .map_err(|e| format!("burn: {e:?}").into())
                })
                .transpose()
        })
    }
}

/// `s3m bench`'s additions for a float file: the Burn engine, and the MACs at each size.
pub fn bench_extra(bytes: &[u8], header: &Header) -> Result<Extra<'static>, CliError> {
    let config: ModelConfig = header.meta_json("config")?;
    let engine = BurnF32::new(bytes, &config)?;
    let size_note = move |w: usize, h: usize| -> Result<String, CliError> {
        let macs = crate::inspect::macs(&config, h, w, &crate::cpu_device())
            .map_err(|e| format!("MACs at {w}x{h}: {e}"))?;
        Ok(format!(
            "{:.2} GMAC per frame ({:.2} G per GRU iteration)",
            macs.total as f64 / 1e9,
            macs.per_iteration as f64 / 1e9
        ))
    };
    Ok(Extra {
        engines: vec![Box::new(engine)],
        size_note: Box::new(size_note),
    })
}
