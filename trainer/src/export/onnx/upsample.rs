//! RAFT's convex upsampling in ONNX operators ([`s3m_core::net::upsample`] computes the same):
//! a softmax over the 9 mask logits of each sub-pixel, the field's zero-padded 3×3
//! neighbourhood as 9 slices, their weighted sum, and the sub-pixels moved into place.

use super::graph::{Attr, Graph};

/// −Σ softmax(mask)·f·nb: the disparity [1, 1, f·h, f·w] from the x-flow `flow` [1, 1, h, w]
/// and the mask logits `mask` [1, 9·f², h, w] (channel k·f² + i·f + j: neighbour k of
/// sub-pixel (i, j), which DepthToSpace's DCR order puts at row y·f + i, column x·f + j).
pub fn convex(g: &mut Graph, (flow, mask): (&str, &str), f: usize) -> String {
    let fi = f as i64;
    // [9, f², h, w] (a 0 keeps the input's dimension).
    let m = g.reshape(mask, &[9, fi * fi, 0, 0]);
    let weights = g.node("Softmax", &[&m], vec![("axis", Attr::Int(0))]);
    let pads = g.ints(&[0, 0, 1, 1, 0, 0, 1, 1]);
    let padded = g.node("Pad", &[flow, &pads], vec![]);
    // Neighbour (dy, dx): rows dy … h + dy − 1 of the padded h + 2, so the end counts from
    // the end (2 − dy short of it).
    let end = |d: i64| if d == 2 { i64::MAX } else { d - 2 };
    let neighbours: Vec<String> = (0..9)
        .map(|k| {
            let (dy, dx) = ((k / 3) as i64, (k % 3) as i64);
            g.slice(&padded, &[dy, dx], &[end(dy), end(dx)], &[2, 3])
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
        vec![("keepdims", Attr::Int(1))],
    );
    let up = g.node("Neg", &[&up], vec![]);
    let attrs = vec![("blocksize", Attr::Int(fi)), ("mode", Attr::Str("DCR"))];
    g.node("DepthToSpace", &[&up], attrs)
}
