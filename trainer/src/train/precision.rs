//! Mixed-precision training (`--precision`): activations and their gradients in bf16 or f16,
//! the master weights, AdamW's state and the weights' gradients in f32.
//!
//! Each pass runs on a copy of the network whose weights are cast to the compute type
//! ([`compute_copy`]). The casts are autodiff operations, so backward carries the gradients
//! through them to the f32 weights, which the optimiser updates as in an f32 run. What stays
//! f32, and why:
//! - the normalisation layers (their weights and arithmetic: a norm's statistics are sums
//!   over a whole map, and the batch norms that learn statistics update the f32 running state
//!   the master shares with the copy);
//! - the disparity field, the correlation lookup's coordinates and interpolation, and convex
//!   upsampling: bf16 keeps 8 significant bits, so a column near 200 px would move in steps of
//!   1 px and the lookup's sub-pixel weights would vanish;
//! - the SCG loss, the training metrics and validation.
//!
//! Where an f32 map meets a compute-type one, the model casts with `model::blocks::like`: every
//! conv casts its input to its weights' type, so the f32 maps enter the compute type there.
//!
//! f16's range (largest 65 504, smallest normal 6.1e-5) loses small gradients, so f16 multiplies
//! the loss by a dynamic scale before backward and divides the gradients by it before clipping
//! ([`LossScale`], PyTorch's `GradScaler` rule). bf16 has f32's exponent range and runs with a
//! scale of 1.
//!
//! Which device computes in which type is the backend's answer to `supports_dtype` (Burn
//! 0.22.1), which [`check`] asks before the first step: burn-flex and LibTorch report both types
//! on every device (burn-flex's convs run bf16 through f32 and f16 through a half-precision
//! gemm, so on a CPU without half arithmetic they save memory, not time); the CubeCL backends report what the GPU at hand computes. README "Training
//! devices" has the measurements.

use crate::model::network::{Mode, Output, S3mNet};
use burn::module::{Module, ModuleMapper, Param};
use burn::tensor::{Device, FloatDType, Tensor};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The type activations and their gradients are computed in while training.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrainPrecision {
    /// Default: everything in f32.
    #[default]
    F32,
    /// bfloat16 activations (f32's range, 8 significant bits); no loss scaling.
    Bf16,
    /// IEEE half activations (11 significant bits, range ±65 504), with dynamic loss scaling.
    F16,
}

impl TrainPrecision {
    pub const NAMES: &'static str = "f32, bf16 or f16";

    /// The compute type of a mixed run; `None` for f32.
    pub fn compute(self) -> Option<FloatDType> {
        match self {
            Self::F32 => None,
            Self::Bf16 => Some(FloatDType::BF16),
            Self::F16 => Some(FloatDType::F16),
        }
    }
}

impl fmt::Display for TrainPrecision {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::F32 => "f32",
            Self::Bf16 => "bf16",
            Self::F16 => "f16",
        })
    }
}

impl FromStr for TrainPrecision {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "f32" => Ok(Self::F32),
            "bf16" => Ok(Self::Bf16),
            "f16" => Ok(Self::F16),
            _ => Err(format!("`{s}`: expected {}", Self::NAMES)),
        }
    }
}

/// An error naming the device if it cannot compute in `precision`.
pub fn check(precision: TrainPrecision, device: &Device) -> Result<(), String> {
    match precision.compute() {
        Some(dtype) if !device.supports_dtype(dtype) => Err(format!(
            "--precision {precision}: the device {device:?} does not compute in {dtype:?}"
        )),
        _ => Ok(()),
    }
}

/// Casts every float weight outside the normalisation layers.
struct ToCompute {
    dtype: FloatDType,
    /// Depth inside `NormLayer`s (their weights stay f32).
    in_norm: usize,
}

/// What `#[derive(Module)]` names the normalisation layer's fields' container.
const NORM_LAYER: &str = "Struct:NormLayer";

impl ModuleMapper for ToCompute {
    fn enter_module(&mut self, _name: &str, container: &str) {
        self.in_norm += usize::from(container == NORM_LAYER);
    }

