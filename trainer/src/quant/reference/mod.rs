//! The trainer's integer reference of the int8 network (docs/int8-scheme.md, normative
//! `shared/spec/int8.md`): an implementation of its own — it shares no compute code with the
//! exporter or the core's int8 path, only the geometry (`s3m_core::config`, the input
//! `Padding`) — that the core must match bit for bit.
//!
//! - [`Reference::new`] reads an int8 file (`precision` `int8`, `integer_scheme`
//!   `s3m-int8/1`) with the `safetensors` crate, checks every integer against the scheme and
//!   refuses a file with a tensor the configured network does not read.
//! - [`Reference::run`] gives every tap in forward order and the cropped outputs.
//! - [`random_file`] makes a random int8 file of any config, for tests.
//!
//! Arithmetic: convolutions, window sums, resizes and the correlation volume run in F64 on
//! integer-valued Burn tensors (exact: every partial sum is far below 2^53), every rounding
//! step (requant, rshr, saturation, div_round) on I64 Int tensors. Table lookups, the
//! correlation lookup and the convex-upsampling gathers are scalar loops. Tensors are always
//! created with an explicit F64/I64 dtype: the flex device's process-wide defaults stay f32
//! for everything else in the process.
//!
//! The page's "Clarifications" hold here too: the encoder's tap order is the f32 core's (left
//! stem…deepest layer, right stem…layer3, the right image's matching head, then the left's,
//! then the context levels); the lookup's `v · m` (up to ~96 bits) is computed exactly in
//! i128, and [`RefOutput::notes`] says how often it left i64; X and the lookup columns are
//! i64; D = −div_round(num, den) saturates to i32. Conv and correlation sums are exact
//! (never wrapped): a file whose conv bound K·127·128 + |bias| < 2^31 fails is refused.
//! Zero-point inconsistencies between a map's producer and its readers are reported by
//! [`Reference::warnings`], not refused.

mod net;
pub mod ops;
pub mod params;
pub mod prim;
mod random;
pub mod taps;
#[cfg(test)]
mod tests;

pub use random::{INTEGER_SCHEME, RandomSource, random_file};
pub use taps::{Tap, TapKind};

use crate::config::ModelConfig;
use net::Net;
use ops::Map;
use params::FileSource;
use s3m_core::net::input::Padding;
use safetensors::SafeTensors;

/// Why a file cannot be run by the reference.
#[derive(Debug, thiserror::Error)]
pub enum RefError {
    #[error("not a safetensors file: {0}")]
    Format(String),
    #[error("metadata `{key}`: {problem}")]
    Metadata { key: &'static str, problem: String },
    #[error("tensor `{name}` is missing")]
    Missing { name: String },
    #[error("tensor `{name}` is {got}, the int8 network reads it as {want}")]
    DType {
        name: String,
        want: String,
        got: String,
    },
    #[error("tensor `{name}` has shape {got:?}, the int8 network reads {want:?}")]
    Shape {
        name: String,
        want: Vec<usize>,
        got: Vec<usize>,
    },
    #[error("tensor `{name}`: {problem}")]
    Value { name: String, problem: String },
    #[error("tensor `{name}` is not read by the configured network")]
    Unused { name: String },
    #[error("{0}")]
    Unsupported(String),
}

/// One run's results: the taps in forward order and the outputs at the input's size.
#[derive(Debug, Clone)]
pub struct RefOutput {
    pub taps: Vec<Tap>,
    /// Positive disparity, Q16.16, [H, W] (tasks with stereo).
    pub disparity: Option<Vec<i32>>,
    /// Arg-max class per pixel (ties to the lowest class), [H, W] (tasks with semantics).
    pub labels: Option<Vec<u8>>,
    pub height: usize,
    pub width: usize,
    /// Arithmetic events worth knowing (see the module docs); empty normally.
    pub notes: Vec<String>,
}

/// An int8 network ready to run.
#[derive(Debug)]
pub struct Reference {
    net: Net,
    warnings: Vec<String>,
}

fn metadata_value<'m>(
    md: &'m std::collections::HashMap<String, String>,
    key: &'static str,
) -> Result<&'m str, RefError> {
    md.get(key).map(String::as_str).ok_or(RefError::Metadata {
        key,
        problem: "missing".into(),
    })
}

