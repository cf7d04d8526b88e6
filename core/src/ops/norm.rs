//! Normalisation as the trainer computes it: batch norm with stored statistics (decision 11:
//! fixed statistics, also in training) and instance norm without affine parameters.

use crate::Error;
use crate::arena::{Arena, Map};
use crate::exec::in_parts;
use crate::file::Tensor;

/// The four tensors of one batch-norm layer, `[channels]` each.
pub struct BatchNorm<'t, 'a> {
    pub gamma: &'t Tensor<'a>,
    pub beta: &'t Tensor<'a>,
    pub mean: &'t Tensor<'a>,
    pub var: &'t Tensor<'a>,
    pub epsilon: f32,
}

/// In place: (x − mean) / √(var + ε) · γ + β per channel (Burn's order of operations).
pub fn batch_norm(arena: &mut Arena, x: Map<f32>, bn: &BatchNorm) -> Result<(), Error> {
    if arena.planning() {
        return Ok(());
    }
    let plane = x.plane();
    let exec = arena.executor();
    let data = arena.get_mut(x)?;
    in_parts(exec, (data, &[(); 0]), (plane, 0), &|first, data, _| {
        for (i, values) in data.chunks_exact_mut(plane.max(1)).enumerate() {
            let c = first.wrapping_add(i);
            let mut p = [0.0f32; 4];
            for (v, t) in p.iter_mut().zip([bn.gamma, bn.beta, bn.mean, bn.var]) {
                let mut one = [0.0f32];
                t.read(c, &mut one)?;
                *v = one[0];
            }
            let [gamma, beta, mean, var] = p;
            let std = libm::sqrtf(var + bn.epsilon);
            for v in values {
                *v = (*v - mean) / std * gamma + beta;
            }
        }
        Ok(())
    })
}

/// In place: each channel normalised by its own mean and biased variance over the plane.
pub fn instance_norm(arena: &mut Arena, x: Map<f32>, epsilon: f32) -> Result<(), Error> {
    if arena.planning() {
        return Ok(());
    }
    let plane = x.plane();
    let n = plane as f64;
    let exec = arena.executor();
    let data = arena.get_mut(x)?;
    in_parts(exec, (data, &[(); 0]), (plane, 0), &|_, data, _| {
        for values in data.chunks_exact_mut(plane.max(1)) {
            // Sums in f64: RAFT-Stereo's separate feature encoder at n_downsample 2 normalises
            // full-resolution planes, and summed in f32 they moved the disparity of a 96×320
            // pair after 32 iterations by 2.2e-4 px against PyTorch's (6.7e-5 so).
            let mean = values.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
            let var = values
                .iter()
                .map(|&v| (f64::from(v) - mean) * (f64::from(v) - mean))
                .sum::<f64>()
                / n;
            let std = libm::sqrt(var + f64::from(epsilon)) as f32;
            let mean = mean as f32;
            for v in values {
                *v = (*v - mean) / std;
            }
        }
        Ok(())
    })
}
