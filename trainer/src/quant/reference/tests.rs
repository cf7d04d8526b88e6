//! Tests of the integer reference: its primitives against plain i64 formulas, its tensor
//! operators against naive loops (extreme values included), and whole random networks.

use super::ops::{self, AddParams, Map, Output};
use super::prim::{self, rshr};
use super::*;
use crate::config::{BlockKind, CorrImpl, Fusion, Preset, Task};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// floor(x / 2^t + 1/2) by exact integer arithmetic.
fn round_half_up(x: i128, t: u32) -> i128 {
    (2 * x + (1i128 << t)).div_euclid(1i128 << (t + 1))
}

#[test]
fn rshr_rounds_half_up_also_for_negative_values() {
    // −1.5 → −1, −2.5 → −2, −1.25 → −1, −1.75 → −2, 1.5 → 2, 2.5 → 3.
    assert_eq!(rshr(-3, 1), -1);
    assert_eq!(rshr(-5, 1), -2);
    assert_eq!(rshr(-5, 2), -1);
    assert_eq!(rshr(-7, 2), -2);
    assert_eq!(rshr(3, 1), 2);
    assert_eq!(rshr(5, 1), 3);
    assert_eq!(rshr(-1, 1), 0);
    assert_eq!(rshr(-(1 << 40), 40), -1);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..20_000 {
        let t = rng.random_range(1..=62u32);
        let x = rng.random_range(-(1i64 << 61)..(1i64 << 61));
        assert_eq!(
            i128::from(rshr(x, t)),
            round_half_up(x.into(), t),
            "{x} {t}"
        );
    }
}

#[test]
fn requant_rounds_once() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut double_differs = 0;
    for _ in 0..20_000 {
        let m = rng.random_range(1i64 << 30..1i64 << 31);
        let acc = rng.random_range(-(1i64 << 31)..1i64 << 31);
        let t = rng.random_range(32..=62u32);
        let exact = round_half_up(i128::from(acc) * i128::from(m), t);
        assert_eq!(i128::from(prim::requant(acc, m, t)), exact);
        assert_eq!(i128::from(prim::requant_wide(acc, m, t)), exact);
        // The rounding the scheme forbids: to Q31 first, then to the output.
        if i128::from(rshr(rshr(acc * m, 31), t - 31)) != exact && t > 32 {
            double_differs += 1;
        }
    }
    assert!(
        double_differs > 0,
        "the test should tell single from double rounding"
    );
    // Wide: beyond i64, still exact.
    let (v, m) = (1i64 << 41, (1i64 << 31) - 1);
    assert!(!prim::fits_i64(v, m));
    let exact = round_half_up(i128::from(v) * i128::from(m), 60);
    assert_eq!(i128::from(prim::requant_wide(v, m, 60)), exact);
}

#[test]
fn tensor_rounding_matches_the_scalar_formulas() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (c, h, w) = (5, 3, 7);
    let mut acc: Vec<i64> = (0..c * h * w)
        .map(|_| rng.random_range(-(1i64 << 31) + 1..1i64 << 31))
        .collect();
    acc[0] = -(1 << 31) + 1;
    acc[1] = (1 << 31) - 1;
    acc[2] = -3;
    let m: Vec<i64> = (0..c)
        .map(|i| {
            if i == 0 {
                (1 << 31) - 1
            } else {
                rng.random_range(1i64 << 30..1i64 << 31)
            }
        })
        .collect();
    let t: Vec<u32> = (0..c).map(|i| [1, 31, 40, 62, 50][i]).collect();
    let got = ops::host(ops::requant_channels(
        ops::ints(acc.clone(), [c, h, w]),
        &m,
        &t,
    ));
    for (i, (&a, g)) in acc.iter().zip(&got).enumerate() {
        let ch = i / (h * w);
        // t = 1 with |acc·m| near 2^62: the exact value, as i64 holds it.
        assert_eq!(
            i128::from(*g),
            round_half_up(i128::from(a) * i128::from(m[ch]), t[ch])
        );
    }
    let small: Vec<i64> = (-300..300).collect();
    for t in [1, 2, 7, 15] {
        let got = ops::host(ops::rshr(ops::ints(small.clone(), [600]), t));
        let want: Vec<i64> = small.iter().map(|&x| rshr(x, t)).collect();
        assert_eq!(got, want, "t {t}");
    }
}

