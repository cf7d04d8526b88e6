//! The pair in and the results out of the int8 network: q = v − 128 per RGB channel on the
//! f32 path's replicate padding, and the cropped outputs (disparity q/2^16, logits q − z,
//! labels the arg-max of the int8 logits).

use crate::Error;
use crate::arena::{Arena, Map, view};
use crate::int8::ops::eltwise::argmax;
use crate::net::Outputs;
use crate::net::input::{Image, Padding};

/// Source row/column of padded index `i` (replicate padding, as `ops::io::load`).
fn source(i: usize, before: usize, n: usize) -> usize {
    i.saturating_sub(before).min(n.saturating_sub(1))
}

/// The padded [3, H', W'] int8 input of `image` (planning when `None`).
pub fn load(arena: &mut Arena, pad: &Padding, image: Option<&Image>) -> Result<Map<i8>, Error> {
    let [hp, wp] = pad.padded;
    let m = arena.alloc::<i8>(3, hp, wp)?;
    let Some(image) = image else { return Ok(m) };
    let dst = arena.get_mut(m)?;
    for y in 0..hp {
        let sy = source(y, pad.top, pad.height);
        for x in 0..wp {
            let sx = source(x, pad.left, pad.width);
            let at = (sy * pad.width + sx) * 3;
            let px = image.rgb.get(at..at + 3).ok_or(Error::LAYOUT)?;
            for (c, &v) in px.iter().enumerate() {
                *dst.get_mut((c * hp + y) * wp + x).ok_or(Error::LAYOUT)? = (v ^ 0x80) as i8;
            }
        }
    }
    Ok(m)
}

/// Crops the padded maps back to the input and writes the requested outputs.
pub fn write_outputs(
    arena: &Arena,
    pad: &Padding,
    disparity: Option<Map<i32>>,
    logits: Option<(Map<i8>, i32)>,
    out: &mut Outputs,
) -> Result<(), Error> {
    let (h, w, [_, wp]) = (pad.height, pad.width, pad.padded);
    let buf = arena.in_use();
    // Row y of channel c of a padded map, cropped.
    let start = |y: usize| (y + pad.top) * wp + pad.left;
    if let (Some(d), Some(dst)) = (disparity, out.disparity.as_deref_mut()) {
        let d = view(buf, d)?;
        for (y, row) in dst.chunks_exact_mut(w.max(1)).enumerate().take(h) {
            let src = d.get(start(y)..start(y) + w).ok_or(Error::LAYOUT)?;
            for (o, &q) in row.iter_mut().zip(src) {
                // q / 2^16: exact up to f32's 24 bits, then one rounding.
                *o = q as f32 / 65536.0;
            }
        }
    }
    let Some((l, zero)) = logits else {
        return Ok(());
    };
    let plane = l.plane();
    let logits = view(buf, l)?;
    if let Some(dst) = out.logits.as_deref_mut() {
        for (i, row) in dst.chunks_exact_mut(w.max(1)).enumerate() {
            let (c, y) = (i / h.max(1), i % h.max(1));
            let at = c * plane + start(y);
            let src = logits.get(at..at + w).ok_or(Error::LAYOUT)?;
            for (o, &q) in row.iter_mut().zip(src) {
                *o = (i32::from(q) - zero) as f32;
            }
        }
    }
    if let Some(labels) = out.labels.as_deref_mut() {
        for (y, row) in labels.chunks_exact_mut(w.max(1)).enumerate().take(h) {
            for (x, label) in row.iter_mut().enumerate() {
                let at = start(y) + x;
                *label = argmax(
                    (0..l.c).map(|c| logits.get(c * plane + at).copied().unwrap_or(i8::MIN)),
                );
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::int8::ALIGN;
    use crate::int8::ops::testing::Rng;
    use std::vec::Vec;

    #[test]
    fn the_input_is_v_minus_128_on_replicate_padding() {
        let mut rng = Rng::new(71);
        for (h, w) in [(1, 1), (31, 33), (32, 64), (5, 40)] {
            let rgb: Vec<u8> = (0..h * w * 3)
                .map(|i| [0, 255, 128, 127][i % 4].max(rng.u64() as u8 * (i % 3 == 0) as u8))
                .collect();
            let image = Image {
                width: w,
                height: h,
                rgb: &rgb,
            };
            let pad = Padding::new(h, w).unwrap();
            let [hp, wp] = pad.padded;
            let mut buf = std::vec![0.0f32; (3 * hp * wp).div_ceil(4) + 4];
            let mut arena = Arena::new(&mut buf, ALIGN);
            let m = load(&mut arena, &pad, Some(&image)).unwrap();
            let got = arena.get(m).unwrap();
            for c in 0..3 {
                for y in 0..hp {
                    for x in 0..wp {
                        // The source pixel: the nearest one inside the image.
                        let sy = (y as i64 - pad.top as i64).clamp(0, h as i64 - 1) as usize;
                        let sx = (x as i64 - pad.left as i64).clamp(0, w as i64 - 1) as usize;
                        let v = rgb[(sy * w + sx) * 3 + c] as i32 - 128;
                        assert_eq!(got[(c * hp + y) * wp + x] as i32, v);
                    }
                }
            }
        }
    }
}
