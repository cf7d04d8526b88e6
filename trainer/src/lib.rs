//! The training side of s3m: datasets in their real formats, the S3M-Net network in Burn
//! (and, in later issues, the SCG loss, training, calibration and export).

pub mod augment;
pub mod config;
pub mod data;
pub mod export;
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