#[test]
fn div_round_is_half_away_from_zero() {
    let cases = [
        (5, 2, 3),
        (-5, 2, -3),
        (7, 2, 4),
        (-7, 2, -4),
        (1, 3, 0),
        (2, 3, 1),
        (-2, 3, -1),
        (-1, 3, 0),
        (0, 5, 0),
        (9, 9, 1),
        (-(1 << 50), 3, -375_299_968_947_541),
    ];
    for (n, d, want) in cases {
        assert_eq!(prim::div_round(n, d), want, "{n}/{d}");
    }
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let n: Vec<i64> = (0..2000)
        .map(|_| rng.random_range(-(1i64 << 50)..1i64 << 50))
        .collect();
    let d: Vec<i64> = (0..2000)
        .map(|_| rng.random_range(1i64..(1 << 20) * 9))
        .collect();
    let got = ops::host(ops::div_round(
        ops::ints(n.clone(), [2000]),
        ops::ints(d.clone(), [2000]),
    ));
    for ((&n, &d), g) in n.iter().zip(&d).zip(got) {
        // Exact rational rounding: |n|/d + 1/2, floored, with n's sign.
        let q = (2 * i128::from(n.abs()) + i128::from(d)) / (2 * i128::from(d));
        assert_eq!(i128::from(g), i128::from(n.signum()) * q);
        assert_eq!(g, prim::div_round(n, d));
    }
}

#[test]
fn table_interpolates_between_entries() {
    let t = super::random::host_table(f64::tanh);
    assert_eq!(t.len(), prim::TABLE_LEN);
    assert_eq!(t[256], 0);
    assert_eq!(t[0], -32768);
    assert_eq!(t[512], 32767);
    // f = 0: the entry itself; x = −32768 → T[0]; the last input interpolates T[511]..T[512].
    assert_eq!(prim::table(&t, 0), t[256]);
    assert_eq!(prim::table(&t, -32768), t[0]);
    assert_eq!(prim::table(&t, 128), t[257]);
    let (j, f) = (511, 127);
    assert_eq!(
        prim::table(&t, 32767),
        t[j] + rshr((t[j + 1] - t[j]) * f, 7)
    );
    // Halfway between entries 300 and 301 (f = 64): rshr of the half-step rounds up.
    let x = 300 * 128 - 32768 + 64;
    assert_eq!(
        prim::table(&t, x),
        t[300] + (((t[301] - t[300]) * 64 + 64) >> 7)
    );
    let s = super::random::host_table(crate::quant::export::sigmoid);
    assert_eq!(s[256], 16384);
    // The tensor version over every Q3.12 input.
    let all: Vec<i64> = (-32768..32768).collect();
    for table in [&t, &s] {
        let got = net::lut(&Map::new(1, 256, 256, all.clone()), table);
        let want: Vec<i64> = all.iter().map(|&x| prim::table(table, x)).collect();
        assert_eq!(got.v, want);
    }
}

#[test]
fn bilinear_weights_follow_the_integer_rule() {
    // 4 → 7: n = 3d, i0 = n / 6, w = ((n % 6)·2^15 + 3) / 6.
    let taps = prim::bilinear_taps(4, 7);
    assert_eq!(taps[0], (0, 1, 0));
    assert_eq!(taps[1], (0, 1, 16384));
    assert_eq!(taps[2], (1, 2, 0));
    assert_eq!(taps[6], (3, 3, 0));
    // 3 → 8: n = 2d, den 7: d = 1 → w = (2·32768 + 3)/7 = 9362 (2/7 = 0.2857…).
    let taps = prim::bilinear_taps(3, 8);
    assert_eq!(taps[1], (0, 1, 9362));
    assert_eq!(taps[4], (1, 2, (32768 + 3) / 7));
    assert_eq!(prim::bilinear_taps(5, 1), vec![(0, 0, 0)]);
    for (input, output) in [(2, 4), (4, 8), (3, 7), (8, 16), (1, 5)] {
        for (d, (i0, i1, w)) in prim::bilinear_taps(input, output).into_iter().enumerate() {
            // w/2^15 is the position's fraction, rounded to nearest.
            let pos = d as f64 * (input - 1) as f64 / (output - 1).max(1) as f64;
            assert_eq!(i0, pos.floor() as usize);
            assert!(i1 == (i0 + 1).min(input - 1));
            assert!(((pos.fract() * 32768.0) - w as f64).abs() <= 0.5 + 1e-9);
        }
    }
}

