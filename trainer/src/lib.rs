//! The training side of s3m: the S3M-Net network in Burn, augmentation, the SCG loss, training
//! and checkpoints, export (f32/f16), int8 calibration and export, and the independent integer
//! reference. Datasets are read by `s3m-data`.

pub mod augment;
pub mod config;
pub mod export;
pub mod forward;
pub mod golden;
pub mod inspect;
pub mod loss;
pub mod model;
pub mod quant;
pub mod train;

/// The CPU device training and evaluation run on: burn-flex, or burn-ndarray (deprecated in
/// Burn 0.22) when the crate is built with the `ndarray` feature — inference only, since its
/// bilinear interpolation has no backward pass in 0.22.1 (measured: training panics there).
pub fn cpu_device() -> burn::tensor::Device {
    #[cfg(feature = "ndarray")]
    #[allow(deprecated)]
    let device = burn::tensor::Device::ndarray();
    #[cfg(not(feature = "ndarray"))]
    let device = burn::tensor::Device::flex();
    device
}
