//! The bodies of the fuzz targets: `fuzz_targets/*.rs` hand them libFuzzer's inputs, and
//! `tests/replay.rs` every file of the committed corpora, on stable and without libFuzzer.
//! Each returns normally on any input; a panic (a failed check here included) is a finding.

mod edit;

use arbitrary::{Arbitrary, Unstructured};
use s3m_core::file::Precision;
use s3m_core::{Image, Int8Model, Model, Outputs, TensorTable};
use s3m_firmware_sim::frame::{
    FRAME_HEADER, FrameHeader, HAS_DISPARITY, HAS_LABELS, RESULT_HEADER, ResultHeader, frame_len,
    list_lines, records,
};
use std::path::Path;
use std::sync::OnceLock;

/// The committed models: the tiny preset in int8 (`s3m-train random --preset tiny --int8
/// --seed 1`) and the smallest network in f32 (`examples/micro_model.rs`).
pub const TINY_INT8: &[u8] = include_bytes!("../models/tiny-int8.safetensors");
pub const MICRO_F32: &[u8] = include_bytes!("../models/micro-f32.safetensors");

/// Largest input side of the `infer` target: the network pads to multiples of 32, so up to
/// 64 × 64 covers one and two blocks per side (and crops), and every larger size only costs
/// more (a 32 × 32 inference already takes about 20 ms (micro) and 90 ms (tiny int8) under
/// coverage instrumentation).
const MAX_INFER_SIDE: usize = 64;

/// `Model::new` on arbitrary bytes.
pub fn weight_file(data: &[u8]) {
    load(data, &mut TensorTable::new());
}

/// `Model::new` on a committed model after the edits `data` describes ([`edit`]). The micro
/// model, if it still loads after its tensor bytes were changed (NaN, infinities, extremes),
/// also runs; an inference of the tiny int8 one (about 90 ms) would set the target's pace, and
/// the `infer` target runs it.
pub fn weight_edit(data: &[u8]) {
    let Some((file, weights_edited)) = edit::edited(data) else {
        return;
    };
    if let Some(model) = load(&file, &mut TensorTable::new())
        && weights_edited
        && model.file().precision() != Precision::Int8
    {
        let pixels = [0x5a; 3];
        let image = Image {
            width: 1,
            height: 1,
            rgb: &pixels,
        };
        run(&model, &image, &image, Requests::ALL);
    }
}

/// Loads `bytes`; a file that loads also loads as an [`Int8Model`] exactly when it is int8,
/// and can be planned for.
fn load<'a>(bytes: &'a [u8], table: &'a mut TensorTable) -> Option<Model<'a>> {
    let model = Model::new(bytes, table).ok()?;
    let int8 = model.file().precision() == Precision::Int8;
    assert_eq!(
        Int8Model::new(bytes, &mut TensorTable::new()).is_ok(),
        int8,
        "Int8Model::new and Model::new disagree"
    );
    let _ = model.scratch_bytes(1, 1);
    Some(model)
}

/// Which outputs an inference asks for.
#[derive(Arbitrary, Debug, Clone, Copy)]
struct Requests {
    disparity: bool,
    labels: bool,
    logits: bool,
}

impl Requests {
    const ALL: Self = Self {
        disparity: true,
        labels: true,
        logits: true,
    };
}