#[test]
fn bilinear_resize_matches_a_scalar_loop_along_x_then_y() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for (c, h, w, ho, wo, lo, hi) in [
        (2, 3, 4, 6, 8, -128, 127),
        (3, 2, 4, 4, 8, -32768, 32767),
        (1, 5, 3, 9, 7, -32768, 32767),
    ] {
        let x = Map::new(
            c,
            h,
            w,
            (0..c * h * w).map(|_| rng.random_range(lo..=hi)).collect(),
        );
        let got = ops::bilinear(&x, ho, wo);
        let (tx, ty) = (prim::bilinear_taps(w, wo), prim::bilinear_taps(h, ho));
        for ch in 0..c {
            let rows: Vec<Vec<i64>> = (0..h)
                .map(|y| {
                    tx.iter()
                        .map(|&(a, b, wt)| {
                            rshr(x.at(ch, y, a) * (32768 - wt) + x.at(ch, y, b) * wt, 15)
                        })
                        .collect()
                })
                .collect();
            for (oy, &(a, b, wt)) in ty.iter().enumerate() {
                for (ox, (ra, rb)) in rows[a].iter().zip(&rows[b]).enumerate() {
                    let want = rshr(ra * (32768 - wt) + rb * wt, 15);
                    assert_eq!(got.at(ch, oy, ox), want);
                    assert!((lo..=hi).contains(&want));
                }
            }
        }
    }
}

/// Naive i64 conv: Σ x·w with padding k/2 read as `fill`.
fn naive_conv(x: &Map, w: &[i64], cout: usize, k: usize, stride: usize, fill: i64) -> Map {
    let p = k / 2;
    let (ho, wo) = (
        (x.h + 2 * p - k) / stride + 1,
        (x.w + 2 * p - k) / stride + 1,
    );
    let mut out = Map::filled(cout, ho, wo, 0);
    for o in 0..cout {
        for oy in 0..ho {
            for ox in 0..wo {
                let mut s = 0i64;
                for c in 0..x.c {
                    for ky in 0..k {
                        for kx in 0..k {
                            let (y, xx) = (
                                (oy * stride + ky) as i64 - p as i64,
                                (ox * stride + kx) as i64 - p as i64,
                            );
                            let v = if (0..x.h as i64).contains(&y) && (0..x.w as i64).contains(&xx)
                            {
                                x.at(c, y as usize, xx as usize)
                            } else {
                                fill
                            };
                            s += v * w[((o * x.c + c) * k + ky) * k + kx];
                        }
                    }
                }
                out.v[(o * ho + oy) * wo + ox] = s;
            }
        }
    }
    out
}

fn weights_f64(w: &[i64], shape: [usize; 4]) -> burn::tensor::Tensor<4> {
    ops::floats(w.iter().map(|&v| v as f64).collect(), shape)
}

