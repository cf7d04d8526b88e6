//! The semantic consistency-guided (SCG) loss (paper Sect. III-D, decisions 9–10): a weight
//! map W from the ground-truth labels that rises towards 1 at class boundaries scales both the
//! cross-entropy L_ss and the sequence L1 of the disparity predictions L_sm.
//!
//! Labels outside `0..classes` (255 = [`IGNORE`](s3m_core::classes::IGNORE) in every dataset)
//! are ignored, as in the segmentation metrics.

use crate::config::ConfigError;
use burn::tensor::activation::log_softmax;
use burn::tensor::module::avg_pool2d;
use burn::tensor::ops::AvgPoolOptions;
use burn::tensor::{Bool, Device, Int, Tensor};
use serde::{Deserialize, Serialize};

/// Parameters of the SCG loss.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LossConfig {
    /// α in w = (1 − α) + α·W; 0.1 (the paper's ablation optimum). 0 gives the plain losses.
    pub alpha: f32,
    /// Side of the average-pooling window P over the one-hot volume, odd; 5 (the paper gives
    /// none). Stride 1 and padding k/2 keep W at label resolution.
    pub pool_kernel: usize,
    /// γ: prediction i of N weighs γ^(N−i) in L_sm; 0.9.
    pub gamma: f32,
    /// Ground-truth disparities (px) at or above this are left out of L_sm; 192 (the paper's
    /// maximum disparity; the authors' code used 700).
    pub max_disparity: f32,
}

impl Default for LossConfig {
    fn default() -> Self {
        Self {
            alpha: 0.1,
            pool_kernel: 5,
            gamma: 0.9,
            max_disparity: 192.0,
        }
    }
}

impl LossConfig {
    /// Checks what the loss relies on; the message says what to change.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let err = |m: String| Err(ConfigError(m));
        if self.pool_kernel.is_multiple_of(2) {
            return err(format!(
                "loss pool_kernel is {}; use an odd size",
                self.pool_kernel
            ));
        }
        if !(0.0..=1.0).contains(&self.alpha) {
            return err(format!("loss alpha is {}; use 0..=1", self.alpha));
        }
        if !(self.gamma > 0.0 && self.max_disparity > 0.0) {
            return err("loss gamma and max_disparity must be positive".into());
        }
        Ok(())
    }
}

/// One-hot volume V^3D [B, C, H, W]; ignored pixels get an all-zero row.
fn one_hot(labels: Tensor<3, Int>, classes: usize) -> Tensor<4> {
    let [b, h, w] = labels.dims();
    let ids = Tensor::<1, Int>::arange(0..classes as i64, (&labels.device(), labels.dtype()))
        .reshape([1, classes, 1, 1])
        .expand([b, classes, h, w]);
    labels
        .unsqueeze_dim::<4>(1)
        .expand([b, classes, h, w])
        .equal(ids)
        .float()
}

/// w = (1 − α) + α·W.
fn pixel_weight(boundary: Tensor<3>, alpha: f32) -> Tensor<3> {
    boundary * alpha + (1.0 - alpha)
}

/// The per-pixel SCG weight w [B, H, W] of labels [B, H, W]: V^I = P(V^3D) (k×k average,
/// stride 1, padding k/2 not counted, so image borders are not taken for class boundaries),
/// V^N = exp(−(2V^I − 1)²), W = max_c V^N_c ∈ [e^−1, 1], w = (1 − α) + α·W. No gradient.
///
/// Ignored pixels count in the window as belonging to no class, so a pixel next to an ignored
/// region is weighted like one at a class boundary.
///
/// # Panics
/// If `cfg.pool_kernel` is even ([`LossConfig::validate`] rejects it).
pub fn scg_weight_map(labels: Tensor<3, Int>, classes: usize, cfg: &LossConfig) -> Tensor<3> {
    let k = cfg.pool_kernel;
    assert!(k % 2 == 1, "the SCG pooling window must be odd, got {k}");
    let pool = AvgPoolOptions::new([k, k])
        .with_stride([1, 1])
        .with_padding([k / 2, k / 2])
        .with_count_include_pad(false);
    let inter_class = avg_pool2d(one_hot(labels, classes), pool);
    let normalised = (inter_class * 2.0 - 1.0).square().neg().exp();
    pixel_weight(normalised.max_dim(1).squeeze_dim::<3>(1), cfg.alpha).detach()
}

