//! Kernel micro-benchmarks (`cargo bench -p s3m-core`) at the sizes a 640×192 frame gives
//! edge: the f32 and int8 3×3 convolutions at the 1/4 level (64 → 64 channels, 48×160), the
//! int8 one on its SIMD and its portable kernel; the bilinear resize that hands GRU states
//! between levels; the correlation volume (f32 and int8) and the f32 lookup at 1/8 (256-channel
//! features, 24×80, 4 levels of radius 4); the norms and pools of the encoders. The convs and
//! volumes report MAC/s (criterion's elements/s), to set beside the peak that `s3m bench`
//! measures.

use criterion::{Criterion, Throughput, black_box, criterion_group, criterion_main};
use s3m_core::Shape;
use s3m_core::arena::{Arena, Map};
use s3m_core::config::{CorrConfig, CorrImpl};
use s3m_core::file::{DType, Tensor};
use s3m_core::int8::ops::conv::{ConvParams, conv};
use s3m_core::int8::ops::requant::Output;
use s3m_core::ops::conv::conv2d;
use s3m_core::ops::corr;
use s3m_core::ops::norm::instance_norm;
use s3m_core::ops::pool::{avg_pool_3x3s2, max_pool_3x3s2};
use s3m_core::ops::resize::bilinear;

const C: usize = 64;
const H: usize = 48;
const W: usize = 160;
/// Multiply-accumulates of one 3×3 conv call.
const MACS: u64 = (C * C * 9 * H * W) as u64;

/// Deterministic bytes (an LCG), so every run times the same data.
fn bytes(n: usize, seed: u64) -> Vec<u8> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 56) as u8
        })
        .collect()
}

fn tensor<'a>(name: &'a str, dtype: DType, dims: &[usize], data: &'a [u8]) -> Tensor<'a> {
    Tensor {
        name,
        dtype,
        shape: Shape::new(dims),
        data,
    }
}

fn f32_conv(c: &mut Criterion) {
    let w: Vec<u8> = bytes(C * C * 9, 1)
        .iter()
        .flat_map(|&b| (f32::from(b) / 2550.0 - 0.05).to_le_bytes())
        .collect();
    let b: Vec<u8> = (0..C).flat_map(|_| 0.01f32.to_le_bytes()).collect();
    let (weight, bias) = (
        tensor("w", DType::F32, &[C, C, 3, 3], &w),
        tensor("b", DType::F32, &[C], &b),
    );
    let mut scratch = vec![0.5f32; 3 * C * H * W];
    let mut g = c.benchmark_group("conv3x3 f32");
    // Elements per second are MACs per second: compare them with `s3m bench`'s peak line.
    g.throughput(Throughput::Elements(MACS));
    g.bench_function("64->64 48x160", |bench| {
        bench.iter(|| {
            let mut arena = Arena::new(&mut scratch, 4);
            let x = arena.alloc::<f32>(C, H, W).unwrap();
            black_box(conv2d(&mut arena, &[x], &weight, Some(&bias), 1).unwrap());
        })
    });
    g.finish();
    c.bench_function("bilinear f32 64ch 24x80->48x160", |bench| {
        bench.iter(|| {
            let mut arena = Arena::new(&mut scratch, 4);
            let x = arena.alloc::<f32>(C, H / 2, W / 2).unwrap();
            black_box(bilinear(&mut arena, x, H, W).unwrap());
        })
    });
}

fn int8_conv(c: &mut Criterion) {
    let w: Vec<i8> = bytes(C * C * 9, 2)
        .iter()
        .map(|&b| (b as i8).max(-127))
        .collect();
    let bias: Vec<u8> = (0..C as i32)
        .flat_map(|o| (o * 100).to_le_bytes())
        .collect();
    let requant: Vec<u8> = (0..C)
        .flat_map(|_| {
            [1_500_000_000i32, 40]
                .into_iter()
                .flat_map(i32::to_le_bytes)
        })
        .collect();
    let params = ConvParams {
        weight: &w,
        bias: tensor("b", DType::I32, &[C], &bias),
        requant: tensor("r", DType::I32, &[C, 2], &requant),
        cout: C,
        cin: C,
        k: 3,
        fill: -128,
    };
    let input = bytes(C * H * W, 3);
    let mut scratch = vec![0.0f32; 2 * C * H * W];
    let rule = Output::of::<i8>(-128, false);
    let mut g = c.benchmark_group("conv3x3 int8");
    g.throughput(Throughput::Elements(MACS));
    for (name, portable) in [
        ("64->64 48x160 (SIMD where available)", false),
        ("64->64 48x160 (portable)", true),
    ] {
        g.bench_function(name, |bench| {
            bench.iter(|| {
                let mut arena = Arena::new(&mut scratch, s3m_core::int8::ALIGN);
                let x = arena.alloc::<i8>(C, H, W).unwrap();
                for (d, &s) in arena.get_mut(x).unwrap().iter_mut().zip(&input) {
                    *d = s as i8;
                }
                black_box(conv::<i8>(&mut arena, &[x], &params, 1, rule, !portable).unwrap());
            })
        });
    }
    g.finish();
}

