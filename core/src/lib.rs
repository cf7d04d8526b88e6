#![no_std]
#![deny(unsafe_code)]
//! S3M-Net inference core: `#![no_std]`, never `alloc`, no panics on any input.
//!
//! This crate holds everything that must run inside a vehicle's ECU image: the class tables of
//! the datasets the network is trained on and the paper's evaluation metrics (Sect. IV-C,
//! s3m decisions 14–15). The forward pass joins it in later modules. All errors are values
//! of [`Error`].

pub mod classes;
pub mod config;
pub mod error;
pub mod name;
pub mod metrics;

pub use error::{Error, Shape};

/// Largest image side the core accepts (both sides), so sizes never overflow.
pub const MAX_SIDE: usize = 8192;
