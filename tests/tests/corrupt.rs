//! Corrupt weight files and wrong inputs give specific errors, never a panic or a silently
//! different network.

// s3m_core::Error carries tensor names inline (the core has no allocator).
#![allow(clippy::result_large_err)]

use burn::tensor::Device;
use s3m_core::classes::VKITTI2;
use s3m_core::net::Outputs;
use s3m_core::{Error, Image, Model};
use s3m_tests::reseal;
use s3m_trainer::config::{ModelConfig, Preset, Task};
use s3m_trainer::export::{Precision, export};
use s3m_trainer::model::network::S3mNet;

/// The smallest network of the paper's topology: one GRU level, widths of 1–2, two classes.
fn micro() -> ModelConfig {
    let mut c = Preset::Tiny.config(2);
    c.encoder.widths = [2, 2, 2, 2];
    c.encoder.matching_channels = 2;
    c.corr.levels = 1;
    c.corr.radius = 1;
    c.update.gru_levels = 1;
    c.update.hidden = 2;
    c.update.motion = [1, 1, 1, 1];
    c.update.head_hidden = 2;
    c.update.test_iters = 1;
    c.ffa.disparity_encoder.stem = 1;
    c.ffa.disparity_encoder.widths = [1, 1, 1, 1];
    c.ffa.taps = [1, 2, 3];
    c
}

fn file(cfg: &ModelConfig) -> Vec<u8> {
    let device = Device::flex();
    device.seed(5);
    let net = S3mNet::new(cfg, &device).expect("valid config");
    export(&net, &VKITTI2[..cfg.classes], Precision::F32)
}

/// `file` with the first occurrence of `from` replaced by `to` (same length) and resealed.
fn edited(file: &[u8], from: &str, to: &str) -> Vec<u8> {
    assert_eq!(from.len(), to.len());
    let mut f = file.to_vec();
    let at = f
        .windows(from.len())
        .position(|w| w == from.as_bytes())
        .unwrap_or_else(|| panic!("`{from}` is in the header"));
    f[at..at + from.len()].copy_from_slice(to.as_bytes());
    reseal(&mut f);
    f
}

/// `file` with its stored config edited (the header rewritten around the same data, resealed).
fn with_config(file: &[u8], edit: impl Fn(&mut serde_json::Value)) -> Vec<u8> {
    let n = u64::from_le_bytes(file[..8].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&file[8..8 + n]).unwrap();
    let meta = &mut header["__metadata__"];
    let mut config: serde_json::Value =
        serde_json::from_str(meta["config"].as_str().unwrap()).unwrap();
    edit(&mut config);
    meta["config"] = serde_json::Value::String(config.to_string());
    let mut text = header.to_string().into_bytes();
    while !(8 + text.len()).is_multiple_of(8) {
        text.push(b' ');
    }
    let mut out = (text.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&text);
    out.extend_from_slice(&file[8 + n..]);
    reseal(&mut out);
    out
}

fn name(e: Error) -> String {
    match e {
        Error::TensorMissing { name } | Error::TensorShape { name, .. } => name.to_string(),
        other => panic!("not a tensor error: {other}"),
    }
}

#[test]
fn every_single_bit_flip_is_rejected() {
    // The stereo-only variant of the micro network: a whole model file of a few thousand bytes.
    let mut cfg = micro();
    cfg.task = Task::StereoOnly;
    let f = file(&cfg);
    Model::new(&f, &mut s3m_core::TensorTable::new()).expect("the intact file loads");
    // The CRC covers everything but its own digits, and a flipped digit changes the stored
    // value: every one of the file's bits matters, so every flip must be caught.
    let accepted: Vec<(usize, u8)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..2)
            .map(|part| {
                let f = &f;
                s.spawn(move || {
                    let mut g = f.clone();
                    let mut accepted = Vec::new();
                    for byte in (part..f.len()).step_by(2) {
                        for bit in 0..8 {
                            g[byte] ^= 1 << bit;
                            if Model::new(&g, &mut s3m_core::TensorTable::new()).is_ok() {
                                accepted.push((byte, bit));
                            }
                            g[byte] ^= 1 << bit;
                        }
                    }
                    accepted
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap())
            .collect()
    });
    assert!(
        accepted.is_empty(),
        "flips accepted (byte, bit): {accepted:?}"
    );
    eprintln!(
        "all {} single-bit flips of a {}-byte file rejected",
        8 * f.len(),
        f.len()
    );
}