/// The 1/8 level's matching features and the lookup's geometry (edge at 640×192).
const D: usize = 256;
const H8: usize = 24;
const W8: usize = 80;
const CORR: CorrConfig = CorrConfig {
    levels: 4,
    radius: 4,
    implementation: CorrImpl::Reg,
};

fn correlation(c: &mut Criterion) {
    // Both feature maps, the volume and its halved levels, the lookup and the flow, with slack
    // for the arena's alignment.
    let floats = 2 * D * H8 * W8 + 2 * H8 * W8 * (W8 + 1) + (CORR.channels() + 1) * H8 * W8;
    let mut scratch = vec![0.25f32; floats + 4096];
    let mut g = c.benchmark_group("correlation");
    g.throughput(Throughput::Elements((D * H8 * W8 * W8) as u64));
    g.bench_function("f32 volume + pyramid 256ch 24x80", |bench| {
        bench.iter(|| {
            let mut arena = Arena::new(&mut scratch, 4);
            let f1 = arena.alloc::<f32>(D, H8, W8).unwrap();
            let f2 = arena.alloc::<f32>(D, H8, W8).unwrap();
            black_box(corr::pyramid(&mut arena, f1, f2, &CORR).unwrap());
        })
    });
    g.bench_function("int8 volume (prefix sums) 256ch 24x80", |bench| {
        bench.iter(|| {
            let mut arena = Arena::new(&mut scratch, s3m_core::int8::ALIGN);
            let f1 = arena.filled::<i8>(D, H8, W8, 37).unwrap();
            let f2 = arena.filled::<i8>(D, H8, W8, -91).unwrap();
            black_box(s3m_core::int8::ops::corr::pyramid(&mut arena, f1, f2, &CORR).unwrap());
        })
    });
    g.finish();
    c.bench_function("correlation lookup f32 4 levels r4 24x80", |bench| {
        let mut arena = Arena::new(&mut scratch, 4);
        let f1 = arena.alloc::<f32>(D, H8, W8).unwrap();
        let f2 = arena.alloc::<f32>(D, H8, W8).unwrap();
        let pyramid = corr::pyramid(&mut arena, f1, f2, &CORR).unwrap();
        let flow = arena.filled::<f32>(1, H8, W8, -7.3).unwrap();
        let mark = arena.mark();
        bench.iter(|| {
            arena.release(mark);
            black_box(pyramid.lookup(&mut arena, flow).unwrap());
        })
    });
}

fn norms_and_pools(c: &mut Criterion) {
    let mut scratch = vec![0.5f32; 2 * C * 2 * H * 2 * W];
    c.bench_function("instance norm f32 64ch 48x160", |bench| {
        bench.iter(|| {
            let mut arena = Arena::new(&mut scratch, 4);
            let x = arena.alloc::<f32>(C, H, W).unwrap();
            instance_norm(&mut arena, x, 1e-5).unwrap();
            black_box(x);
        })
    });
    type Pool = fn(&mut Arena<'_>, Map<f32>) -> Result<Map<f32>, s3m_core::Error>;
    let pools: [(&str, Pool); 2] = [
        ("max pool 3x3/2 f32 64ch 96x320", max_pool_3x3s2),
        ("avg pool 3x3/2 f32 64ch 96x320", avg_pool_3x3s2),
    ];
    for (name, pool) in pools {
        c.bench_function(name, |bench| {
            bench.iter(|| {
                let mut arena = Arena::new(&mut scratch, 4);
                let x = arena.alloc::<f32>(C, 2 * H, 2 * W).unwrap();
                black_box(pool(&mut arena, x).unwrap());
            })
        });
    }
}

criterion_group!(benches, f32_conv, int8_conv, correlation, norms_and_pools);
criterion_main!(benches);
