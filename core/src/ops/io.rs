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
        for (y, row) in labels.chunks_exact_mut(w.max(1)).enumerate().take(h) {
            for (x, label) in row.iter_mut().enumerate() {
                let mut best = f32::NEG_INFINITY;
                *label = 0;
                for c in 0..l.c {
                    let v = crop(l, c, y)?.get(x).copied().ok_or(Error::LAYOUT)?;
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