/// L_ss: cross-entropy of logits [B, C, H, W] against labels [B, H, W], each pixel scaled by
/// `weight` [B, H, W], averaged over the labelled pixels (0 when there are none). The
/// log-softmax subtracts the per-pixel maximum, so large logits do not overflow.
pub fn segmentation_loss(
    logits: Tensor<4>,
    labels: Tensor<3, Int>,
    weight: Tensor<3>,
) -> Tensor<1> {
    let target = one_hot(labels, logits.dims()[1]);
    let labelled = target.clone().sum().clamp_min(1.0);
    let log_p = (log_softmax(logits, 1) * target)
        .sum_dim(1)
        .squeeze_dim::<3>(1);
    (log_p * weight).sum().neg() / labelled
}

/// L_sm: Σ_i γ^(N−i) · mean over valid pixels of w·|D_i − D_gt| for the N predictions
/// `disparities` (positive, [B, 1, H, W], oldest first). A pixel is valid where `valid` is set
/// and D_gt < `cfg.max_disparity`; the values of invalid pixels are never read. 0 without
/// predictions or valid pixels.
pub fn stereo_loss(
    disparities: &[Tensor<4>],
    gt: Tensor<4>,
    valid: Tensor<4, Bool>,
    weight: Tensor<3>,
    cfg: &LossConfig,
) -> Tensor<1> {
    let valid = valid.bool_and(gt.clone().lower_elem(cfg.max_disparity));
    let invalid = valid.clone().bool_not();
    // Zeroing the GT too keeps NaN or infinite fillers out of the error and its gradient.
    let gt = gt.mask_fill(invalid.clone(), 0.0);
    let count = valid.float().sum().clamp_min(1.0);
    let weight = weight.unsqueeze_dim::<4>(1);
    let n = disparities.len();
    disparities
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let err = (d.clone() - gt.clone())
                .abs()
                .mask_fill(invalid.clone(), 0.0);
            (err * weight.clone()).sum() * cfg.gamma.powi((n - 1 - i) as i32)
        })
        .reduce(|a, b| a + b)
        .map_or_else(|| Tensor::zeros([1], &gt.device()), |sum| sum / count)
}

/// The pixels each term of [`scg_loss`] averages over in a batch of `samples`: labelled ones
/// (a class id below `classes`: one-hot rows of other ids are empty) and valid disparities below
/// `cfg.max_disparity`. Data parallel weights each device's shard by its share of these
/// (train::step), so that the shards' losses add up to the whole batch's.
pub fn loss_pixels(samples: &[s3m_data::Sample], classes: usize, cfg: &LossConfig) -> [usize; 2] {
    samples.iter().fold([0, 0], |[l, v], s| {
        let labelled = s.gt.labels.as_ref().map_or(0, |x| {
            x.ids.iter().filter(|&&i| usize::from(i) < classes).count()
        });
        let valid = s.gt.disparity.as_ref().map_or(0, |d| {
            d.values
                .iter()
                .zip(&d.valid)
                .filter(|&(&v, &ok)| ok && v < cfg.max_disparity)
                .count()
        });
        [l + labelled, v + valid]
    })
}

/// Disparity ground truth of a batch: positive disparity [B, 1, H, W] and where it exists.
#[derive(Debug, Clone)]
pub struct StereoTarget {
    pub disparity: Tensor<4>,
    pub valid: Tensor<4, Bool>,
}

/// The ground truth a batch has. A missing part gives a zero loss term; within a batch, a
/// sample without labels has all-ignore labels and one without disparity an all-false mask.
#[derive(Debug, Clone, Default)]
pub struct Targets {
    /// Class ids [B, H, W].
    pub labels: Option<Tensor<3, Int>>,
    pub stereo: Option<StereoTarget>,
}

/// The SCG loss and its two terms, each a one-element tensor.
#[derive(Debug, Clone)]
pub struct LossParts {
    /// L_scg = L_ss + L_sm.
    pub total: Tensor<1>,
    pub segmentation: Tensor<1>,
    pub stereo: Tensor<1>,
}