    fn exit_module(&mut self, _name: &str, container: &str) {
        self.in_norm -= usize::from(container == NORM_LAYER);
    }

    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        match self.in_norm {
            0 => param.map(|w| w.cast(self.dtype)),
            _ => param,
        }
    }
}

/// The network whose pass computes in `precision`: `model` itself for f32, else a copy with
/// its weights cast (tracked, so the gradients reach `model`'s weights).
pub fn compute_copy(model: &S3mNet, precision: TrainPrecision) -> S3mNet {
    match precision.compute() {
        None => model.clone(),
        Some(dtype) => model.clone().map(&mut ToCompute { dtype, in_norm: 0 }),
    }
}

/// A forward pass in `precision` whose outputs are f32 (the loss's type).
pub fn forward(
    model: &S3mNet,
    precision: TrainPrecision,
    left: Tensor<4>,
    right: Tensor<4>,
    mode: Mode,
) -> Output {
    let out = compute_copy(model, precision).forward(left, right, mode);
    Output {
        disparities: out.disparities.into_iter().map(f32).collect(),
        logits: out.logits.map(f32),
    }
}

fn f32<const D: usize>(t: Tensor<D>) -> Tensor<D> {
    t.cast(FloatDType::F32)
}

/// f16's dynamic loss scale: the loss is multiplied by `scale` before backward; a step whose
/// gradients are not all finite is skipped and halves the scale; `GROWTH_INTERVAL` finite
/// steps in a row double it. Stored in the checkpoint so that a resumed run continues with it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LossScale {
    pub scale: f64,
    /// Finite steps since the scale last changed.
    pub finite_steps: usize,
    /// Whether the scale moves (f16); otherwise it stays 1.
    #[serde(default)]
    pub dynamic: bool,
}

impl LossScale {
    /// PyTorch's `GradScaler` defaults.
    const INITIAL: f64 = 65536.0;
    const GROWTH_INTERVAL: usize = 2000;

    /// The start of a run in `precision` (a scale of 1 except for f16).
    pub fn new(precision: TrainPrecision) -> Self {
        let dynamic = precision == TrainPrecision::F16;
        Self {
            scale: if dynamic { Self::INITIAL } else { 1.0 },
            finite_steps: 0,
            dynamic,
        }
    }

    /// The scale, where it is dynamic (what the log and the checkpoint record).
    pub fn recorded(self) -> Option<Self> {
        self.dynamic.then_some(self)
    }

    /// Records a step's outcome; `false`: its gradients were not finite and it must be skipped.
    pub fn update(&mut self, finite: bool) -> bool {
        if !self.dynamic {
            return finite;
        }
        if !finite {
            self.scale = (self.scale / 2.0).max(1.0);
            self.finite_steps = 0;
            return false;
        }
        self.finite_steps += 1;
        if self.finite_steps == Self::GROWTH_INTERVAL {
            self.scale *= 2.0;
            self.finite_steps = 0;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f16_halves_on_overflow_and_doubles_after_the_interval() {
        let p = TrainPrecision::F16;
        let mut s = LossScale::new(p);
        assert_eq!(s.scale, 65536.0);
        assert!(!s.update(false));
        assert_eq!(s.scale, 32768.0);
        for _ in 0..LossScale::GROWTH_INTERVAL - 1 {
            assert!(s.update(true));
        }
        assert_eq!(s.scale, 32768.0);
        assert!(s.update(true));
        assert_eq!((s.scale, s.finite_steps), (65536.0, 0));
        let mut b = LossScale::new(TrainPrecision::Bf16);
        assert!(!b.update(false), "non-finite is skipped");
        assert_eq!(b.scale, 1.0, "bf16 is never scaled");
    }

    #[test]
    fn names_round_trip() {
        for p in [
            TrainPrecision::F32,
            TrainPrecision::Bf16,
            TrainPrecision::F16,
        ] {
            assert_eq!(p.to_string().parse::<TrainPrecision>(), Ok(p));
        }
        assert!("fp16".parse::<TrainPrecision>().is_err());
    }
}
