//! The f32 network's pair in and results out: normalisation with the file's stored transform
//! on the replicate padding, cropping back and the arg-max labels.

use crate::Error;
use crate::arena::{Arena, Map, copy_slice, view};
use crate::file::Normalisation;
use crate::net::Outputs;
use crate::net::input::{Image, Padding};

/// The padded, normalised [3, H', W'] input map of `image` (planning when `None`).
pub fn load(
    arena: &mut Arena,
    pad: &Padding,
    image: Option<&Image>,
    norm: Normalisation,
) -> Result<Map<f32>, Error> {
    let [hp, wp] = pad.padded;
    let m = arena.alloc::<f32>(3, hp, wp)?;
    let Some(image) = image else { return Ok(m) };
    let dst = arena.get_mut(m)?;
    for y in 0..hp {
        let sy = y.saturating_sub(pad.top).min(pad.height - 1);
        for x in 0..wp {
            let sx = x.saturating_sub(pad.left).min(pad.width - 1);
            let px = image
                .rgb
                .get((sy * pad.width + sx) * 3..)
                .ok_or(Error::LAYOUT)?;
            for c in 0..3 {
                let v = f32::from(px.get(c).copied().ok_or(Error::LAYOUT)?);
                *dst.get_mut((c * hp + y) * wp + x).ok_or(Error::LAYOUT)? =
                    v * norm.scale + norm.offset;
            }
        }
    }
    Ok(m)
}

/// Columns of the label map whose argmax runs together (their best logits on the stack).
const LABEL_BLOCK: usize = 64;

/// Crops the padded maps back to the input and writes the requested outputs.
pub fn write_outputs(
    arena: &Arena,
    pad: &Padding,
    disparity: Option<Map<f32>>,
    logits: Option<Map<f32>>,
    out: &mut Outputs,
) -> Result<(), Error> {
    let (h, w, [_, wp]) = (pad.height, pad.width, pad.padded);
    let buf = arena.in_use();
    let crop = |m: Map<f32>, c: usize, y: usize| -> Result<&[f32], Error> {
        let plane = view(buf, m)?
            .get(c * m.plane()..(c + 1) * m.plane())
            .ok_or(Error::LAYOUT)?;
        let start = (y + pad.top) * wp + pad.left;
        plane.get(start..start + w).ok_or(Error::LAYOUT)
    };
    if let (Some(d), Some(dst)) = (disparity, out.disparity.as_deref_mut()) {
        for (y, row) in dst.chunks_exact_mut(w.max(1)).enumerate().take(h) {
            copy_slice(row, crop(d, 0, y)?)?;
        }
    }
    let Some(l) = logits else { return Ok(()) };
    if let Some(dst) = out.logits.as_deref_mut() {
        for (i, row) in dst.chunks_exact_mut(w.max(1)).enumerate() {
            copy_slice(row, crop(l, i / h.max(1), i % h.max(1))?)?;
        }
    }
    if let Some(labels) = out.labels.as_deref_mut() {
        // A block of columns at a time, each class's row cropped once for the block (per
        // pixel, the crop cost more than the comparison).
        let mut best = [f32::NEG_INFINITY; LABEL_BLOCK];
        for (y, row) in labels.chunks_exact_mut(w.max(1)).enumerate().take(h) {
            for (i, block) in row.chunks_mut(LABEL_BLOCK).enumerate() {
                block.fill(0);
                best.fill(f32::NEG_INFINITY);
                for c in 0..l.c {
                    let logits = crop(l, c, y)?.get(i * LABEL_BLOCK..).ok_or(Error::LAYOUT)?;
                    for ((label, best), &v) in block.iter_mut().zip(&mut best).zip(logits) {
                        // The first maximum wins, as Burn's argmax; NaN never wins.
                        if v > *best {
                            *best = v;
                            *label = c as u8;
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::vec;
    use std::vec::Vec;

    /// Labels of cropped logits wider than two blocks, with ties, NaN and −∞, against the
    /// arg-max one pixel at a time (the first maximum wins, NaN never does, class 0 where
    /// nothing beats −∞).
    #[test]
    fn labels_are_the_first_maximum_of_each_pixel_in_the_crop() {
        let (classes, h, w) = (5, 3, 2 * LABEL_BLOCK + 9);
        let pad = Padding {
            height: h,
            width: w,
            top: 2,
            left: 7,
            padded: [h + 4, w + 11],
        };
        let [hp, wp] = pad.padded;
        // Five classes over four finite values: every pixel without NaN or −∞ has a tie.
        let value = |c: usize, i: usize| match (i * 7919 + c * 13) % 29 {
            0 => f32::NAN,
            1 => f32::NEG_INFINITY,
            k => (k % 4) as f32,
        };
        let logits: Vec<f32> = (0..classes * hp * wp)
            .map(|i| value(i / (hp * wp), i))
            .collect();
        let mut buf = vec![0.0f32; logits.len() + 16];
        let mut arena = Arena::new(&mut buf, 4);
        let l = arena.put::<f32>((classes, hp, wp), &logits);
        let mut labels = vec![9u8; h * w];
        let mut out = Outputs {
            disparity: None,
            labels: Some(&mut labels),
            logits: None,
        };
        write_outputs(&arena, &pad, None, Some(l), &mut out).unwrap();
        for y in 0..h {
            for x in 0..w {
                let at = |c: usize| logits[(c * hp + y + pad.top) * wp + x + pad.left];
                let (mut want, mut best) = (0, f32::NEG_INFINITY);
                for c in 0..classes {
                    if at(c) > best {
                        (want, best) = (c, at(c));
                    }
                }
                assert_eq!(usize::from(labels[y * w + x]), want, "pixel ({x}, {y})");
            }
        }
        assert!(labels.iter().any(|&c| c > 0), "labels vary");
    }
}