#[test]
fn f64_conv_is_exact_at_the_extremes() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    // K = 64·7·7 = 3136 with every product at ±127·128: sums near ±51M, far from 2^53 but
    // far beyond f32's 2^24.
    for (cin, cout, k, stride, h, w, fill) in [
        (64, 3, 7, 1, 9, 11, -128),
        (64, 2, 7, 2, 10, 13, 127),
        (130, 4, 3, 1, 5, 6, 0),
        (17, 5, 1, 2, 7, 8, -128),
    ] {
        let extreme = |rng: &mut ChaCha8Rng| if rng.random_bool(0.5) { -128 } else { 127 };
        let x = Map::new(
            cin,
            h,
            w,
            (0..cin * h * w).map(|_| extreme(&mut rng)).collect(),
        );
        let weights: Vec<i64> = (0..cout * cin * k * k)
            .map(|i| {
                if i % 7 == 0 {
                    rng.random_range(-127..=127)
                } else if rng.random_bool(0.5) {
                    -127
                } else {
                    127
                }
            })
            .collect();
        let wt = weights_f64(&weights, [cout, cin, k, k]);
        let want = naive_conv(&x, &weights, cout, k, stride, fill);
        let got = Map::from_tensor(ops::conv_sums(&x, &wt, stride, fill));
        assert_eq!(got, want, "cin {cin} k {k} stride {stride}");
        // All-max: every product +127·127 (x = 127) or −128·−127.
        let x = Map::filled(cin, h, w, -128);
        let neg = vec![-127; cout * cin * k * k];
        let got = Map::from_tensor(ops::conv_sums(
            &x,
            &weights_f64(&neg, [cout, cin, k, k]),
            stride,
            -128,
        ));
        assert!(got.v.iter().all(|&v| v == (cin * k * k) as i64 * 128 * 127));

        // The whole conv: bias, per-channel requant, each output rule.
        let bias: Vec<i64> = (0..cout)
            .map(|_| rng.random_range(-(1 << 20)..1 << 20))
            .collect();
        let m: Vec<i64> = (0..cout)
            .map(|_| rng.random_range(1i64 << 30..1i64 << 31))
            .collect();
        let x = Map::new(
            cin,
            h,
            w,
            (0..cin * h * w)
                .map(|_| rng.random_range(-128..=127))
                .collect(),
        );
        let sums = naive_conv(&x, &weights, cout, k, stride, fill);
        for (out, t) in [
            (
                Output::Int8 {
                    zero: -128,
                    relu: true,
                },
                40u32,
            ),
            (
                Output::Int8 {
                    zero: 5,
                    relu: false,
                },
                38,
            ),
            (
                Output::Int8 {
                    zero: 7,
                    relu: true,
                },
                45,
            ),
            (Output::Q12, 32),
            (Output::Q16, 20),
        ] {
            let ts = vec![t; cout];
            let got = ops::conv(&x, &wt, &bias, (&m, &ts), stride, fill, out);
            for (i, &s) in sums.v.iter().enumerate() {
                let o = i / sums.plane();
                let r = prim::requant(s + bias[o], m[o], t);
                let want = match out {
                    Output::Int8 { zero, relu } => {
                        (r + zero).clamp(if relu { zero } else { -128 }, 127)
                    }
                    Output::Q12 => prim::sat16(r),
                    Output::Q16 => prim::sat32(r),
                };
                assert_eq!(got.v[i], want, "{out:?}");
            }
        }
    }
}

