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
use crate::file::{Precision, TensorTable, WeightFile};
use crate::net::Model;
use core::ops::Deref;

/// Allocation granule of the int8 scratch in bytes: every map starts 16-aligned.
pub const ALIGN: usize = 16;

/// A validated int8 weight file, ready to run: a [`Model`] known to run the integer network
/// (every [`Model`] method applies). Borrows the file's bytes; nothing is copied.
#[derive(Debug)]
pub struct Int8Model<'a> {
    model: Model<'a>,
}

impl<'a> Int8Model<'a> {
    /// Validates the whole file once, as [`Model::new`], and that it is an int8 file.
    pub fn new(bytes: &'a [u8], table: &'a mut TensorTable) -> Result<Self, Error> {
        Self::from_file(WeightFile::parse(bytes, table)?)
    }

    /// [`Int8Model::new`] of an already parsed file.
    pub fn from_file(file: WeightFile<'a>) -> Result<Self, Error> {
        if file.precision() != Precision::Int8 {
            return Err(Error::BadMetadata { key: "precision" });
        }
        Ok(Self {
            model: Model::from_file(file)?,
        })
    }
}

impl<'a> Deref for Int8Model<'a> {
    type Target = Model<'a>;

    fn deref(&self) -> &Model<'a> {
        &self.model
    }
}
