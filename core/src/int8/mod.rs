//! The integer network (docs/int8-scheme.md, scheme `s3m-int8/1`): the one graph of
//! [`crate::net`] in the integer arithmetic [`crate::arith::Int8`], every step in integers
//! from the integers of an int8 weight file: i8 maps with zero points, Q3.12/Q0.15 GRU gates
//! and states, a Q16.16 disparity field, tables for σ, tanh and exp, and one rounding rule per
//! operator. No float is computed before the outputs are written (disparity q/2^16, logits
//! q − z). Its kernels and primitives are in [`ops`]; every layer output the scheme lists is
//! handed to the observer as a tap.

pub mod ops;

#[cfg(test)]
mod tests;

use crate::Error;
use crate::arith::Int8;
use crate::config::Config;
use crate::file::{Precision, WeightFile};
use crate::net::input::Image;
use crate::net::{Observer, Outputs, Stats, infer, plan, validate};

/// Allocation granule of the int8 scratch in bytes: every map starts 16-aligned.
pub const ALIGN: usize = 16;

/// A validated int8 weight file, ready to run. Borrows the file's bytes; nothing is copied.
#[derive(Debug)]
pub struct Int8Model<'a> {
    file: WeightFile<'a>,
}

impl<'a> Int8Model<'a> {
    /// Validates the whole file once: what `WeightFile::parse` checks, that it is an int8 file,
    /// and the presence, dtype, shape and range of every integer the configured network reads
    /// (by planning a forward), and that it reads every tensor of the file.
    pub fn new(bytes: &'a [u8]) -> Result<Self, Error> {
        Self::from_file(WeightFile::parse(bytes)?)
    }

    /// [`Int8Model::new`] of an already parsed file.
    pub fn from_file(file: WeightFile<'a>) -> Result<Self, Error> {
        if file.precision() != Precision::Int8 {
            return Err(Error::BadMetadata { key: "precision" });
        }
        validate::<Int8>(&file)?;
        Ok(Self { file })
    }

    pub fn config(&self) -> &Config {
        self.file.config()
    }

    pub fn file(&self) -> &WeightFile<'a> {
        &self.file
    }

    /// Exact scratch size in bytes for an input of `height` × `width` (a multiple of 16).
    pub fn scratch_bytes(&self, height: usize, width: usize) -> Result<usize, Error> {
        plan::<Int8>(&self.file, height, width)
    }

    /// Exact scratch length in f32 elements (the caller's buffer type) for `height` × `width`.
    pub fn scratch_len(&self, height: usize, width: usize) -> Result<usize, Error> {
        Ok(self.scratch_bytes(height, width)?.div_ceil(4))
    }

    /// Runs the network on a rectified pair (RGB8, same size). Single-threaded, no
    /// allocation, deterministic, integer arithmetic only up to the outputs.
    pub fn infer(
        &self,
        left: &Image,
        right: &Image,
        scratch: &mut [f32],
        outputs: &mut Outputs,
        observer: &mut dyn Observer,
    ) -> Result<Stats, Error> {
        infer::<Int8>(&self.file, (left, right), scratch, outputs, observer)
    }
}