#[test]
fn pools_adds_points_and_the_correlation_match_scalar_loops() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (c, h, w) = (3, 7, 10);
    let x = Map::new(
        c,
        h,
        w,
        (0..c * h * w)
            .map(|_| rng.random_range(-128..=127))
            .collect(),
    );
    let window = |ch: usize, oy: usize, ox: usize| {
        let mut cells = Vec::new();
        for dy in 0..3 {
            for dx in 0..3 {
                let (y, xx) = ((2 * oy + dy) as i64 - 1, (2 * ox + dx) as i64 - 1);
                if (0..h as i64).contains(&y) && (0..w as i64).contains(&xx) {
                    cells.push(x.at(ch, y as usize, xx as usize));
                }
            }
        }
        cells
    };
    let (mp, ws) = (
        ops::max_pool(&x),
        ops::window_sums(&Map::new(c, h, w, x.v.iter().map(|v| v * 256).collect())),
    );
    assert_eq!((mp.shape(), ws.shape()), ([c, 4, 5], [c, 4, 5]));
    for ch in 0..c {
        for oy in 0..4 {
            for ox in 0..5 {
                let cells = window(ch, oy, ox);
                assert_eq!(mp.at(ch, oy, ox), *cells.iter().max().unwrap());
                assert_eq!(ws.at(ch, oy, ox), 256 * cells.iter().sum::<i64>());
            }
        }
    }
    // Add: both sides with their zero points, the ReLU clamp and the plain one.
    let y = Map::new(
        c,
        h,
        w,
        (0..c * h * w)
            .map(|_| rng.random_range(-128..=127))
            .collect(),
    );
    let p = AddParams {
        zx: -128,
        mx: 1_500_000_000,
        tx: 31,
        zy: 3,
        my: 1_200_000_000,
        ty: 32,
        mo: 1_700_000_000,
        to: 50,
        zo: -9,
    };
    for relu in [true, false] {
        let got = ops::add(&x, &y, &p, relu);
        for i in 0..x.v.len() {
            let xs = prim::requant((x.v[i] - p.zx) << 20, p.mx, p.tx);
            let ys = prim::requant((y.v[i] - p.zy) << 20, p.my, p.ty);
            let want = (prim::requant(xs + ys, p.mo, p.to) + p.zo)
                .clamp(if relu { p.zo } else { -128 }, 127);
            assert_eq!(got.v[i], want);
        }
    }
    // A point on Q16.16 values at i32's ends.
    let wide = Map::new(
        1,
        1,
        4,
        vec![i64::from(i32::MIN), i64::from(i32::MAX), -98_304, 98_303],
    );
    let got = ops::point(&wide, 1 << 30, 46, 4);
    let want: Vec<i64> = wide
        .v
        .iter()
        .map(|&v| prim::sat8(prim::requant(v, 1 << 30, 46) + 4))
        .collect();
    assert_eq!(got.v, want);
    // Correlation and one pyramid step.
    let (d, h, w) = (16, 3, 9);
    let extreme = |rng: &mut ChaCha8Rng| if rng.random_bool(0.5) { -128 } else { 127 };
    let f1 = Map::new(d, h, w, (0..d * h * w).map(|_| extreme(&mut rng)).collect());
    let f2 = Map::new(
        d,
        h,
        w,
        (0..d * h * w)
            .map(|_| rng.random_range(-128..=127))
            .collect(),
    );
    let c0 = ops::correlation(&f1, &f2);
    let c1 = ops::host(ops::halve_columns(c0.clone()));
    let c0 = ops::host(c0);
    for y in 0..h {
        for x1 in 0..w {
            for x2 in 0..w {
                let want: i64 = (0..d).map(|k| f1.at(k, y, x1) * f2.at(k, y, x2)).sum();
                assert_eq!(c0[(y * w + x1) * w + x2], want);
            }
            for j in 0..w / 2 {
                let at = |x2: usize| c0[(y * w + x1) * w + x2];
                assert_eq!(c1[(y * w + x1) * (w / 2) + j], at(2 * j) + at(2 * j + 1));
            }
        }
    }
}

fn tiny(task: Task) -> ModelConfig {
    let mut cfg = Preset::Tiny.config(5);
    cfg.task = task;
    cfg
}

fn pair() -> (Vec<u8>, Vec<u8>) {
    let (l, r) = s3m_synth::synthetic_pair(128, 64, 6, 1);
    (l.into_raw(), r.into_raw())
}

fn tap<'a>(out: &'a RefOutput, name: &str) -> Vec<&'a Tap> {
    out.taps.iter().filter(|t| t.name == name).collect()
}