/// L_scg = L_ss + L_sm for one batch.
///
/// `logits` is `None` for a stereo-only network and `disparities` empty for a
/// segmentation-only one; a term whose prediction or ground truth is missing is zero (on
/// `device`, untracked). Without labels L_sm uses the weight of all-ignore labels,
/// (1 − α) + α·e^−1 everywhere, so that labelled and unlabelled batches weigh the same.
pub fn scg_loss(
    logits: Option<Tensor<4>>,
    disparities: &[Tensor<4>],
    targets: Targets,
    classes: usize,
    cfg: &LossConfig,
    device: &Device,
) -> LossParts {
    let weight = targets
        .labels
        .clone()
        .map(|labels| scg_weight_map(labels, classes, cfg));
    let segmentation = match (logits, targets.labels, weight.clone()) {
        (Some(logits), Some(labels), Some(weight)) => {
            assert_eq!(logits.dims()[1], classes, "one logit per class");
            segmentation_loss(logits, labels, weight)
        }
        _ => Tensor::zeros([1], device),
    };
    let stereo = match targets.stereo {
        Some(t) if !disparities.is_empty() => {
            let weight = weight.unwrap_or_else(|| {
                let [b, _, h, w] = t.disparity.dims();
                pixel_weight(Tensor::full([b, h, w], (-1.0f32).exp(), device), cfg.alpha)
            });
            stereo_loss(disparities, t.disparity, t.valid, weight, cfg)
        }
        _ => Tensor::zeros([1], device),
    };
    LossParts {
        total: segmentation.clone() + stereo.clone(),
        segmentation,
        stereo,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Distribution, TensorData};
    use s3m_core::classes::IGNORE;

    fn floats<const D: usize>(values: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
        Tensor::from_data(TensorData::new(values, shape), device)
    }

    /// One label map [1, rows, columns].
    fn labels(rows: &[Vec<i64>], device: &Device) -> Tensor<3, Int> {
        let shape = [1, rows.len(), rows[0].len()];
        Tensor::from_data(TensorData::new(rows.concat(), shape), device)
    }

    fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.try_into_vec_as::<f32>().unwrap()
    }

    fn close(a: f32, b: f64, what: &str) {
        assert!(
            (f64::from(a) - b).abs() <= 1e-5 * b.abs().max(1.0),
            "{what}: {a} vs {b}"
        );
    }

    /// W alone: α = 1 makes w = W.
    fn boundary_map(labels: Tensor<3, Int>, classes: usize) -> Vec<f32> {
        values(scg_weight_map(
            labels,
            classes,
            &LossConfig {
                alpha: 1.0,
                ..LossConfig::default()
            },
        ))
    }

    #[test]
    fn homogeneous_windows_give_e_inverse() {
        let device = Device::flex();
        let ignore = i64::from(IGNORE);
        // One class, ignore (255) and a label beyond the classes: every window is uniform.
        for id in [2, ignore, 9] {
            let w = boundary_map(labels(&vec![vec![id; 7]; 7], &device), 4);
            assert!(w.iter().all(|&x| x == (-1f32).exp()), "{id}: {w:?}");
        }
        let w = scg_weight_map(
            labels(&vec![vec![1; 7]; 7], &device),
            4,
            &LossConfig::default(),
        );
        for x in values(w) {
            close(x, 0.9 + 0.1 * (-1f64).exp(), "w = (1 − α) + α·e^−1");
        }
    }

    /// Columns 0–1 are class 0, the rest class 1. With a 5×5 window whose padding does not
    /// count, every pixel of column 1 sees columns 0..=3: class 0 covers exactly half of it.
    #[test]
    fn a_half_covered_window_gives_one() {
        let device = Device::flex();
        let row: Vec<i64> = (0..8).map(|x| i64::from(x >= 2)).collect();
        let w = boundary_map(labels(&vec![row; 6], &device), 2);
        // Class-0 share per column: 2/3, 2/4, 2/5, 1/5, then 0.
        let share = [2.0 / 3.0, 0.5, 0.4, 0.2, 0.0, 0.0, 0.0, 0.0];
        for (p, &x) in w.iter().enumerate() {
            let v: f64 = share[p % 8];
            close(x, (-(2.0 * v - 1.0).powi(2)).exp(), &format!("pixel {p}"));
            if p % 8 == 1 {
                assert_eq!(x, 1.0, "V = 0.5 must give W = 1 exactly");
            }
        }
    }

    #[test]
    fn alpha_zero_gives_plain_cross_entropy_and_sequence_l1() {
        let device = Device::flex();
        let cfg = LossConfig {
            alpha: 0.0,
            ..LossConfig::default()
        };
        // Logits [1, 3, 2, 3]: class c at pixel p is LOGITS[c][p].
        const LOGITS: [[f32; 6]; 3] = [
            [2.0, -1.0, 0.5, 3.0, 0.0, 1.5],
            [0.0, 0.5, 2.5, -2.0, 1.0, 0.0],
            [1.0, 4.0, -0.5, 0.0, -1.0, 2.0],
        ];
        let ids = [0, 2, 1, i64::from(IGNORE), 1, 0];
        let plain_ce = [0, 1, 2, 4, 5]
            .iter()
            .map(|&p| {
                let lse = LOGITS
                    .iter()
                    .map(|c| f64::from(c[p]).exp())
                    .sum::<f64>()
                    .ln();
                lse - f64::from(LOGITS[ids[p] as usize][p])
            })
            .sum::<f64>()
            / 5.0;
        // Disparity: pixel 2 has no GT, pixel 4 is at the maximum disparity.
        let gt = [10.0, 20.0, 0.0, 5.0, 192.0, 50.0];
        let valid = [true, true, false, true, true, true];
        let preds = [
            [12.0, 17.0, 99.0, 5.5, 100.0, 49.0],
            [11.0, 19.0, -3.0, 5.0, 150.0, 50.5],
        ];
        let plain_l1 = |pred: &[f32; 6]| {
            [0, 1, 3, 5]
                .iter()
                .map(|&p| f64::from((pred[p] - gt[p]).abs()))
                .sum::<f64>()
                / 4.0
        };
        let plain_sm = 0.9 * plain_l1(&preds[0]) + plain_l1(&preds[1]);

        let targets = Targets {
            labels: Some(labels(&[ids[..3].to_vec(), ids[3..].to_vec()], &device)),
            stereo: Some(StereoTarget {
                disparity: floats(gt.to_vec(), [1, 1, 2, 3], &device),
                valid: Tensor::from_data(TensorData::new(valid.to_vec(), [1, 1, 2, 3]), &device),
            }),
        };
        let logits = floats(LOGITS.concat(), [1, 3, 2, 3], &device);
        let preds: Vec<_> = preds
            .iter()
            .map(|d| floats(d.to_vec(), [1, 1, 2, 3], &device))
            .collect();
        let parts = scg_loss(Some(logits), &preds, targets, 3, &cfg, &device);
        close(parts.segmentation.into_scalar::<f32>(), plain_ce, "L_ss");
        close(parts.stereo.into_scalar::<f32>(), plain_sm, "L_sm");
        close(
            parts.total.into_scalar::<f32>(),
            plain_ce + plain_sm,
            "L_scg",
        );
    }

    #[test]
    fn ignored_pixels_do_not_count() {
        let device = Device::flex();
        device.seed(41);
        let ignore = i64::from(IGNORE);
        let ids = vec![
            vec![0, 1, ignore, 3, 2],
            vec![7, 3, 3, 0, 1],
            vec![2, 2, ignore, 1, 0],
        ];
        let loss = |logits: Tensor<4>, ids: &[Vec<i64>]| {
            let w = scg_weight_map(labels(ids, &device), 4, &LossConfig::default());
            segmentation_loss(logits, labels(ids, &device), w).into_scalar::<f32>()
        };
        let logits: Tensor<4> =
            Tensor::random([1, 4, 3, 5], Distribution::Normal(0.0, 2.0), &device);
        // Label 7 is beyond the 4 classes and is ignored as 255 is.
        let ignored = labels(&ids, &device)
            .greater_equal_elem(4)
            .unsqueeze_dim::<4>(1)
            .expand([1, 4, 3, 5]);
        let noise: Tensor<4> =
            Tensor::random([1, 4, 3, 5], Distribution::Normal(0.0, 10.0), &device);
        let disturbed = logits.clone() + noise.mask_fill(ignored.bool_not(), 0.0);
        assert_eq!(loss(logits.clone(), &ids), loss(disturbed, &ids));
        assert_eq!(loss(logits, &vec![vec![ignore; 5]; 3]), 0.0);
    }

    #[test]
    fn gamma_weights_three_predictions() {
        let device = Device::flex();
        let gt = floats(vec![10.0; 4], [1, 1, 2, 2], &device);
        let valid = gt.clone().greater_elem(0.0);
        let preds: Vec<_> = [1.0, 2.0, 4.0].iter().map(|e| gt.clone() + *e).collect();
        let cfg = LossConfig::default();
        let loss = |weight: Vec<f32>| {
            stereo_loss(
                &preds,
                gt.clone(),
                valid.clone(),
                floats(weight, [1, 2, 2], &device),
                &cfg,
            )
            .into_scalar::<f32>()
        };
        // 0.9²·1 + 0.9·2 + 4 = 6.61; a pixel weighing 0.5 scales the mean by 3.5/4.
        close(loss(vec![1.0; 4]), 6.61, "uniform weight");
        close(
            loss(vec![1.0, 1.0, 1.0, 0.5]),
            6.61 * 0.875,
            "one half-weight pixel",
        );
    }

    #[test]
    fn invalid_and_out_of_range_ground_truth_is_excluded() {
        let device = Device::flex().autodiff();
        let gt = floats(
            vec![5.0, f32::NAN, 192.0, 250.0, 191.5, 7.0],
            [1, 1, 2, 3],
            &device,
        );
        let valid = Tensor::from_data(
            TensorData::new(vec![true, false, true, true, true, false], [1, 1, 2, 3]),
            &device,
        );
        let pred = floats(vec![0.0; 6], [1, 1, 2, 3], &device).require_grad();
        let weight = floats(vec![1.0; 6], [1, 2, 3], &device);
        let loss = stereo_loss(
            std::slice::from_ref(&pred),
            gt,
            valid,
            weight,
            &LossConfig::default(),
        );
        // Only 5 and 191.5 count: (5 + 191.5) / 2; each pulls its prediction up with 1/2.
        close(loss.clone().into_scalar::<f32>(), 98.25, "L_sm");
        let grad = values(pred.grad(&loss.backward()).unwrap());
        assert_eq!(grad, [-0.5, 0.0, 0.0, 0.0, -0.5, 0.0]);
    }

    #[test]
    fn missing_ground_truth_gives_zero_terms() {
        let device = Device::flex();
        let cfg = LossConfig::default();
        let zero = |t: Tensor<1>| assert_eq!(t.into_scalar::<f32>(), 0.0);
        let gt = floats(vec![3.0; 4], [1, 1, 2, 2], &device);
        let stereo = StereoTarget {
            disparity: gt.clone(),
            valid: gt.clone().greater_elem(0.0),
        };
        let preds = vec![gt.clone() + 2.0];
        let logits = || {
            Some(floats(
                vec![0.0, 1.0, 2.0, 3.0, 1.0, 0.0, 2.0, 1.0],
                [1, 2, 2, 2],
                &device,
            ))
        };
        let some_labels = || Some(labels(&[vec![0, 1], vec![1, 1]], &device));

        let none = scg_loss(logits(), &preds, Targets::default(), 2, &cfg, &device);
        zero(none.total);
        let no_logits = Targets {
            labels: some_labels(),
            stereo: None,
        };
        zero(scg_loss(None, &preds, no_logits, 2, &cfg, &device).total);
        let no_preds = Targets {
            labels: None,
            stereo: Some(stereo.clone()),
        };
        zero(scg_loss(logits(), &[], no_preds, 2, &cfg, &device).total);
        // Unlabelled stereo: the all-ignore weight (1 − α) + α·e^−1 on an L1 of 2.
        let unlabelled = Targets {
            labels: None,
            stereo: Some(stereo),
        };
        let parts = scg_loss(None, &preds, unlabelled, 2, &cfg, &device);
        zero(parts.segmentation);
        close(
            parts.stereo.into_scalar::<f32>(),
            2.0 * (0.9 + 0.1 * (-1f64).exp()),
            "L_sm",
        );
    }

    #[test]
    fn config_defaults_round_trip_and_bad_values_are_named() {
        let cfg = LossConfig::default();
        assert_eq!(
            (cfg.alpha, cfg.pool_kernel, cfg.gamma, cfg.max_disparity),
            (0.1, 5, 0.9, 192.0)
        );
        cfg.validate().unwrap();
        let json = serde_json::to_string(&cfg).unwrap();
        assert_eq!(serde_json::from_str::<LossConfig>(&json).unwrap(), cfg);
        let partial: LossConfig = serde_json::from_str(r#"{"pool_kernel": 7}"#).unwrap();
        assert_eq!(
            partial,
            LossConfig {
                pool_kernel: 7,
                ..cfg.clone()
            }
        );
        let even = LossConfig {
            pool_kernel: 4,
            ..cfg.clone()
        };
        assert!(
            even.validate()
                .unwrap_err()
                .to_string()
                .contains("pool_kernel")
        );
        assert!(
            LossConfig { alpha: 1.5, ..cfg }
                .validate()
                .unwrap_err()
                .to_string()
                .contains("alpha")
        );
    }
}