/// `infer` with a committed model on a pair of fuzz-chosen size (up to [`MAX_INFER_SIDE`]) and pixels.
pub fn infer(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let (Ok(int8), Ok(height), Ok(width), Ok(requests)) = (
        bool::arbitrary(&mut u),
        u.int_in_range(1..=MAX_INFER_SIDE),
        u.int_in_range(1..=MAX_INFER_SIDE),
        Requests::arbitrary(&mut u),
    ) else {
        return;
    };
    // Both images from the rest of the input, repeated (short inputs still fill them).
    let pixels = u.take_rest();
    let n = height * width * 3;
    let fill = |skip: usize| -> Vec<u8> {
        match pixels.is_empty() {
            true => vec![0; n],
            false => pixels.iter().cycle().skip(skip).take(n).copied().collect(),
        }
    };
    let (left, right) = (fill(0), fill(n));
    // Loaded once: validating the file would cost as much as the inference.
    static MODELS: OnceLock<[Model<'static>; 2]> = OnceLock::new();
    let [tiny, micro] = MODELS.get_or_init(|| {
        let table = || Box::leak(Box::new(TensorTable::new()));
        match (
            Model::new(TINY_INT8, table()),
            Model::new(MICRO_F32, table()),
        ) {
            (Ok(tiny), Ok(micro)) => [tiny, micro],
            _ => panic!("a committed model does not load"),
        }
    });
    let model = if int8 { tiny } else { micro };
    let image = |rgb| Image { width, height, rgb };
    run(model, &image(&left), &image(&right), requests);
}

/// Runs `model` on the pair into the `requests`ed outputs, in a scratch of exactly
/// `Model::scratch_bytes`; a valid pair must succeed, with labels inside the label space and
/// (int8: computed in integers) finite disparities.
fn run(model: &Model, left: &Image, right: &Image, requests: Requests) {
    let (h, w) = (left.height, left.width);
    let Ok(bytes) = model.scratch_bytes(h, w) else {
        panic!("no scratch size for a {w}x{h} pair");
    };
    let mut scratch = vec![0f32; bytes.div_ceil(4)];
    let classes = model.config().classes;
    let mut disparity = vec![0f32; h * w];
    let mut labels = vec![0u8; h * w];
    let mut logits = vec![0f32; classes * h * w];
    let mut outputs = Outputs {
        disparity: requests.disparity.then_some(&mut disparity[..]),
        labels: requests.labels.then_some(&mut labels[..]),
        logits: requests.logits.then_some(&mut logits[..]),
    };
    if let Err(e) = model.infer(left, right, &mut scratch, &mut outputs, &mut ()) {
        panic!("inference of a valid {w}x{h} pair failed: {e}");
    }
    if requests.labels {
        assert!(labels.iter().all(|&l| usize::from(l) < classes));
    }
    if requests.disparity && model.file().precision() == Precision::Int8 {
        assert!(disparity.iter().all(|d| d.is_finite()));
    }
}

/// The firmware's frame and result formats, and its frame lists: headers decode to what
/// encodes to the same bytes, records hold exactly their declared payload, list lines are
/// trimmed and never comments.
pub fn frame(data: &[u8]) {
    if let Some(h) = FrameHeader::decode(data) {
        assert_eq!(h.encode()[..], data[..FRAME_HEADER]);
        let _ = frame_len(h.width as usize, h.height as usize);
    }
    if let Some(h) = ResultHeader::decode(data) {
        assert_eq!(h.encode()[..], data[..RESULT_HEADER]);
    }
    let mut end = 0;
    for record in records(data) {
        let Ok(r) = record else { break };
        let n = (r.header.width as usize).checked_mul(r.header.height as usize);
        let Some(n) = n else {
            panic!("a record of {}x{} pixels", r.header.width, r.header.height);
        };
        assert_eq!(r.disparity.is_some(), r.header.flags & HAS_DISPARITY != 0);
        assert_eq!(r.labels.is_some(), r.header.flags & HAS_LABELS != 0);
        let d = r.disparity.map_or(0, <[u8]>::len);
        let l = r.labels.map_or(0, <[u8]>::len);
        if r.disparity.is_some() {
            assert_eq!(
                Some(d),
                n.checked_mul(4),
                "disparity bytes of a {n}-pixel record"
            );
            assert_eq!(r.disparity_at(n.wrapping_sub(1)).is_some(), n > 0);
            assert!(r.disparity_at(n).is_none());
        }
        if r.labels.is_some() {
            assert_eq!(l, n, "label bytes of a {n}-pixel record");
        }
        end += RESULT_HEADER + d + l;
        assert!(end <= data.len());
    }
    for line in list_lines(data) {
        assert!(!line.is_empty() && line[0] != b'#' && line.trim_ascii() == line);
    }
}

/// The dataset readers' decoders (the first byte picks one) on the rest of the input: what
/// decodes has one value per pixel.
pub fn dataset(data: &[u8]) {
    let Some((&which, bytes)) = data.split_first() else {
        return;
    };
    let path = Path::new("fuzz");
    let pixels = |w: u32, h: u32| w as usize * h as usize;
    match which % 5 {
        0 => disparity(s3m_data::decode_kitti_disparity(path, bytes)),
        1 => disparity(s3m_data::decode_pfm_disparity(path, bytes)),
        2 => {
            let fb = s3m_data::DEFAULT_FOCAL_PX * s3m_data::DEFAULT_BASELINE_M * 100.0;
            disparity(s3m_data::decode_depth_disparity(path, bytes, fb));
        }
        3 => {
            if let Ok((w, h, ids)) = s3m_data::decode_png_u8_gray(path, bytes) {
                assert_eq!(ids.len(), pixels(w, h));
            }
        }
        _ => {
            if let Ok(l) = s3m_data::decode_vkitti2_labels(path, bytes) {
                assert_eq!(l.ids.len(), pixels(l.width, l.height));
            }
        }
    }
}

fn disparity(d: Result<s3m_data::Disparity, s3m_data::DataError>) {
    if let Ok(d) = d {
        let n = d.width as usize * d.height as usize;
        assert_eq!((d.values.len(), d.valid.len()), (n, n));
        for (&v, &ok) in d.values.iter().zip(&d.valid) {
            assert!(if ok {
                v.is_finite() && v > 0.0
            } else {
                v == 0.0
            });
        }
    }
}
