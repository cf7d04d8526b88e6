//! The host build of the s3m ECU image end to end, against `s3m infer` on the same pairs:
//! int8 outputs byte for byte, f32 within decision 18's tolerances; its defmt log decoded
//! (defmt-decoder, in `s3m-ecu-log`) and checked line by line; fault tests (a flipped bit of
//! the weights, a scratch that does not fit, truncated and wrong-size frames).
//!
//! The host build lives in firmware-sim/host, outside the default workspace members (its
//! defmt-decoder would change features Burn shares), so these tests build it with cargo into
//! target/ecu-host — the directory scripts/test.sh tests that package in.

use image::RgbImage;
use s3m_ecu_tool as tool;
use s3m_firmware_sim::frame::{FRAME_HEADER, FrameHeader};
use s3m_trainer::config::Preset;
use s3m_trainer::export::random_model;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

struct HostBins {
    ecu: PathBuf,
    log: PathBuf,
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Builds `s3m-ecu-host` and `s3m-ecu-log` (once per test binary).
fn host_bins() -> &'static HostBins {
    static BINS: OnceLock<HostBins> = OnceLock::new();
    BINS.get_or_init(|| {
        let root = workspace();
        let target = root.join("target/ecu-host");
        let status = Command::new(env!("CARGO"))
            .current_dir(&root)
            .env("CARGO_TARGET_DIR", &target)
            .args(["build", "--locked", "-p", "s3m-ecu-host", "--bins"])
            .status()
            .expect("cargo runs");
        assert!(status.success(), "building firmware-sim/host failed");
        HostBins {
            ecu: target.join("debug/s3m-ecu-host"),
            log: target.join("debug/s3m-ecu-log"),
        }
    })
}

/// int8 and f32 tiny models, built once.
fn model(int8: bool) -> &'static [u8] {
    static M: OnceLock<(Vec<u8>, Vec<u8>)> = OnceLock::new();
    let m = M.get_or_init(|| {
        (
            random_model(Preset::Tiny, 7, true).expect("tiny int8"),
            random_model(Preset::Tiny, 7, false).expect("tiny f32"),
        )
    });
    if int8 { &m.0 } else { &m.1 }
}

const W: u32 = 96;
const H: u32 = 64;

/// A work folder with the model file and `n` textured pairs prepared as frames.
struct Work {
    dir: tempfile::TempDir,
    model: PathBuf,
    frames: Vec<tool::Prepared>,
}

impl Work {
    fn new(int8: bool, n: u32) -> Work {
        let dir = tempfile::tempdir().expect("temp dir");
        let model = dir.path().join("model.safetensors");
        std::fs::write(&model, model_bytes(int8)).expect("write model");
        let pairs = dir.path().join("pairs");
        for d in ["left", "right"] {
            std::fs::create_dir_all(pairs.join(d)).expect("mkdir");
        }
        for i in 0..n {
            let (l, r) = s3m_synth::synthetic_pair(W, H, 3 + i, 40 + u64::from(i));
            tool::save(&l, &pairs.join(format!("left/p{i}.png"))).expect("png");
            tool::save(&r, &pairs.join(format!("right/p{i}.png"))).expect("png");
        }
        let found = tool::find_pairs(&pairs).expect("pairs");
        assert_eq!(found.len(), n as usize);
        let frames = tool::prepare(&found, None, &dir.path().join("frames")).expect("prepare");
        Work { dir, model, frames }
    }

    fn path(&self, p: &str) -> PathBuf {
        self.dir.path().join(p)
    }

    /// Runs the host image in frames/ with `extra` arguments; returns its exit status.
    fn run_image(&self, weights: &Path, extra: &[&str]) -> i32 {
        let status = Command::new(&host_bins().ecu)
            .current_dir(self.path("frames"))
            .arg("--weights")
            .arg(weights)
            .args(["--width", &W.to_string(), "--height", &H.to_string()])
            .arg("--results")
            .arg(self.path("results.bin"))
            .arg("--log")
            .arg(self.path("defmt.bin"))
            .args(extra)
            .status()
            .expect("the host image runs");
        status.code().expect("exited")
    }