/// Runs a random file of `cfg` at 64×128 (and 40×70, which pads) and checks the taps.
fn smoke(cfg: &ModelConfig, seed: u64) -> RefOutput {
    let bytes = random_file(cfg, seed).unwrap();
    assert_eq!(
        bytes,
        random_file(cfg, seed).unwrap(),
        "seeded files are reproducible"
    );
    let r = Reference::new(&bytes).unwrap();
    assert!(r.warnings().is_empty(), "{:?}", r.warnings());
    let (left, right) = pair();
    let out = r.run(&left, &right, 64, 128);
    let prefix = if cfg.task.has_stereo() {
        "stereo.encoder"
    } else {
        "encoder"
    };
    assert_eq!(out.taps[0].name, format!("{prefix}.stem.conv"));
    let images = if cfg.task.has_stereo() { 2 } else { 1 };
    assert_eq!(tap(&out, &format!("{prefix}.layer1.0")).len(), images);
    for t in &out.taps {
        let (lo, hi) = t.kind.range();
        assert_eq!(
            t.data.len(),
            t.shape.iter().product::<usize>(),
            "{}",
            t.name
        );
        assert!(t.data.iter().all(|v| (lo..=hi).contains(v)), "{}", t.name);
    }
    let f = cfg.factor();
    if cfg.task.has_stereo() {
        let iters = cfg.update.test_iters;
        let corr = tap(&out, "stereo.corr");
        assert_eq!(corr.len(), iters);
        assert_eq!(corr[0].shape, [cfg.corr.channels(), 64 / f, 128 / f]);
        assert_eq!(tap(&out, "stereo.flow").len(), iters);
        assert_eq!(tap(&out, "stereo.update.grus.0").len(), iters);
        assert_eq!(tap(&out, "stereo.update.mask_head.conv2").len(), 1);
        let up = tap(&out, "stereo.upsample");
        assert_eq!(up[0].shape, [1, 64, 128]);
        let d = out.disparity.as_ref().unwrap();
        assert_eq!(d.len(), 64 * 128);
        assert!(d.iter().any(|&v| v != d[0]), "the disparity should vary");
        let h0 = tap(&out, &format!("{prefix}.context.0.hidden"));
        assert_eq!(h0[0].kind, TapKind::I16);
        let g = tap(&out, "stereo.update.grus.0");
        let distinct: std::collections::BTreeSet<_> = g[iters - 1].data.iter().collect();
        assert!(
            distinct.len() > 100,
            "GRU state degenerate: {} values",
            distinct.len()
        );
    } else {
        assert!(out.disparity.is_none());
    }
    if cfg.task.has_semantics() {
        let last = out.taps.last().unwrap();
        assert_eq!(last.name, "decoder.classifier");
        assert_eq!(last.shape, [cfg.classes, 64, 128]);
        let labels = out.labels.as_ref().unwrap();
        assert_eq!(labels.len(), 64 * 128);
        assert!(labels.iter().all(|&l| usize::from(l) < cfg.classes));
        let distinct: std::collections::BTreeSet<_> = last.data.iter().collect();
        assert!(distinct.len() > 20, "logits degenerate");
        assert_eq!(
            tap(&out, "ffa.disparity").len(),
            usize::from(cfg.task == Task::Joint)
        );
    } else {
        assert!(out.labels.is_none());
        assert_eq!(out.taps.last().unwrap().name, "stereo.upsample");
    }
    // A size that pads: outputs come back cropped.
    let (l, rr) = s3m_synth::synthetic_pair(70, 40, 3, 2);
    let small = r.run(l.as_raw(), rr.as_raw(), 40, 70);
    assert_eq!(
        small.disparity.map(|d| d.len()),
        cfg.task.has_stereo().then_some(40 * 70)
    );
    assert_eq!(
        small.labels.map(|d| d.len()),
        cfg.task.has_semantics().then_some(40 * 70)
    );
    out
}

#[test]
fn random_tiny_files_run_for_every_task() {
    let joint = smoke(&tiny(Task::Joint), 1);
    let stereo = smoke(&tiny(Task::StereoOnly), 2);
    smoke(&tiny(Task::SegmentationOnly), 3);
    // The encoder's order: left backbone, right backbone, right then left matching.
    let names: Vec<&str> = joint.taps.iter().map(|t| t.name.as_str()).collect();
    let at = |n: &str| names.iter().position(|x| *x == n).unwrap();
    assert!(at("stereo.encoder.layer5.1") < at("stereo.encoder.matching_conv"));
    assert_eq!(tap(&joint, "stereo.encoder.matching_conv").len(), 2);
    assert_eq!(tap(&joint, "stereo.encoder.layer5.1").len(), 1);
    assert!(at("stereo.encoder.matching_conv") < at("stereo.encoder.context.0.hidden.conv"));
    assert_eq!(
        stereo
            .taps
            .iter()
            .filter(|t| t.name.starts_with("ffa"))
            .count(),
        0
    );
}