impl Reference {
    /// Reads an int8 weight file.
    pub fn new(bytes: &[u8]) -> Result<Self, RefError> {
        let (_, meta) =
            SafeTensors::read_metadata(bytes).map_err(|e| RefError::Format(e.to_string()))?;
        let md = meta.metadata().as_ref().ok_or(RefError::Metadata {
            key: "__metadata__",
            problem: "missing".into(),
        })?;
        let precision = metadata_value(md, "precision")?;
        if precision != "int8" {
            return Err(RefError::Metadata {
                key: "precision",
                problem: format!("`{precision}`: the integer reference runs int8 files"),
            });
        }
        let scheme = metadata_value(md, "integer_scheme")?;
        if scheme != INTEGER_SCHEME {
            return Err(RefError::Metadata {
                key: "integer_scheme",
                problem: format!("`{scheme}`: this reference implements {INTEGER_SCHEME}"),
            });
        }
        let cfg: ModelConfig =
            serde_json::from_str(metadata_value(md, "config")?).map_err(|e| {
                RefError::Metadata {
                    key: "config",
                    problem: e.to_string(),
                }
            })?;
        let mut src = FileSource::new(bytes)?;
        let net = Net::load(&cfg, &mut src)?;
        if let Some(name) = src.unused() {
            return Err(RefError::Unused { name });
        }
        Ok(Self {
            net,
            warnings: src.warnings,
        })
    }

    pub fn config(&self) -> &ModelConfig {
        &self.net.cfg
    }

    /// Zero-point inconsistencies of the file (an input read with another padding fill than
    /// its producer's zero point, concat parts with different zero points): the reference
    /// runs the file as it is, but the scheme says these should not happen.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Runs the network on a rectified pair (RGB8, row-major, `height` × `width` each).
    ///
    /// # Panics
    /// If a buffer is not `height · width · 3` bytes or the size is outside the core's range.
    pub fn run(
        &self,
        left_rgb8: &[u8],
        right_rgb8: &[u8],
        height: usize,
        width: usize,
    ) -> RefOutput {
        let pad =
            Padding::new(height, width).unwrap_or_else(|e| panic!("input {width}x{height}: {e}"));
        for (side, image) in [("left", left_rgb8), ("right", right_rgb8)] {
            assert_eq!(
                image.len(),
                height * width * 3,
                "the {side} image is not {width}x{height} RGB8"
            );
        }
        let (left, right) = (input(&pad, left_rgb8), input(&pad, right_rgb8));
        let out = self.net.forward(&left, &right);
        let crop = |m: &Map, c: usize| -> Vec<i64> {
            (0..height)
                .flat_map(|y| {
                    let row = ((c * m.h) + y + pad.top) * m.w + pad.left;
                    m.v[row..row + width].to_vec()
                })
                .collect()
        };
        let disparity = out.disparity.as_ref().map(|d| {
            crop(d, 0)
                .into_iter()
                .map(|v| i32::try_from(v).expect("D is saturated to i32"))
                .collect()
        });
        let labels = out.logits.as_ref().map(|l| {
            let planes: Vec<Vec<i64>> = (0..l.c).map(|c| crop(l, c)).collect();
            (0..height * width)
                .map(|i| {
                    let mut best = 0;
                    for c in 1..l.c {
                        // Strictly greater: ties go to the lowest class.
                        if planes[c][i] > planes[best][i] {
                            best = c;
                        }
                    }
                    best as u8
                })
                .collect()
        });
        RefOutput {
            taps: out.taps.list,
            disparity,
            labels,
            height,
            width,
            notes: out.notes,
        }
    }
}

/// The padded input map: replicate padding as the f32 core, q = v − 128, [3, H', W'].
fn input(pad: &Padding, rgb: &[u8]) -> Map {
    let [hp, wp] = pad.padded;
    let mut v = vec![0; 3 * hp * wp];
    for y in 0..hp {
        let sy = y.saturating_sub(pad.top).min(pad.height - 1);
        for x in 0..wp {
            let sx = x.saturating_sub(pad.left).min(pad.width - 1);
            for c in 0..3 {
                v[(c * hp + y) * wp + x] = i64::from(rgb[(sy * pad.width + sx) * 3 + c]) - 128;
            }
        }
    }
    Map::new(3, hp, wp, v)
}
