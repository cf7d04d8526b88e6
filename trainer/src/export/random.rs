//! A randomly initialised preset as a weight file (`s3m-train random`): small models for tests
//! and the ECU image's end-to-end run that need no training and no file outside git.

use crate::config::Preset;
use crate::export::{Precision, export};
use crate::model::network::S3mNet;
use crate::quant::calibrate::{RangeMethod, Ranges};
use crate::quant::export::{Options, WeightClip, quantise};
use burn::tensor::Device;
use s3m_core::classes::VKITTI2;

/// `preset` (joint, `classes` classes) with its weights drawn from `seed` on the CPU.
pub fn random_net(preset: Preset, classes: usize, seed: u64) -> Result<S3mNet, String> {
    let device = Device::flex();
    device.seed(seed);
    S3mNet::new(&preset.config(classes), &device).map_err(|e| format!("{preset} config: {e}"))
}

/// `preset` (joint, vKITTI2 classes) drawn from `seed`, as an f32 file or, with `int8`,
/// quantised by the exporter: min/max ranges calibrated on two synthetic 96×64 pairs, max
/// weight clip.
pub fn random_model(preset: Preset, seed: u64, int8: bool) -> Result<Vec<u8>, String> {
    let net = random_net(preset, VKITTI2.len(), seed)?;
    let float = export(&net, &VKITTI2, Precision::F32);
    if !int8 {
        return Ok(float);
    }
    let mut table = s3m_core::TensorTable::new();
    let model =
        s3m_core::Model::new(&float, &mut table).map_err(|e| format!("{preset} f32 file: {e}"))?;
    let mut ranges = Ranges::default();
    let mut scratch = Vec::new();
    for (i, shift) in [2u32, 5].into_iter().enumerate() {
        let (l, r) = s3m_synth::synthetic_pair(96, 64, shift, seed + 100 + i as u64);
        ranges
            .run(&model, &mut scratch, (l.as_raw(), r.as_raw()), (64, 96))
            .map_err(|e| format!("calibration: {e}"))?;
    }
    let opts = Options {
        ranges: RangeMethod::MinMax,
        weights: WeightClip::Max,
        source: format!("s3m-train random {preset} seed {seed}"),
    };
    quantise(&float, &ranges, &opts)
        .map(|q| q.bytes)
        .map_err(|e| format!("quantise: {e}"))
}
