//! The training side of s3m: datasets in their real formats, the S3M-Net network in Burn
//! (and, in later issues, the SCG loss, training, calibration and export).

pub mod augment;
pub mod config;
pub mod data;
pub mod loss;
pub mod model;
pub mod train;