    /// The log, decoded by `s3m-ecu-log` with the host image's ELF.
    fn log(&self) -> Vec<String> {
        let out = Command::new(&host_bins().log)
            .arg(&host_bins().ecu)
            .arg(self.path("defmt.bin"))
            .output()
            .expect("s3m-ecu-log runs");
        assert!(
            out.status.success(),
            "log does not decode: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout)
            .expect("utf-8")
            .lines()
            .map(str::to_string)
            .collect()
    }

    /// `s3m infer` (in process, its own `run`) on frame `i`'s pair: its output folder.
    fn infer(&self, i: usize) -> PathBuf {
        let out = self.path(&format!("infer/{i:06}"));
        let args = s3m::infer::InferArgs {
            model: self.model.clone(),
            left: Some(self.frames[i].left.clone()),
            right: Some(self.frames[i].right.clone()),
            data: None,
            format: None,
            out: out.clone(),
            jobs: None,
            threads: 1,
            disparity_max: None,
        };
        s3m::infer::run(&args).expect("s3m infer runs");
        out
    }

    fn write_list(&self, names: &[&str]) {
        std::fs::write(self.path("frames/frames.txt"), names.join("\n")).expect("list");
    }
}

fn model_bytes(int8: bool) -> &'static [u8] {
    model(int8)
}

fn left(w: &Work, i: usize) -> RgbImage {
    s3m_data::read_rgb(&w.frames[i].left).expect("left png")
}

/// Runs the image over two pairs and compares every frame's files with `s3m infer`'s.
fn against_s3m_infer(int8: bool) {
    let w = Work::new(int8, 2);
    assert_eq!(
        w.run_image(&w.model, &[]),
        0,
        "all frames run: {:?}",
        w.log()
    );
    let stream = std::fs::read(w.path("results.bin")).expect("results");
    let recs = tool::read_results(&stream).expect("results parse");
    assert_eq!(recs.iter().map(|r| r.header.id).collect::<Vec<_>>(), [0, 1]);
    let mut table = s3m_core::TensorTable::new();
    let model = s3m_core::Model::new(model_bytes(int8), &mut table).expect("model");
    for (i, rec) in recs.iter().enumerate() {
        let dir = w.path(&format!("image/{i:06}"));
        let written = tool::render(rec, model_bytes(int8), &left(&w, i), &dir).expect("render");
        assert_eq!(written.len(), 5, "a joint model gives all five files");
        let files = tool::compare_dirs(&w.infer(i), &dir).expect("compare");
        assert_eq!(files.len(), 5, "{files:?}");
        for (name, same) in &files {
            assert!(same, "frame {i} {name}: not byte-identical to s3m infer");
        }
        // The values too (the pictures quantise them): against the core run directly.
        let (l, r) = (left(&w, i), s3m_data::read_rgb(&w.frames[i].right).unwrap());
        let pred = s3m::infer::predict(
            &model,
            &l,
            &r,
            &mut Vec::new(),
            &mut (),
            &s3m_core::exec::Serial,
        )
        .unwrap();
        let d = tool::disparity(rec).unwrap();
        let dmax = d
            .iter()
            .zip(pred.disparity.as_ref().unwrap())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        let labels = rec.labels.unwrap();
        let same = labels
            .iter()
            .zip(pred.labels.as_ref().unwrap())
            .filter(|(a, b)| a == b)
            .count() as f64
            / labels.len() as f64;
        if int8 {
            assert_eq!(dmax, 0.0, "int8: exact");
            assert_eq!(same, 1.0);
        } else {
            assert!(
                dmax <= 1e-3 && same >= 0.999,
                "f32: {dmax} px, {same} labels"
            );
        }
        assert!(
            d.iter().any(|&v| v > 0.0),
            "a disparity that is not all zero"
        );
    }
}

#[test]
fn int8_host_image_is_byte_identical_to_s3m_infer() {
    against_s3m_infer(true);
}

#[test]
fn f32_host_image_matches_s3m_infer() {
    against_s3m_infer(false);
}

