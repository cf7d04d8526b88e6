//! A RAFT-Stereo checkpoint written by the official code (the trainer's fixture,
//! `scripts/raft-stereo-fixture.py`) imported, exported and run on the core: the core's f32
//! disparity equals the official forward's to 1e-4 px.

use burn::tensor::Device;
use image::RgbImage;
use s3m_core::net::Outputs;
use s3m_core::{Model, TensorTable};
use s3m_tests::parity::image;
use s3m_trainer::config::Preset;
use s3m_trainer::export::{Precision, class_table, export};
use s3m_trainer::import::{Checkpoint, raft_stereo};
use s3m_trainer::model::network::S3mNet;
use std::path::Path;

fn fixture(name: &str) -> Checkpoint {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../trainer/tests/fixtures/raft-stereo");
    Checkpoint::open(&dir.join(name)).unwrap()
}

/// The fixture's 0–255 pixels (read from a PNG, so whole numbers) as an image.
fn rgb(pairs: &Checkpoint, name: &str, (h, w): (u32, u32)) -> RgbImage {
    let v = pairs.read_f32(name).unwrap();
    let plane = (h * w) as usize;
    RgbImage::from_fn(w, h, |x, y| {
        let i = (y * w + x) as usize;
        image::Rgb([0, 1, 2].map(|c| {
            let p = v[c * plane + i];
            assert_eq!(p, p.round(), "{name}: pixel {p}");
            p as u8
        }))
    })
}

#[test]
fn the_core_computes_the_official_disparity() {
    let ckpt = fixture("realtime.pth");
    let pairs = fixture("realtime-pairs.pth");
    let device = Device::flex();
    let mut cfg = Preset::RaftRealtime.config(19);
    cfg.update.hidden = 32; // the fixture's hidden dims
    let net = raft_stereo::load(S3mNet::new(&cfg, &device).unwrap(), &ckpt).unwrap();
    let classes = class_table(s3m_data::Format::Kitti2015, net.config()).unwrap();
    let file = export(&net, classes, Precision::F32);
    let mut table = TensorTable::new();
    let core = Model::new(&file, &mut table).unwrap();
    for (crop, (h, w)) in [("64x128", (64, 128)), ("96x320", (96, 320))] {
        let left = rgb(&pairs, &format!("{crop}.left"), (h, w));
        let right = rgb(&pairs, &format!("{crop}.right"), (h, w));
        let (h, w) = (h as usize, w as usize);
        let mut scratch = vec![0.0f32; core.scratch_len(h, w).unwrap()];
        let mut disparity = vec![0.0; h * w];
        let mut out = Outputs {
            disparity: Some(&mut disparity),
            labels: None,
            logits: None,
        };
        core.infer(
            &image(&left),
            &image(&right),
            &mut scratch,
            &mut out,
            &mut (),
        )
        .unwrap();
        let theirs = pairs.read_f32(&format!("{crop}.disparity")).unwrap();
        let err = disparity
            .iter()
            .zip(&theirs)
            .fold(0f32, |m, (a, b)| m.max((a - b).abs()));
        eprintln!("core {crop}: max |Δd| {err:.3e} px");
        assert!(err <= 1e-4, "{crop}: max |Δd| {err} px");
    }
}
