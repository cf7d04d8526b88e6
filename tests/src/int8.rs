//! The int8 network end to end: a float model calibrated and quantised by the exporter, then
//! the core's integer path against the trainer's integer reference, tap by tap, bit for bit
//! (decision 18; docs/int8-scheme.md).

use crate::parity::image;
use image::RgbImage;
use s3m_core::{Model, Observer, Outputs, Stage, TapData};
use s3m_trainer::quant::calibrate::{RangeMethod, Ranges};
use s3m_trainer::quant::export::{Options, WeightClip, quantise};
use s3m_trainer::quant::reference::Reference;

/// One layer output as integers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IntTap {
    pub name: String,
    pub shape: [usize; 3],
    pub data: Vec<i64>,
}

/// The core's taps of one run.
#[derive(Default)]
pub struct TapRecorder {
    pub taps: Vec<IntTap>,
}

impl Observer for TapRecorder {
    fn stage(&mut self, _: Stage) {}
    fn wants_taps(&self) -> bool {
        true
    }
    fn tap(&mut self, name: &str, shape: [usize; 3], data: TapData<'_>) {
        let data = match data {
            TapData::I8(v) => v.iter().map(|&x| x.into()).collect(),
            TapData::I16(v) => v.iter().map(|&x| x.into()).collect(),
            TapData::I32(v) => v.iter().map(|&x| x.into()).collect(),
            TapData::F32(_) => panic!("tap {name}: an int8 model tapped floats"),
        };
        self.taps.push(IntTap {
            name: name.to_string(),
            shape,
            data,
        });
    }
}

/// The int8 file of the f32 file `float`, calibrated (min/max) on `calib`.
pub fn quantised(float: &[u8], calib: &[(RgbImage, RgbImage)]) -> Vec<u8> {
    let mut table = s3m_core::TensorTable::new();
    let model = Model::new(float, &mut table).expect("the float file loads");
    let mut ranges = Ranges::default();
    let mut scratch = Vec::new();
    for (l, r) in calib {
        let (w, h) = l.dimensions();
        ranges
            .run(
                &model,
                &mut scratch,
                (l.as_raw(), r.as_raw()),
                (h as usize, w as usize),
            )
            .expect("calibration runs");
    }
    let opts = Options {
        ranges: RangeMethod::MinMax,
        weights: WeightClip::Max,
        source: "test".into(),
    };
    quantise(float, &ranges, &opts).expect("quantises").bytes
}

/// What the core's int8 path gives for a pair.
pub struct CoreRun {
    pub taps: Vec<IntTap>,
    pub disparity: Vec<f32>,
    pub labels: Vec<u8>,
    pub high_water: usize,
    pub scratch_bytes: usize,
}

pub fn core_run(file: &[u8], pair: &(RgbImage, RgbImage)) -> CoreRun {
    let mut table = s3m_core::TensorTable::new();
    let model = Model::new(file, &mut table).expect("the int8 file loads in the core");
    let (w, h) = pair.0.dimensions();
    let (w, h) = (w as usize, h as usize);
    let cfg = *model.config();
    let mut disparity = vec![f32::NAN; h * w];
    let mut labels = vec![u8::MAX; h * w];
    let mut scratch = vec![0.0f32; model.scratch_len(h, w).expect("scratch size")];
    let mut rec = TapRecorder::default();
    let mut out = Outputs {
        disparity: cfg.task.has_stereo().then_some(&mut disparity[..]),
        labels: cfg.task.has_semantics().then_some(&mut labels[..]),
        logits: None,
    };
    let stats = model
        .infer(
            &image(&pair.0),
            &image(&pair.1),
            &mut scratch,
            &mut out,
            &mut rec,
        )
        .expect("the core's int8 inference runs");
    CoreRun {
        taps: rec.taps,
        disparity,
        labels,
        high_water: stats.scratch_high_water,
        scratch_bytes: model.scratch_bytes(h, w).expect("scratch size"),
    }
}

/// Asserts the core and the reference agree on every tap and output of `pair`, bit for bit;
/// returns the number of taps compared.
pub fn assert_bit_exact(what: &str, file: &[u8], pair: &(RgbImage, RgbImage)) -> usize {
    let (w, h) = pair.0.dimensions();
    let reference = Reference::new(file).unwrap_or_else(|e| panic!("{what}: reference: {e}"));
    let expected = reference.run(pair.0.as_raw(), pair.1.as_raw(), h as usize, w as usize);
    let core = core_run(file, pair);
    assert_eq!(core.high_water, core.scratch_bytes, "{what}: scratch plan");
    for (i, (c, r)) in core.taps.iter().zip(&expected.taps).enumerate() {
        assert_eq!(
            (&c.name, c.shape),
            (&r.name, r.shape),
            "{what}: tap {i} differs in name or shape"
        );
        if let Some(p) = c.data.iter().zip(&r.data).position(|(a, b)| a != b) {
            let plane = c.shape[1] * c.shape[2];
            panic!(
                "{what}: tap {i} {}: first difference at channel {} pixel {}: core {} vs reference {} \
                 ({} of {} values differ)",
                c.name,
                p / plane,
                p % plane,
                c.data[p],
                r.data[p],
                c.data.iter().zip(&r.data).filter(|(a, b)| a != b).count(),
                c.data.len()
            );
        }
    }
    assert_eq!(
        core.taps.len(),
        expected.taps.len(),
        "{what}: the core has {} taps, the reference {}",
        core.taps.len(),
        expected.taps.len()
    );
    if let Some(d) = &expected.disparity {
        let core_q: Vec<i64> = core
            .disparity
            .iter()
            .map(|&v| (f64::from(v) * 65536.0) as i64)
            .collect();
        let ref_q: Vec<i64> = d.iter().map(|&v| i64::from(v)).collect();
        assert_eq!(core_q, ref_q, "{what}: disparity output");
    }
    if let Some(l) = &expected.labels {
        assert_eq!(&core.labels, l, "{what}: labels");
    }
    core.taps.len()
}
