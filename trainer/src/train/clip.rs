//! Global gradient-norm clipping (decision 11). Burn's `GradientClippingConfig::Norm` clips
//! each tensor by its own norm; RAFT-Stereo clips the norm of all gradients together.

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::Tensor;

/// Visits every float parameter's gradient: sums squared norms, or scales by `scale`.
struct Grads<'a> {
    grads: &'a mut GradientsParams,
    scale: Option<f64>,
    squared: f64,
}

impl ModuleVisitor for Grads<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let Some(g) = self.grads.remove::<D>(param.id) else {
            return;
        };
        let g = match self.scale {
            Some(k) => g.mul_scalar(k),
            None => {
                self.squared += g.clone().square().sum().into_scalar::<f64>();
                g
            }
        };
        self.grads.register(param.id, g);
    }
}

/// Divides all gradients by `loss_scale` (the factor the loss was multiplied by before
/// backward, 1 outside f16 training: `train::precision`) and scales them so that their joint
/// L2 norm is at most `max_norm`; returns the norm before clipping (logged: a diverging run
/// shows here first; not finite where a gradient overflowed).
pub fn clip_global_norm<M: Module>(
    model: &M,
    grads: &mut GradientsParams,
    max_norm: f64,
    loss_scale: f64,
) -> f64 {
    let mut v = Grads {
        grads,
        scale: None,
        squared: 0.0,
    };
    model.visit(&mut v);
    let norm = v.squared.sqrt() / loss_scale;
    let clip = match norm > max_norm {
        true => max_norm / (norm + 1e-6),
        false => 1.0,
    };
    if clip != 1.0 || loss_scale != 1.0 {
        v.scale = Some(clip / loss_scale);
        model.visit(&mut v);
    }
    norm
}
