//! RAFT-Stereo's row-wise all-pairs correlation pyramid and its lookup (architecture §2,
//! decision 8). Both implementations sample the same pyramid level k at X/2^k + δ with a
//! per-tap zero rule; they differ only in whether the volume is stored.

use crate::config::{CorrConfig, CorrImpl};
use crate::model::blocks::like;
use burn::tensor::module::avg_pool2d;
use burn::tensor::ops::AvgPoolOptions;
use burn::tensor::{Int, Tensor};

/// MACs of the all-pairs volume of B pairs of [D, h, w] feature maps (one dot product per
/// pixel pair of a row).
pub fn volume_macs(b: usize, h: usize, w: usize, d: usize) -> u64 {
    (b * h * w * w * d) as u64
}

/// The correlation of a stereo pair, ready to be looked up at every GRU iteration.
#[derive(Debug, Clone)]
pub struct CorrBlock {
    store: Store,
    radius: usize,
    levels: usize,
    /// Batch, rows and columns of the 1/f feature grid.
    grid: [usize; 3],
}

#[derive(Debug, Clone)]
enum Store {
    /// `reg`: pyramid level k as [B·h·w, w_k] (row (b, y, x1) of the volume).
    Volume(Vec<Tensor<2>>),
    /// `alt`: left features [B·h, w, D] (boxed: a tensor handle is large) and right features
    /// pooled k times, [B·h, w_k, D].
    Features {
        left: Box<Tensor<3>>,
        right: Vec<Tensor<3>>,
    },
}

impl CorrBlock {
    /// Builds the pyramid from the matching features fmap1 (left) and fmap2 (right),
    /// [B, D, h, w] each. Levels whose width would drop to 0 (tiny inputs) are left out and
    /// read as zeros, as every tap would fall outside them.
    pub fn new(fmap1: Tensor<4>, fmap2: Tensor<4>, cfg: &CorrConfig) -> Self {
        let [b, d, h, w] = fmap1.dims();
        let scale = 1.0 / (d as f64).sqrt();
        // [B·h, w_k, D]: one row of the image per batch entry.
        let rows = |f: Tensor<4>| {
            let wk = f.dims()[3];
            f.permute([0, 2, 3, 1]).reshape([b * h, wk, d])
        };
        let store = match cfg.implementation {
            CorrImpl::Reg => {
                crate::model::blocks::add_macs(volume_macs(b, h, w, d));
                let volume = rows(fmap1)
                    .matmul(rows(fmap2).swap_dims(1, 2))
                    .mul_scalar(scale);
                let mut level = volume.reshape([b * h * w, 1, 1, w]);
                let mut pyramid = vec![level.clone().reshape([b * h * w, w])];
                while pyramid.len() < cfg.levels && level.dims()[3] >= 2 {
                    level = halve_width(level);
                    let wk = level.dims()[3];
                    pyramid.push(level.clone().reshape([b * h * w, wk]));
                }
                Store::Volume(pyramid)
            }
            CorrImpl::Alt => {
                // Correlation is linear in fmap2, so pooling fmap2 equals pooling the volume.
                let mut level = fmap2;
                let mut right = vec![rows(level.clone())];
                while right.len() < cfg.levels && level.dims()[3] >= 2 {
                    level = halve_width(level);
                    right.push(rows(level.clone()));
                }
                Store::Features {
                    left: Box::new(rows(fmap1).mul_scalar(scale)),
                    right,
                }
            }
        };
        Self {
            store,
            radius: cfg.radius,
            levels: cfg.levels,
            grid: [b, h, w],
        }
    }

    /// Correlation features at the right-image x-coordinates `x` [B, 1, h, w] (1/f pixel
    /// units, detached by the caller): [B, levels·(2r+1), h, w], level-major, δ = −r..+r.
    pub fn lookup(&self, x: Tensor<4>) -> Tensor<4> {
        let [b, h, w] = self.grid;
        let n = b * h * w;
        let taps_per_level = 2 * self.radius + 1;
        let x = x.reshape([n, 1]);
        let built = self.store.levels();
        let mut out: Vec<Tensor<2>> = (0..built)
            .map(|k| {
                let taps = Taps::new(
                    x.clone().div_scalar((1u64 << k) as f64),
                    self.radius,
                    self.store.width(k),
                );
                taps.blend(like(self.store.read(k, &taps), &taps.frac))
            })
            .collect();
        if built < self.levels {
            out.push(Tensor::zeros(
                [n, (self.levels - built) * taps_per_level],
                &x.device(),
            ));
        }
        Tensor::cat(out, 1)
            .reshape([b, h, w, self.levels * taps_per_level])
            .permute([0, 3, 1, 2])
    }
}

impl Store {
    fn levels(&self) -> usize {
        match self {
            Store::Volume(pyramid) => pyramid.len(),
            Store::Features { right, .. } => right.len(),
        }
    }

