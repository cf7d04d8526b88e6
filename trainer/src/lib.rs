//! The training side of s3m: the S3M-Net network in Burn, augmentation, the SCG loss, training
//! and checkpoints, export (f32/f16), public weights in (PyTorch checkpoints), int8 calibration and export, and the independent integer
//! reference. Datasets are read by `s3m-data`.

pub mod augment;
pub mod config;
pub mod device;
pub mod export;
pub mod forward;
pub mod golden;
pub mod import;
pub mod inspect;
pub mod loss;
pub mod model;
pub mod quant;
pub mod train;

/// The CPU device of the integer reference and of `bench --forward`'s Burn row: burn-flex,
/// always built (training and evaluation take `--device`: [`device::DeviceSpec`]).
pub fn cpu_device() -> burn::tensor::Device {
    burn::tensor::Device::flex()
}