#[test]
fn damaged_files_name_what_is_wrong() {
    let f = file(&micro());
    let n = u64::from_le_bytes(f[..8].try_into().unwrap()) as usize;
    for len in [0, 7, 8, 8 + n - 1] {
        assert!(
            matches!(
                Model::new(&f[..len], &mut s3m_core::TensorTable::new()),
                Err(Error::Truncated { .. })
            ),
            "truncated to {len}: {:?}",
            Model::new(&f[..len], &mut s3m_core::TensorTable::new()).err()
        );
    }
    let short = Model::new(&f[..f.len() - 4], &mut s3m_core::TensorTable::new()).err();
    assert!(
        matches!(short, Some(Error::Truncated { .. })),
        "data cut short: {short:?}"
    );

    let mut flipped = f.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 0x10;
    assert!(matches!(
        Model::new(&flipped, &mut s3m_core::TensorTable::new()),
        Err(Error::Checksum { .. })
    ));

    let v2 = edited(&f, "\"format_version\":\"1\"", "\"format_version\":\"2\"");
    assert!(matches!(
        Model::new(&v2, &mut s3m_core::TensorTable::new()),
        Err(Error::FormatVersion {
            found: 2,
            supported: 1
        })
    ));

    let missing = edited(&f, "decoder.classifier.bias", "decoder.classifiez.bias");
    assert_eq!(
        name(Model::new(&missing, &mut s3m_core::TensorTable::new()).unwrap_err()),
        "decoder.classifier.bias"
    );

    // The classifier is [2 classes, 1 channel, 3, 3]; [1, 2, 3, 3] has as many elements.
    let reshaped = edited(&f, "\"shape\":[2,1,3,3]", "\"shape\":[1,2,3,3]");
    let e = Model::new(&reshaped, &mut s3m_core::TensorTable::new()).unwrap_err();
    assert!(matches!(e, Error::TensorShape { .. }), "{e}");
    assert!(e.to_string().contains("[1, 2, 3, 3]"), "{e}");

    // The same weights under a config that needs fewer of them: the decoder's are left over.
    Model::new(&with_config(&f, |_| {}), &mut s3m_core::TensorTable::new())
        .expect("rewriting the header alone changes nothing");
    let stereo_only = with_config(&f, |c| c["task"] = "stereoonly".into());
    let e = Model::new(&stereo_only, &mut s3m_core::TensorTable::new()).unwrap_err();
    assert!(matches!(e, Error::UnusedTensor { .. }), "{e}");
    // And one that needs more: a second GRU level's weights are absent.
    let deeper = with_config(&f, |c| c["update"]["gru_levels"] = 2.into());
    assert!(matches!(
        Model::new(&deeper, &mut s3m_core::TensorTable::new()),
        Err(Error::TensorMissing { .. })
    ));
}

#[test]
fn wrong_inputs_are_errors() {
    let f = file(&micro());
    let mut table = s3m_core::TensorTable::new();
    let model = Model::new(&f, &mut table).unwrap();
    let (w, h) = (40, 24);
    let rgb = vec![100u8; w * h * 3];
    let img = Image {
        width: w,
        height: h,
        rgb: &rgb,
    };
    let other = Image {
        width: w - 8,
        height: h,
        rgb: &rgb[..(w - 8) * h * 3],
    };
    let mut scratch = vec![0.0f32; model.scratch_len(h, w).unwrap()];
    let mut disparity = vec![0.0f32; w * h];
    let run = |l: &Image, r: &Image, scratch: &mut [f32], d: &mut [f32]| {
        let mut out = Outputs {
            disparity: Some(d),
            ..Outputs::default()
        };
        model.infer(l, r, scratch, &mut out, &mut ())
    };
    assert!(matches!(
        run(&img, &other, &mut scratch, &mut disparity),
        Err(Error::PairMismatch {
            left: [40, 24],
            right: [32, 24]
        })
    ));
    let short = Image {
        rgb: &rgb[1..],
        ..img
    };
    assert!(matches!(
        run(&short, &short, &mut scratch, &mut disparity),
        Err(Error::InputSize { .. })
    ));
    let empty = Image {
        width: 0,
        height: 0,
        rgb: &[],
    };
    let e = run(&empty, &empty, &mut scratch, &mut disparity).unwrap_err();
    assert_eq!(
        e,
        Error::ImageSides {
            width: 0,
            height: 0
        }
    );
    assert_eq!(
        e.to_string(),
        "image 0x0: each side must be 1 to 8192 pixels"
    );
    let n = scratch.len();
    assert!(matches!(
        run(&img, &img, &mut scratch[..n - 1], &mut disparity),
        Err(Error::ScratchTooSmall { needed, got }) if needed == 4 * n && got == 4 * (n - 1)
    ));
    assert!(matches!(
        run(&img, &img, &mut scratch, &mut disparity[1..]),
        Err(Error::OutputSize {
            what: "disparity",
            ..
        })
    ));
    let stats = run(&img, &img, &mut scratch, &mut disparity).expect("a valid pair runs");
    assert_eq!(stats.scratch_high_water, 4 * n);
    // A uniform pair has no texture to match; the disparity is still finite everywhere.
    assert!(disparity.iter().all(|d| d.is_finite()));
}