#[test]
fn defmt_log_has_boot_frame_and_rejection_lines_and_the_loop_goes_on() {
    let w = Work::new(true, 2);
    let frames = w.path("frames");
    // Frame 7: frame 0 cut short; frame 8: a 64x32 frame; then a list entry that is missing.
    let good = std::fs::read(&w.frames[0].frame).unwrap();
    let mut cut = good[..good.len() - 100].to_vec();
    cut[..FRAME_HEADER].copy_from_slice(
        &FrameHeader {
            width: W,
            height: H,
            id: 7,
        }
        .encode(),
    );
    std::fs::write(frames.join("cut.s3mf"), &cut).unwrap();
    let small = tool::frame_bytes(8, &RgbImage::new(64, 32), &RgbImage::new(64, 32));
    std::fs::write(frames.join("small.s3mf"), small).unwrap();
    w.write_list(&[
        "000000.s3mf",
        "cut.s3mf",
        "small.s3mf",
        "absent.s3mf",
        "000001.s3mf",
    ]);
    assert_eq!(w.run_image(&w.model, &[]), 1, "rejections give status 1");

    let log = w.log();
    let mut table = s3m_core::TensorTable::new();
    let model = s3m_core::Model::new(model_bytes(true), &mut table).unwrap();
    let scratch = model.scratch_bytes(H as usize, W as usize).unwrap();
    let checksum = model.file().checksum();
    let expect = [
        format!(
            "INFO  boot ok: weights {} B crc32 {checksum:08x} int8 joint classes 15, 96x64, scratch {scratch} B",
            model_bytes(true).len()
        ),
        "INFO  frame 0 ok: cycles=None instructions=None time_us=Some(".to_string(),
        format!(
            "WARN  frame 7: rejected: truncated: {} B, a 96x64 frame has {} B",
            good.len() - 100,
            good.len()
        ),
        "WARN  frame 8: rejected: 64x32, the image is built for 96x64".to_string(),
        "WARN  frame #3: rejected: cannot read the frame file (IoError(2))".to_string(),
        "INFO  frame 1 ok: cycles=None instructions=None time_us=Some(".to_string(),
        "INFO  done: 5 frames, 2 ok, 3 rejected, 0 failed".to_string(),
    ];
    assert_eq!(log.len(), expect.len(), "{log:#?}");
    for (line, want) in log.iter().zip(&expect) {
        assert!(
            line.starts_with(want.as_str()),
            "{line:?} should start with {want:?}"
        );
    }
    for i in [1, 5] {
        assert!(
            log[i].ends_with(&format!(") scratch_high_water={scratch} B")),
            "{}",
            log[i]
        );
    }
    // The loop went on: frames 0 and 1 have results, in order, and nothing else.
    let stream = std::fs::read(w.path("results.bin")).unwrap();
    let ids: Vec<u32> = tool::read_results(&stream)
        .unwrap()
        .iter()
        .map(|r| r.header.id)
        .collect();
    assert_eq!(ids, [0, 1]);
}

#[test]
fn a_flipped_bit_in_the_weights_is_caught_at_boot() {
    let w = Work::new(true, 1);
    let good = model_bytes(true);
    let len = good.len();
    // In the JSON header, in the first tensor's data, in the middle, in the last byte.
    let header = u64::from_le_bytes(good[..8].try_into().unwrap()) as usize;
    for bit in [8 * 40 + 3, 8 * (8 + header) + 1, 4 * len, 8 * len - 1] {
        let mut bad = good.to_vec();
        tool::flip_bit(&mut bad, bit).unwrap();
        let path = w.path("flipped.safetensors");
        std::fs::write(&path, &bad).unwrap();
        let _ = std::fs::remove_file(w.path("results.bin"));
        // The scratch as the image was built for the good file.
        let scratch = s3m_core::Model::new(good, &mut s3m_core::TensorTable::new())
            .unwrap()
            .scratch_len(H as usize, W as usize)
            .unwrap()
            .to_string();
        assert_eq!(
            w.run_image(&path, &["--scratch-len", &scratch]),
            2,
            "bit {bit}"
        );
        let log = w.log();
        assert_eq!(log.len(), 1, "only the boot failure: {log:?}");
        assert!(
            log[0].starts_with(&format!(
                "ERROR boot: FAILED: linked weights ({len} B) rejected: "
            )),
            "bit {bit}: {log:?}"
        );
        if bit >= 8 * (8 + header) {
            assert!(log[0].contains("checksum mismatch"), "bit {bit}: {log:?}");
        }
        assert!(!w.path("results.bin").exists(), "no frame ran");
    }
}

#[test]
fn a_scratch_that_does_not_fit_the_weights_refuses_to_boot() {
    let w = Work::new(true, 1);
    let needed = s3m_core::Model::new(model_bytes(true), &mut s3m_core::TensorTable::new())
        .unwrap()
        .scratch_len(H as usize, W as usize)
        .unwrap();
    for linked in [needed - 1, needed + 1] {
        assert_eq!(
            w.run_image(&w.model, &["--scratch-len", &linked.to_string()]),
            2
        );
        assert_eq!(
            w.log(),
            [format!(
                "ERROR boot: FAILED: the model needs {needed} scratch elements at 96x64, the image has {linked}"
            )]
        );
    }
    // With what the planner says, it boots and runs.
    assert_eq!(
        w.run_image(&w.model, &["--scratch-len", &needed.to_string()]),
        0
    );
}