    fn width(&self, k: usize) -> usize {
        match self {
            Store::Volume(pyramid) => pyramid[k].dims()[1],
            Store::Features { right, .. } => right[k].dims()[1],
        }
    }

    /// The correlation values at level k's integer taps, [N, 2r+2].
    fn read(&self, k: usize, taps: &Taps) -> Tensor<2> {
        match self {
            Store::Volume(pyramid) => pyramid[k].clone().gather(1, taps.index.clone()),
            Store::Features { left, right } => taps.dot_products(left, &right[k]),
        }
    }
}

/// One pyramid step: the mean of each pair of columns, an odd last column dropped.
fn halve_width(x: Tensor<4>) -> Tensor<4> {
    avg_pool2d(x, AvgPoolOptions::new([1, 2]).with_stride([1, 2]))
}

/// The 2r+2 integer columns around X/2^k that the 2r+1 linear samples of one level read.
struct Taps {
    /// Column of each tap, clamped into the level; [N, 2r+2].
    index: Tensor<2, Int>,
    /// 1 where the tap lies inside [0, w_k − 1], else 0 (its value counts as zero).
    inside: Tensor<2>,
    /// Fractional part of the position, [N, 1]: the weight of the right-hand tap.
    frac: Tensor<2>,
}

impl Taps {
    fn new(xk: Tensor<2>, radius: usize, width: usize) -> Self {
        let device = xk.device();
        let base = xk.clone().floor();
        let frac = xk - base.clone();
        let r = radius as i64;
        let offsets = Tensor::<1, Int>::arange(-r..r + 2, &device)
            .float()
            .unsqueeze_dim::<2>(0);
        let column = base + offsets;
        let last = (width - 1) as f64;
        let inside = column
            .clone()
            .greater_equal_elem(0.0)
            .bool_and(column.clone().lower_equal_elem(last))
            .float();
        // Some backends do not bounds-check gather: a diverged (NaN) coordinate must still
        // index inside the level; the NaN still reaches the output through `frac`.
        let index = column
            .clone()
            .mask_fill(column.is_nan(), 0.0)
            .clamp(0.0, last)
            .int();
        Self {
            index,
            inside,
            frac,
        }
    }

    /// `alt`: the correlation of each pixel's left feature with the right feature at each
    /// tap, one tap at a time so memory stays O(h·w·D). `left` is already scaled by 1/√D.
    fn dot_products(&self, left: &Tensor<3>, right: &Tensor<3>) -> Tensor<2> {
        let [rows, w, d] = left.dims();
        let taps = self.index.dims()[1];
        let columns = (0..taps)
            .map(|t| {
                let index = self
                    .index
                    .clone()
                    .slice_dim(1, t..t + 1)
                    .reshape([rows, w, 1])
                    .expand([rows, w, d]);
                let gathered = right.clone().gather(1, index);
                (gathered * left.clone()).sum_dim(2).reshape([rows * w, 1])
            })
            .collect();
        Tensor::cat(columns, 1)
    }

    /// Linear interpolation of the gathered tap values [N, 2r+2] into the 2r+1 samples.
    fn blend(&self, values: Tensor<2>) -> Tensor<2> {
        let taps = values.dims()[1];
        let values = values * self.inside.clone();
        let left = values.clone().slice_dim(1, 0..taps - 1);
        let right = values.slice_dim(1, 1..taps);
        left * (self.frac.clone().neg() + 1.0) + right * self.frac.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, Distribution, TensorData};

    fn device() -> Device {
        let device = Device::flex();
        device.seed(7);
        device
    }

    fn values(t: Tensor<4>) -> Vec<f32> {
        t.into_data().try_to_vec_as::<f32>().unwrap()
    }

    fn config(implementation: CorrImpl, levels: usize, radius: usize) -> CorrConfig {
        CorrConfig {
            levels,
            radius,
            implementation,
        }
    }

    /// The lookup written as scalar loops straight from architecture §2.
    fn naive(
        f1: &[f32],
        f2: &[f32],
        x: &[f32],
        [b, d, h, w]: [usize; 4],
        levels: usize,
        r: usize,
    ) -> Vec<f32> {
        let at = |f: &[f32], bi, c, y, xi| f[((bi * d + c) * h + y) * w + xi];
        let taps = 2 * r + 1;
        let mut out = vec![0.0; b * levels * taps * h * w];
        for bi in 0..b {
            for y in 0..h {
                for x1 in 0..w {
                    // Level 0 row, then pairwise means.
                    let mut row: Vec<f32> = (0..w)
                        .map(|x2| {
                            (0..d)
                                .map(|c| at(f1, bi, c, y, x1) * at(f2, bi, c, y, x2))
                                .sum::<f32>()
                                / (d as f32).sqrt()
                        })
                        .collect();
                    for k in 0..levels {
                        if k > 0 {
                            row = (0..row.len() / 2)
                                .map(|j| 0.5 * (row[2 * j] + row[2 * j + 1]))
                                .collect();
                        }
                        let column = |i: i64| {
                            if i >= 0 && (i as usize) < row.len() {
                                row[i as usize]
                            } else {
                                0.0
                            }
                        };
                        let pos0 = x[(bi * h + y) * w + x1] / (1 << k) as f32;
                        for (t, delta) in (-(r as i64)..=r as i64).enumerate() {
                            let pos = pos0 + delta as f32;
                            let i0 = pos.floor();
                            let a = pos - i0;
                            let v = (1.0 - a) * column(i0 as i64) + a * column(i0 as i64 + 1);
                            out[((bi * levels * taps + k * taps + t) * h + y) * w + x1] = v;
                        }
                    }
                }
            }
        }
        out
    }

