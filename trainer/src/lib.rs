//! The training side of s3m: datasets in their real formats (and, in later issues, the Burn
//! network, the SCG loss, training, calibration and export).

pub mod data;
