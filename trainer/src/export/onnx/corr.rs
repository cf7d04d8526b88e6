//! The correlation pyramid and its lookup in ONNX operators
//! ([`s3m_core::ops::corr`] computes the same): the volume as a batched MatMul, the coarser
//! levels as 1×2 average pools, and the lookup's linear sampling as two GatherElements per
//! level, a column outside the level reading zero (Where).

use super::graph::{Attr, Elem, Graph};

/// A pyramid's levels (each [h·w, w_k]: name and width) over the feature grid h × w.
pub struct Pyramid {
    pub levels: Vec<(String, usize)>,
    h: usize,
    w: usize,
}

/// The pyramid of the matching features `f1`, `f2` ([1, d, h, w]): level 0 ⟨f1, f2⟩ / √d, each
/// further level the pairwise mean along x while the previous one is at least 2 wide.
pub fn pyramid(
    g: &mut Graph,
    (f1, f2): (&str, &str),
    [d, h, w]: [usize; 3],
    levels: usize,
) -> Pyramid {
    let dhw = [d as i64, h as i64, w as i64];
    let a = g.reshape(f1, &dhw);
    let a = g.transpose(&a, &[1, 2, 0]);
    let b = g.reshape(f2, &dhw);
    let b = g.transpose(&b, &[1, 0, 2]);
    let v = g.binary("MatMul", &a, &b);
    let scale = g.scalar((1.0 / (d as f64).sqrt()) as f32);
    let v = g.binary("Mul", &v, &scale);
    let n = (h * w) as i64;
    let mut out = vec![(g.reshape(&v, &[n, w as i64]), w)];
    while out.len() < levels {
        let Some((last, wk)) = out.last().cloned() else {
            break;
        };
        if wk < 2 {
            break;
        }
        let x = g.reshape(&last, &[1, 1, n, wk as i64]);
        let attrs = vec![
            ("kernel_shape", Attr::Ints(vec![1, 2])),
            ("strides", Attr::Ints(vec![1, 2])),
        ];
        let x = g.node("AveragePool", &[&x], attrs);
        out.push((g.reshape(&x, &[n, (wk / 2) as i64]), wk / 2));
    }
    Pyramid { levels: out, h, w }
}

/// The correlation features at the x-flow `flow` [1, 1, h, w]: [1, levels·(2r+1), h, w],
/// level-major, δ = −r … r; level k samples (x + flow)/2^k + δ linearly.
pub fn lookup(g: &mut Graph, p: &Pyramid, flow: &str, (r, levels): (usize, usize)) -> String {
    let (h, w, taps) = (p.h, p.w, 2 * r + 1);
    let n = h * w;
    let f = g.reshape(flow, &[n as i64, 1]);
    let columns: Vec<f32> = (0..n).map(|p| (p % w) as f32).collect();
    let columns = g.floats(&[n, 1], &columns);
    let x = g.binary("Add", &columns, &f);
    let deltas: Vec<f32> = (0..taps).map(|t| t as f32 - r as f32).collect();
    let deltas = g.floats(&[1, taps], &deltas);
    let one = g.scalar(1.0);
    let mut planes = Vec::new();
    for k in 0..levels {
        let Some((level, wk)) = p.levels.get(k) else {
            planes.push(g.floats(&[taps, n], &vec![0.0; taps * n]));
            continue;
        };
        let divisor = g.scalar((1u32 << k) as f32);
        let xk = g.binary("Div", &x, &divisor);
        let base = g.node("Floor", &[&xk], vec![]);
        let frac = g.binary("Sub", &xk, &base);
        let c0 = g.binary("Add", &base, &deltas);
        let c1 = g.binary("Add", &c0, &one);
        let v0 = column(g, level, *wk, &c0);
        let v1 = column(g, level, *wk, &c1);
        let w0 = g.binary("Sub", &one, &frac);
        let a = g.binary("Mul", &v0, &w0);
        let b = g.binary("Mul", &v1, &frac);
        let v = g.binary("Add", &a, &b);
        planes.push(g.transpose(&v, &[1, 0]));
    }
    let planes: Vec<&str> = planes.iter().map(String::as_str).collect();
    let all = g.node("Concat", &planes, vec![("axis", Attr::Int(0))]);
    g.reshape(&all, &[1, (levels * taps) as i64, h as i64, w as i64])
}

/// `level` [n, wk] at the float columns `c` [n, taps]: zero outside 0 … wk − 1.
fn column(g: &mut Graph, level: &str, wk: usize, c: &str) -> String {
    let (zero, last) = (g.scalar(0.0), g.scalar(wk as f32 - 1.0));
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