    #[test]
    fn lookup_matches_the_scalar_definition_inside_and_outside_the_image() {
        let device = device();
        let shape = [2, 3, 2, 7];
        let f1 = Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), &device);
        let f2 = Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), &device);
        // Positions left of, inside, exactly on and right of the columns, including −0.5.
        let mut xs: Vec<f32> = (0..2 * 2 * 7).map(|i| -3.25 + 0.85 * i as f32).collect();
        xs[0] = -0.5;
        xs[1] = 2.0;
        let x = Tensor::<4>::from_data(TensorData::new(xs.clone(), [2, 1, 2, 7]), &device);
        let want = naive(&values(f1.clone()), &values(f2.clone()), &xs, shape, 3, 2);
        for implementation in [CorrImpl::Reg, CorrImpl::Alt] {
            let corr = CorrBlock::new(f1.clone(), f2.clone(), &config(implementation, 3, 2));
            let got = values(corr.lookup(x.clone()));
            assert_eq!(got.len(), want.len());
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!(
                    (g - w).abs() < 1e-5,
                    "{implementation:?} element {i}: {g} vs {w}"
                );
            }
        }
    }

    #[test]
    fn half_a_pixel_left_of_the_image_reads_half_of_column_zero() {
        let device = device();
        // D = 4, so the correlation of ones with column j of value v is 4v/2 = 2v.
        let f1 = Tensor::<4>::ones([1, 4, 1, 3], &device);
        let f2 = Tensor::<4>::from_data(
            TensorData::new([1.0f32, 2.0, 3.0].repeat(4), [1, 4, 1, 3]),
            &device,
        );
        let x = Tensor::<4>::from_data(TensorData::new(vec![-0.5f32; 3], [1, 1, 1, 3]), &device);
        for implementation in [CorrImpl::Reg, CorrImpl::Alt] {
            let corr = CorrBlock::new(f1.clone(), f2.clone(), &config(implementation, 1, 1));
            // Samples at −1.5, −0.5, 0.5: 0, half of column 0 (2·1/2), mean of columns 0 and 1.
            let got = values(corr.lookup(x.clone()).slice_dim(3, 0..1));
            assert_eq!(got, vec![0.0, 1.0, 3.0], "{implementation:?}");
        }
    }

    #[test]
    fn reg_and_alt_agree() {
        let device = device();
        let shape = [2, 16, 4, 20];
        let f1 = Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), &device);
        let f2 = Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), &device);
        let x = Tensor::<4>::random([2, 1, 4, 20], Distribution::Uniform(-4.0, 24.0), &device);
        let lookup = |implementation| {
            CorrBlock::new(f1.clone(), f2.clone(), &config(implementation, 4, 4)).lookup(x.clone())
        };
        let (reg, alt) = (lookup(CorrImpl::Reg), lookup(CorrImpl::Alt));
        assert_eq!(reg.dims(), [2, 36, 4, 20]);
        let diff = (reg.clone() - alt).abs().max().into_scalar::<f32>();
        assert!(diff < 1e-4, "max |reg − alt| = {diff}");
        assert!(
            reg.abs().max().into_scalar::<f32>() > 0.1,
            "the lookup should not be all zeros"
        );
    }

    #[test]
    fn levels_narrower_than_one_column_read_as_zero() {
        let device = device();
        let f = Tensor::<4>::random([1, 2, 1, 2], Distribution::Normal(0.0, 1.0), &device);
        let x = Tensor::<4>::zeros([1, 1, 1, 2], &device);
        for implementation in [CorrImpl::Reg, CorrImpl::Alt] {
            // Widths 2, 1, then nothing: the third level's 3 channels are zero.
            let out = CorrBlock::new(f.clone(), f.clone(), &config(implementation, 3, 1))
                .lookup(x.clone());
            assert_eq!(out.dims(), [1, 9, 1, 2]);
            assert_eq!(values(out.slice_dim(1, 6..9)), vec![0.0; 6]);
        }
    }
}
