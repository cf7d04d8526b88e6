//! RAFT's convex upsampling in ONNX operators ([`s3m_core::net::upsample`] computes the same):
//! a softmax over the 9 mask logits of each sub-pixel, the field's zero-padded 3×3
//! neighbourhood as 9 slices, their weighted sum, and the sub-pixels moved into place.

use super::graph::{Attr, Graph};

/// −Σ softmax(mask)·f·nb: the disparity [1, 1, f·h, f·w] from the x-flow `flow` [1, 1, h, w]
/// and the mask logits `mask` [1, 9·f², h, w].
pub fn convex(
    g: &mut Graph,
    (flow, mask): (&str, &str),
    (h, w): (usize, usize),
    f: usize,
) -> String {
    let (hi, wi, fi) = (h as i64, w as i64, f as i64);
    let m = g.reshape(mask, &[9, fi * fi, hi, wi]);
    let weights = g.node("Softmax", &[&m], vec![("axis", Attr::Int(0))]);
    let pads = g.ints(&[0, 0, 1, 1, 0, 0, 1, 1]);
    let padded = g.node("Pad", &[flow, &pads], vec![]);
    let neighbours: Vec<String> = (0..9)
        .map(|k| {
            let (dy, dx) = ((k / 3) as i64, (k % 3) as i64);
            g.slice(&padded, &[dy, dx], &[dy + hi, dx + wi], &[2, 3])
        })
        .collect();
    let neighbours: Vec<&str> = neighbours.iter().map(String::as_str).collect();
    let nb = g.node("Concat", &neighbours, vec![("axis", Attr::Int(0))]);
    let scale = g.scalar(f as f32);
    let nb = g.binary("Mul", &nb, &scale);
    let weighted = g.binary("Mul", &weights, &nb);
    let axes = g.ints(&[0]);
    let up = g.node(
        "ReduceSum",
        &[&weighted, &axes],
        vec![("keepdims", Attr::Int(0))],
    );
    let up = g.node("Neg", &[&up], vec![]);
    let up = g.reshape(&up, &[fi, fi, hi, wi]);
    let up = g.transpose(&up, &[2, 0, 3, 1]);
    g.reshape(&up, &[1, 1, fi * hi, fi * wi])
}
