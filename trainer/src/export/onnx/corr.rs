//! The correlation pyramid and its lookup in ONNX operators
//! ([`s3m_core::ops::corr`] computes the same): the volume as a batched MatMul, the coarser
//! levels as 1×2 average pools, and the lookup's linear sampling as two GatherElements per
//! level, a column outside the level reading zero (Where).

use super::graph::{Attr, Elem, Graph};

/// A pyramid's levels (each [h·w, w_k]: name and width as traced).
pub struct Pyramid {
    pub levels: Vec<(String, usize)>,
}

/// The pyramid of the matching features `f1`, `f2` ([1, d, h, w], w as traced): level 0
/// ⟨f1, f2⟩ / √d, each further level the pairwise mean along x while the previous one is at
/// least 2 wide (the widths as traced: the graph's shapes follow its input).
pub fn pyramid(
    g: &mut Graph,
    (f1, f2): (&str, &str),
    (d, w): (usize, usize),
    levels: usize,
) -> Pyramid {
    let a = g.squeeze(f1, &[0]);
    let a = g.transpose(&a, &[1, 2, 0]);
    let b = g.squeeze(f2, &[0]);
    let b = g.transpose(&b, &[1, 0, 2]);
    let v = g.binary("MatMul", &a, &b);
    let scale = g.scalar((1.0 / (d as f64).sqrt()) as f32);
    let v = g.binary("Mul", &v, &scale);
    // [h, w, w] → [h·w, w] (a 0 keeps the input's dimension).
    let mut out = vec![(g.reshape(&v, &[-1, 0]), w)];
    while out.len() < levels {
        let Some((last, wk)) = out.last().cloned() else {
            break;
        };
        if wk < 2 {
            break;
        }
        let x = g.unsqueeze(&last, &[0, 1]);
        let attrs = vec![
            ("kernel_shape", Attr::Ints(vec![1, 2])),
            ("strides", Attr::Ints(vec![1, 2])),
        ];
        let x = g.node("AveragePool", &[&x], attrs);
        out.push((g.squeeze(&x, &[0, 1]), wk / 2));
    }
    Pyramid { levels: out }
}

/// The correlation features at the x-flow `flow` [1, 1, h, w] (sides `hw`, int64 [2]):
/// [1, levels·(2r+1), h, w], level-major, δ = −r … r; level k samples (x + flow)/2^k + δ
/// linearly.
pub fn lookup(
    g: &mut Graph,
    p: &Pyramid,
    (flow, hw): (&str, &str),
    (r, levels): (usize, usize),
) -> String {
    let taps = 2 * r + 1;
    let f = g.reshape(flow, &[-1, 1]);
    // Each pixel's column x: a row 0 … w − 1 over the h × w grid.
    let w = g.slice(hw, &[1], &[2], &[0]);
    let w = g.squeeze(&w, &[0]);
    let w = g.node("Cast", &[&w], vec![("to", Attr::Int(Elem::F32 as i64))]);
    let (zero, one) = (g.scalar(0.0), g.scalar(1.0));
    let row = g.node("Range", &[&zero, &w, &one], vec![]);
    let grid = g.shape_of(&[1, 1], hw);
    let grid = g.zeros(&grid);
    let columns = g.binary("Add", &grid, &row);
    let columns = g.reshape(&columns, &[-1, 1]);
    let x = g.binary("Add", &columns, &f);
    let deltas: Vec<f32> = (0..taps).map(|t| t as f32 - r as f32).collect();
    let deltas = g.floats(&[1, taps], &deltas);
    let mut planes = Vec::new();
    for k in 0..levels {
        let Some((level, _)) = p.levels.get(k) else {
            // A level too narrow to exist reads zeros.
            let n = g.node("Shape", &[&f], vec![]);
            let n = g.slice(&n, &[0], &[1], &[0]);
            let shape = g.shape_of(&[taps as i64], &n);
            planes.push(g.zeros(&shape));
            continue;
        };
        let divisor = g.scalar((1u32 << k) as f32);
        let xk = g.binary("Div", &x, &divisor);
        let base = g.node("Floor", &[&xk], vec![]);
        let frac = g.binary("Sub", &xk, &base);
        let c0 = g.binary("Add", &base, &deltas);
        let c1 = g.binary("Add", &c0, &one);
        let v0 = column(g, level, &c0);
        let v1 = column(g, level, &c1);
        let w0 = g.binary("Sub", &one, &frac);
        let a = g.binary("Mul", &v0, &w0);
        let b = g.binary("Mul", &v1, &frac);
        let v = g.binary("Add", &a, &b);
        planes.push(g.transpose(&v, &[1, 0]));
    }
    let planes: Vec<&str> = planes.iter().map(String::as_str).collect();
    let all = g.node("Concat", &planes, vec![("axis", Attr::Int(0))]);
    let shape = g.shape_of(&[1, (levels * taps) as i64], hw);
    g.node("Reshape", &[&all, &shape], vec![])
}

/// `level` [n, w_k] at the float columns `c` [n, taps]: zero outside 0 … w_k − 1 (w_k from
/// the level's shape).
fn column(g: &mut Graph, level: &str, c: &str) -> String {
    let shape = g.node("Shape", &[level], vec![]);
    let wk = g.slice(&shape, &[1], &[2], &[0]);
    let wk = g.squeeze(&wk, &[0]);
    let wk = g.node("Cast", &[&wk], vec![("to", Attr::Int(Elem::F32 as i64))]);
    let (zero, one) = (g.scalar(0.0), g.scalar(1.0));
    let last = g.binary("Sub", &wk, &one);
    let ge = g.binary("GreaterOrEqual", c, &zero);
    let le = g.binary("LessOrEqual", c, &last);
    let inside = g.binary("And", &ge, &le);
    let clipped = g.node("Clip", &[c, &zero, &last], vec![]);
    let index = g.node(
        "Cast",
        &[&clipped],
        vec![("to", Attr::Int(Elem::I64 as i64))],
    );
    let v = g.node(
        "GatherElements",
        &[level, &index],
        vec![("axis", Attr::Int(1))],
    );
    g.node("Where", &[&inside, &v, &zero], vec![])
}
