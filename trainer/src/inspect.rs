//! Parameter counts per component of the paper and MACs at a size, for `s3m-train inspect`.

use crate::config::{ConfigError, CorrImpl, ModelConfig, PAD_MULTIPLE, Task};
use crate::model::blocks::count_macs;
use crate::model::corr::volume_macs;
use crate::model::network::{Mode, S3mNet};
use burn::store::ModuleSnapshot;
use burn::tensor::{Device, Tensor};

/// The component a parameter path belongs to: the paper's module names.
fn component(path: &str) -> &'static str {
    const PARTS: [(&str, &str); 10] = [
        ("stereo.encoder.matching", "matching head"),
        ("stereo.encoder.feature", "feature encoder"),
        ("stereo.encoder.context", "context encoder"),
        ("stereo.encoder", "joint encoder"),
        ("encoder", "joint encoder"),
        ("stereo.update.motion", "motion encoder"),
        ("stereo.update", "GRU update operator"),
        ("ffa.disparity_encoder", "disparity encoder E^D"),
        ("ffa", "FFA remap/encode/fuse"),
        ("decoder", "dense-skip decoder"),
    ];
    PARTS
        .iter()
        .find(|(p, _)| path.starts_with(p))
        .map_or("other", |(_, name)| name)
}

/// Trainable parameters per component (BN running statistics are buffers, not counted), in
/// the order the network runs them, and the total.
pub fn parameters(model: &S3mNet) -> (Vec<(&'static str, usize)>, usize) {
    let mut rows: Vec<(&'static str, usize)> = Vec::new();
    for t in model.collect(None, None, false) {
        if t.name.ends_with("running_mean") || t.name.ends_with("running_var") {
            continue;
        }
        let n: usize = t.shape.iter().product();
        let c = component(&t.name);
        match rows.iter_mut().find(|(name, _)| *name == c) {
            Some(row) => row.1 += n,
            None => rows.push((c, n)),
        }
    }
    let total = rows.iter().map(|r| r.1).sum();
    (rows, total)
}

/// MACs of one test-mode forward of one H×W pair (architecture §9's unit: conv and matmul
/// multiply-accumulates). Convolution cost is exactly proportional to the padded area, so it
/// is measured by running the network on a 64×64 probe with 1 and 2 iterations (the per-
/// iteration cost is constant) and scaled; the correlation volume (∝ h·w²) is counted exactly.
pub fn macs(cfg: &ModelConfig, h: usize, w: usize, device: &Device) -> Result<Macs, ConfigError> {
    const PROBE: usize = 64;
    let pad = |n: usize| n.div_ceil(PAD_MULTIPLE) * PAD_MULTIPLE;
    let (hp, wp) = (pad(h), pad(w));
    let f = 1 << cfg.encoder.n_downsample;
    let has_corr = cfg.task != Task::SegmentationOnly && cfg.corr.implementation == CorrImpl::Reg;
    let corr = |h: usize, w: usize| {
        if has_corr {
            volume_macs(1, h / f, w / f, cfg.encoder.matching_channels)
        } else {
            0
        }
    };
    let probe = |iters: usize| -> Result<u64, ConfigError> {
        let mut c = cfg.clone();
        c.update.test_iters = iters;
        let net = S3mNet::new(&c, device)?;
        let x = || Tensor::<4>::zeros([1, 3, PROBE, PROBE], device);
        let (_, n) = count_macs(|| net.forward(x(), x(), Mode::Test));
        Ok(n - corr(PROBE, PROBE))
    };
    let (one, two) = (probe(1)?, probe(2)?);
    let scale = |n: u64| (n as f64 * (hp * wp) as f64 / (PROBE * PROBE) as f64) as u64;
    let per_iteration = scale(two - one);
    let iters = cfg.update.test_iters as u64;
    Ok(Macs {
        padded: [hp, wp],
        total: scale(one) + (iters - 1) * per_iteration + corr(hp, wp),
        per_iteration,
        correlation: corr(hp, wp),
    })
}

/// The compute of one forward.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Macs {
    pub padded: [usize; 2],
    pub total: u64,
    pub per_iteration: u64,
    pub correlation: u64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Preset;
    use crate::model::blocks::conv;

    #[test]
    fn one_conv_counts_weights_times_output_pixels() {
        let device = Device::flex();
        let c = conv(3, 8, 3, 2, true, &device);
        let (y, n) = count_macs(|| c.forward(Tensor::zeros([2, 3, 16, 20], &device)));
        assert_eq!(y.dims(), [2, 8, 8, 10]);
        assert_eq!(n, 2 * 8 * 3 * 9 * 8 * 10);
        let (_, outside) = count_macs(|| ());
        assert_eq!(outside, 0);
    }

    #[test]
    fn scaled_probe_equals_a_direct_count() {
        let device = Device::flex();
        let cfg = Preset::Tiny.config(5);
        let m = macs(&cfg, 96, 160, &device).unwrap();
        let net = S3mNet::new(&cfg, &device).unwrap();
        let x = || Tensor::<4>::zeros([1, 3, 96, 160], &device);
        let (_, direct) = count_macs(|| net.forward(x(), x(), Mode::Test));
        assert_eq!(m.total, direct);
        assert_eq!(m.correlation, volume_macs(1, 24, 40, 16));
    }
}
