//! The pair in, the results out: checks, normalisation with the file's stored transform,
//! replicate padding to a multiple of 32 split evenly (decision 6), cropping back and the
//! arg-max labels.

use crate::arena::{Map, view};
use crate::config::{Config, PAD_MULTIPLE};
use crate::file::Normalisation;
use crate::net::Outputs;
use crate::net::blocks::Ctx;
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
            return Err(Error::InputSize {
                width,
                height,
                bytes: 0,
            });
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

/// The padded, normalised [3, H', W'] input map of `image` (planning when `None`).
pub fn load(
    ctx: &mut Ctx,
    pad: &Padding,
    image: Option<&Image>,
    norm: Normalisation,
) -> Result<Map<f32>, Error> {
    let [hp, wp] = pad.padded;
    let m = ctx.arena.alloc::<f32>(3, hp, wp)?;
    let Some(image) = image else { return Ok(m) };
    let dst = ctx.arena.get_mut(m)?;
    for y in 0..hp {
        let sy = y.saturating_sub(pad.top).min(pad.height - 1);
        for x in 0..wp {
            let sx = x.saturating_sub(pad.left).min(pad.width - 1);
            let px = image
                .rgb
                .get((sy * pad.width + sx) * 3..)
                .ok_or(Error::Layout)?;
            for c in 0..3 {
                let v = f32::from(px.get(c).copied().ok_or(Error::Layout)?);
                dst[(c * hp + y) * wp + x] = v * norm.scale + norm.offset;
            }
        }
    }
    Ok(m)
}

/// Crops the padded maps back to the input and writes the requested outputs.
pub fn write_outputs(
    ctx: &mut Ctx,
    pad: &Padding,
    disparity: Option<Map<f32>>,
    logits: Option<Map<f32>>,
    out: &mut Outputs,
) -> Result<(), Error> {
    let (h, w, [_, wp]) = (pad.height, pad.width, pad.padded);
    let buf = ctx.arena.in_use();
    let crop = |m: Map<f32>, c: usize, y: usize| -> Result<&[f32], Error> {
        let plane = view(buf, m)?
            .get(c * m.plane()..(c + 1) * m.plane())
            .ok_or(Error::Layout)?;
        let start = (y + pad.top) * wp + pad.left;
        plane.get(start..start + w).ok_or(Error::Layout)
    };
    if let (Some(d), Some(dst)) = (disparity, out.disparity.as_deref_mut()) {
        for (y, row) in dst.chunks_exact_mut(w).enumerate().take(h) {
            row.copy_from_slice(crop(d, 0, y)?);
        }
    }
    let Some(l) = logits else { return Ok(()) };
    if let Some(dst) = out.logits.as_deref_mut() {
        for (i, row) in dst.chunks_exact_mut(w).enumerate() {
            row.copy_from_slice(crop(l, i / h, i % h)?);
        }
    }
    if let Some(labels) = out.labels.as_deref_mut() {
        for (y, row) in labels.chunks_exact_mut(w).enumerate().take(h) {
            for (x, label) in row.iter_mut().enumerate() {
                let mut best = f32::NEG_INFINITY;
                *label = 0;
                for c in 0..l.c {
                    let v = crop(l, c, y)?.get(x).copied().ok_or(Error::Layout)?;
                    // The first maximum wins, as Burn's argmax; NaN never wins.
                    if v > best {
                        best = v;
                        *label = c as u8;
                    }
                }
            }
        }
    }
    Ok(())
}
