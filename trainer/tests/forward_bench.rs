//! `s3m-train bench --forward`: the trainer's Burn forward next to the core, with the weights
//! of one file.

mod cli;
use cli::s3m_train;

use burn::store::ModuleSnapshot;
use burn::tensor::{Device, TensorData};
use s3m_core::classes::VKITTI2;
use s3m_trainer::config::Preset;
use s3m_trainer::export::random_net;
use s3m_trainer::export::{Precision, export, round_to_f16};
use s3m_trainer::forward::load_weights;
use s3m_trainer::model::network::S3mNet;
use std::path::Path;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The loader puts exactly the file's weights (f16 ones widened) into a fresh network, and
/// `s3m-train bench --forward` finds the core and Burn within the parity contract.
#[test]
fn bench_loads_the_weights_into_burn_and_compares() {
    let dir = tempfile::tempdir().unwrap();
    let net = round_to_f16(random_net(Preset::Tiny, VKITTI2.len(), 15).unwrap());
    let file = export(&net, &VKITTI2, Precision::F16);
    let loaded = load_weights(random_net(Preset::Tiny, VKITTI2.len(), 99).unwrap(), &file).unwrap();
    let values = |m: &S3mNet| {
        let mut v: Vec<(String, Vec<f32>)> = m
            .collect(None, None, false)
            .into_iter()
            .map(|t| {
                let (name, dtype, shape, _, bytes) = t.into_parts().unwrap();
                let data = TensorData::from_bytes(bytes, shape, dtype);
                (name, data.try_into_vec_as::<f32>().unwrap())
            })
            .collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    };
    assert!(
        values(&loaded) == values(&net),
        "loaded weights differ from the file's"
    );

    // A file of another network is refused, naming what does not fit.
    let mut other = Preset::Tiny.config(VKITTI2.len());
    other.encoder.matching_channels = 8;
    let e = load_weights(S3mNet::new(&other, &Device::flex()).unwrap(), &file)
        .expect_err("a mismatched network");
    assert!(e.contains("does not fit"), "{e}");

    let model = dir.path().join("tiny.safetensors");
    std::fs::write(&model, &file).unwrap();
    let (ok, out, err) = s3m_train(&[
        "bench",
        "--forward",
        "--model",
        s(&model),
        "--size",
        "64x40",
        "--runs",
        "1",
    ]);
    assert!(ok, "bench failed: {err}");
    println!("$ s3m-train bench --forward --model tiny.safetensors --size 64x40 --runs 1\n{out}");
    assert!(out.contains("size 64x40: f16 scratch "), "{out}");
    assert!(out.contains("size 64x40: 0.11 GMAC per frame"), "{out}");
    assert!(out.contains("fps") && out.contains("p99 ms"), "{out}");
    let burn = out
        .lines()
        .find(|l| l.trim_start().starts_with("burn f32"))
        .unwrap_or_else(|| panic!("no burn row: {out}"));
    // burn, f32, fps, p50, p99, min, × ref, max |Δd|, GMAC/s, % peak
    let diff: f32 = burn.split_whitespace().nth(7).unwrap().parse().unwrap();
    assert!(diff <= 1e-3, "core vs Burn: {diff} px\n{out}");
    assert!(
        out.lines().any(|l| l.trim_start().starts_with("core f16")),
        "{out}"
    );
}
