//! RAFT's convex upsampling (architecture §3.5): every full-resolution pixel is a learned
//! convex combination of the 3×3 low-resolution neighbourhood around its parent pixel.

use crate::model::blocks::like;
use burn::tensor::Tensor;
use burn::tensor::activation::softmax;
use burn::tensor::module::unfold4d;
use burn::tensor::ops::UnfoldOptions;

/// Upsamples `flow` [B, 1, h, w] by `f` with the mask head's logits `mask` [B, 9·f·f, h, w]
/// into [B, 1, f·h, f·w]. Mask channel `k·f² + i·f + j` is the logit of neighbour k (row-major
/// over the 3×3 window) for sub-pixel (i, j); the 9 logits of a sub-pixel are softmaxed. The
/// neighbourhood of f·flow is zero-padded, which pulls border pixels toward 0 (kept for parity
/// with RAFT-Stereo).
pub fn convex_upsample(flow: Tensor<4>, mask: Tensor<4>, f: usize) -> Tensor<4> {
    let [b, _, h, w] = flow.dims();
    let mask = like(mask, &flow);
    let weights = softmax(mask.reshape([b, 9, f * f, h * w]), 1);
    // unfold4d is channel-major (c·9 + ky·3 + kx); with one channel that is the window index.
    let neighbours = unfold4d(
        flow.mul_scalar(f as f64),
        [3, 3],
        UnfoldOptions::new([1, 1], [1, 1], [1, 1]),
    );
    let up = (weights * neighbours.reshape([b, 9, 1, h * w])).sum_dim(1);
    up.reshape([b, f, f, h, w])
        .permute([0, 3, 1, 4, 2])
        .reshape([b, 1, f * h, f * w])
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, Distribution};

    #[test]
    fn matches_a_scalar_loop() {
        let device = Device::flex();
        device.seed(3);
        let (b, h, w, f) = (2, 3, 4, 2);
        let flow = Tensor::<4>::random([b, 1, h, w], Distribution::Normal(0.0, 2.0), &device);
        let mask = Tensor::<4>::random(
            [b, 9 * f * f, h, w],
            Distribution::Normal(0.0, 1.0),
            &device,
        );
        let got = convex_upsample(flow.clone(), mask.clone(), f);
        assert_eq!(got.dims(), [b, 1, f * h, f * w]);
        let got = got.into_data().try_to_vec_as::<f32>().unwrap();
        let fl = flow.into_data().try_to_vec_as::<f32>().unwrap();
        let m = mask.into_data().try_to_vec_as::<f32>().unwrap();
        for bi in 0..b {
            for y in 0..h {
                for x in 0..w {
                    for i in 0..f {
                        for j in 0..f {
                            let logit = |k: usize| {
                                m[((bi * 9 * f * f + k * f * f + i * f + j) * h + y) * w + x]
                            };
                            let norm: f32 = (0..9).map(|k| logit(k).exp()).sum();
                            let mut want = 0.0;
                            for k in 0..9 {
                                let (yy, xx) =
                                    (y as i64 + k as i64 / 3 - 1, x as i64 + k as i64 % 3 - 1);
                                if (0..h as i64).contains(&yy) && (0..w as i64).contains(&xx) {
                                    let v = fl[(bi * h + yy as usize) * w + xx as usize];
                                    want += logit(k).exp() / norm * f as f32 * v;
                                }
                            }
                            let g = got[(bi * f * h + y * f + i) * f * w + x * f + j];
                            assert!(
                                (g - want).abs() < 1e-5,
                                "b {bi} y {y} x {x} sub ({i},{j}): {g} vs {want}"
                            );
                        }
                    }
                }
            }
        }
    }
}