#[test]
fn random_files_run_every_open_knob() {
    let mut cfg = tiny(Task::Joint);
    cfg.ffa.fusion = Fusion::Concat;
    cfg.ffa.disparity_encoder.block = BlockKind::Bottleneck;
    cfg.ffa.disparity_encoder.widths = [4, 4, 8, 16];
    let out = smoke(&cfg, 4);
    assert_eq!(tap(&out, "ffa.fuse.4").len(), 1);
    assert_eq!(
        tap(&out, "ffa.disparity_encoder.stages.0.0.convs.2").len(),
        1
    );
    // The edge topology at tiny widths: 1/8, two levels, slow-fast, alt.
    let mut cfg = tiny(Task::Joint);
    cfg.encoder.n_downsample = 3;
    cfg.update.gru_levels = 2;
    cfg.update.slow_fast = true;
    cfg.corr.implementation = CorrImpl::Alt;
    cfg.ffa.taps = [1, 2, 3];
    let out = smoke(&cfg, 5);
    // Per iteration: one slow-fast pass of level 1, then the update's own.
    assert_eq!(
        tap(&out, "stereo.update.grus.1").len(),
        2 * cfg.update.test_iters
    );
    let mut cfg = tiny(Task::StereoOnly);
    cfg.update.gru_levels = 1;
    cfg.corr.levels = 4;
    smoke(&cfg, 6);
}

#[test]
fn edge_runs_at_64x128() {
    let cfg = Preset::Edge.config(19);
    let start = std::time::Instant::now();
    let r = Reference::new(&random_file(&cfg, 7).unwrap()).unwrap();
    let (left, right) = pair();
    let out = r.run(&left, &right, 64, 128);
    assert_eq!(out.labels.unwrap().len(), 64 * 128);
    eprintln!(
        "edge int8 reference at 64x128: {:.1} s",
        start.elapsed().as_secs_f64()
    );
}

/// Rewrites a file's tensors and metadata through `edit`.
fn rewrite(
    bytes: &[u8],
    edit: impl FnOnce(
        &mut Vec<(String, safetensors::Dtype, Vec<usize>, Vec<u8>)>,
        &mut std::collections::HashMap<String, String>,
    ),
) -> Vec<u8> {
    let st = safetensors::SafeTensors::deserialize(bytes).unwrap();
    let (_, meta) = safetensors::SafeTensors::read_metadata(bytes).unwrap();
    let mut md = meta.metadata().clone().unwrap();
    let mut tensors: Vec<_> = st
        .tensors()
        .into_iter()
        .map(|(n, v)| (n, v.dtype(), v.shape().to_vec(), v.data().to_vec()))
        .collect();
    edit(&mut tensors, &mut md);
    let views: Vec<_> = tensors
        .iter()
        .map(|(n, d, s, b)| {
            (
                n.clone(),
                safetensors::tensor::TensorView::new(*d, s.clone(), b).unwrap(),
            )
        })
        .collect();
    safetensors::serialize(views, Some(md)).unwrap()
}

