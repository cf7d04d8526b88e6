//! The pair in, the results out, as both arithmetics share them: the images, their checks,
//! and the replicate padding to a multiple of 32 split evenly (decision 6). Each arithmetic
//! loads the padded pair and writes the cropped outputs its own way (`ops::io`,
//! `int8::ops::io`).

use crate::config::{Config, PAD_MULTIPLE};
use crate::net::Outputs;
use crate::{Error, MAX_SIDE};

/// One rectified RGB8 image, row-major, 3 bytes per pixel.
#[derive(Debug, Clone, Copy)]
pub struct Image<'i> {
    pub width: usize,
    pub height: usize,
    pub rgb: &'i [u8],
}

/// The input size and its padding to multiples of 32.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Padding {
    pub height: usize,
    pub width: usize,
    pub top: usize,
    pub left: usize,
    pub padded: [usize; 2],
}

/// (before, padded size) of one side.
fn split(n: usize) -> (usize, usize) {
    let padded = n.div_ceil(PAD_MULTIPLE) * PAD_MULTIPLE;
    ((padded - n) / 2, padded)
}

impl Padding {
    pub fn new(height: usize, width: usize) -> Result<Self, Error> {
        if !(1..=MAX_SIDE).contains(&height) || !(1..=MAX_SIDE).contains(&width) {
            return Err(Error::ImageSides { width, height });
        }
        let ((top, hp), (left, wp)) = (split(height), split(width));
        Ok(Self {
            height,
            width,
            top,
            left,
            padded: [hp, wp],
        })
    }

    pub fn pixels(&self) -> usize {
        self.height * self.width
    }
}

/// Both images of one size with whole RGB8 buffers.
pub fn check_pair(left: &Image, right: &Image) -> Result<Padding, Error> {
    for im in [left, right] {
        if im
            .width
            .checked_mul(im.height)
            .and_then(|n| n.checked_mul(3))
            != Some(im.rgb.len())
        {
            return Err(Error::InputSize {
                width: im.width,
                height: im.height,
                bytes: im.rgb.len(),
            });
        }
    }
    if (left.width, left.height) != (right.width, right.height) {
        return Err(Error::PairMismatch {
            left: [left.width, left.height],
            right: [right.width, right.height],
        });
    }
    Padding::new(left.height, left.width)
}

/// Output buffers of the input's size.
pub fn check_outputs(pad: &Padding, cfg: &Config, out: &Outputs) -> Result<(), Error> {
    let n = pad.pixels();
    let check = |what, expected: usize, got: Option<usize>| match got {
        Some(got) if got != expected => Err(Error::OutputSize {
            what,
            expected,
            got,
        }),
        _ => Ok(()),
    };
    check("disparity", n, out.disparity.as_ref().map(|d| d.len()))?;
    check("labels", n, out.labels.as_ref().map(|d| d.len()))?;
    check(
        "logits",
        cfg.classes * n,
        out.logits.as_ref().map(|d| d.len()),
    )
}
