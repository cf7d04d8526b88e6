//! The S3M-Net network in Burn, one module per concept of the paper.

pub mod blocks;
pub mod corr;
pub mod decoder;
pub mod encoder;
pub mod ffa;
pub mod network;
pub mod stereo;
pub mod update;
pub mod upsample;
