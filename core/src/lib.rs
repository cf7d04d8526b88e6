#![no_std]
#![deny(unsafe_code)]
#![cfg_attr(
    not(test),
    deny(
        clippy::indexing_slicing,
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic
    )
)]
// Errors carry the tensor name inline (there is no allocator to hold it elsewhere); they are
// returned once per layer, never per element, so their size costs nothing measurable.
#![allow(clippy::result_large_err)]
//! S3M-Net inference core: `#![no_std]`, never `alloc`, no panics on any input.
//!
//! This crate holds everything that must run inside a vehicle's ECU image: the weight-file
//! reader ([`file`]), the network's geometry ([`config`]), the forward pass written once
//! ([`net`]: one module per concept of the paper, over one scratch stack, [`arena`]) in two
//! arithmetics ([`arith`]: f32 over the kernels in [`ops`], and the integer scheme of
//! docs/int8-scheme.md over [`int8::ops`]), the class tables and the paper's evaluation
//! metrics (Sect. IV-C, decisions 14–15). All errors are values of [`Error`].

pub mod arena;
pub mod arith;
pub mod classes;
pub mod config;
pub mod error;
pub mod exec;
pub mod file;
pub mod int8;
pub mod metrics;
pub mod name;
pub mod net;
pub mod ops;

pub use error::{Error, Shape, Site};
pub use file::TensorTable;
pub use int8::Int8Model;
pub use net::input::Image;
pub use net::{Model, Observer, Outputs, Stage, Stats, TapData};

/// Largest image side the core accepts (both sides), so sizes never overflow.
pub const MAX_SIDE: usize = 8192;