#[test]
fn bad_files_get_errors_that_name_the_tensor_or_field() {
    let mut cfg = tiny(Task::StereoOnly);
    cfg.update.gru_levels = 1;
    let bytes = random_file(&cfg, 8).unwrap();
    let err = |b: &[u8]| Reference::new(b).unwrap_err().to_string();
    let e = err(&rewrite(&bytes, |_, md| {
        md.insert("precision".into(), "f32".into());
    }));
    assert!(e.contains("precision") && e.contains("f32"), "{e}");
    let e = err(&rewrite(&bytes, |_, md| {
        md.insert("integer_scheme".into(), "s3m-int8/2".into());
    }));
    assert!(e.contains("integer_scheme"), "{e}");
    let e = err(&rewrite(&bytes, |t, _| {
        t.retain(|x| x.0 != "stereo.update.flow_head.conv2.bias")
    }));
    assert!(
        e.contains("stereo.update.flow_head.conv2.bias") && e.contains("missing"),
        "{e}"
    );
    let e = err(&rewrite(&bytes, |t, _| {
        t.push((
            "stereo.extra".into(),
            safetensors::Dtype::I8,
            vec![1],
            vec![0],
        ))
    }));
    assert!(e.contains("stereo.extra") && e.contains("not read"), "{e}");
    let e = err(&rewrite(&bytes, |t, _| {
        let w = t
            .iter_mut()
            .find(|x| x.0 == "stereo.encoder.stem.conv.weight")
            .unwrap();
        w.3[5] = 0x80; // −128
    }));
    assert!(
        e.contains("stereo.encoder.stem.conv.weight") && e.contains("-128"),
        "{e}"
    );
    let e = err(&rewrite(&bytes, |t, _| {
        let r = t.iter_mut().find(|x| x.0 == "stereo.flow.requant").unwrap();
        r.3[4..8].copy_from_slice(&0i32.to_le_bytes());
    }));
    assert!(
        e.contains("stereo.flow.requant") && e.contains("shift"),
        "{e}"
    );
    let e = err(&rewrite(&bytes, |t, _| {
        let r = t.iter_mut().find(|x| x.0 == "tables.tanh").unwrap();
        r.1 = safetensors::Dtype::I32;
        r.3.truncate(4 * 256);
        r.2 = vec![256];
    }));
    assert!(e.contains("tables.tanh"), "{e}");
    let mut paper = Preset::Paper.config(19);
    paper.task = Task::StereoOnly;
    assert!(
        random_file(&paper, 1)
            .unwrap_err()
            .to_string()
            .contains("instance norm")
    );
    // A zero-point mismatch is run, with a warning naming the conv.
    let ok = rewrite(&bytes, |t, _| {
        let z = t
            .iter_mut()
            .find(|x| x.0 == "stereo.update.motion.corr2.zero")
            .unwrap();
        z.3[0..4].copy_from_slice(&5i32.to_le_bytes());
    });
    let r = Reference::new(&ok).unwrap();
    assert!(
        r.warnings()[0].contains("stereo.update.motion.corr2.zero"),
        "{:?}",
        r.warnings()
    );
}

#[test]
fn golden_file_holds_every_tap_and_output() {
    let cfg = tiny(Task::Joint);
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("q.safetensors");
    std::fs::write(&model, random_file(&cfg, 9).unwrap()).unwrap();
    let args = crate::golden::GoldenArgs {
        model: model.clone(),
        out: dir.path().join("golden"),
        left: None,
        right: None,
    };
    let w = crate::golden::write(&args).unwrap();
    let bytes = std::fs::read(dir.path().join("golden/golden.safetensors")).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    assert_eq!(meta.metadata().as_ref().unwrap()["model"], "q.safetensors");
    let first = st.tensor("00000:stereo.encoder.stem.conv").unwrap();
    assert_eq!(
        (first.dtype(), first.shape()),
        (safetensors::Dtype::I8, &[8, 64, 128][..])
    );
    let d = st.tensor("output:disparity").unwrap();
    assert_eq!(
        (d.dtype(), d.shape()),
        (safetensors::Dtype::I32, &[64, 128][..])
    );
    let l = st.tensor("output:labels").unwrap();
    assert_eq!(
        (l.dtype(), l.shape()),
        (safetensors::Dtype::U8, &[64, 128][..])
    );
    assert_eq!(st.len(), w.taps + 2);
    // The same run from the written PNGs gives the same file.
    let again = crate::golden::GoldenArgs {
        model,
        out: dir.path().join("again"),
        left: Some(dir.path().join("golden/left.png")),
        right: Some(dir.path().join("golden/right.png")),
    };
    crate::golden::write(&again).unwrap();
    assert_eq!(
        std::fs::read(dir.path().join("again/golden.safetensors")).unwrap(),
        bytes
    );
}
