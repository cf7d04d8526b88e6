//! `--device`: which Burn backend, and which of its devices, builds and trains the network.
//!
//! Burn 0.22 picks the backend at run time from the device, so one binary holds every backend
//! it was built with. burn-flex (pure Rust, CPU) is always built and is the default; each other
//! backend is a cargo feature of this crate, off by default (trainer/Cargo.toml):
//!
//! | `--device` | backend | feature |
//! |---|---|---|
//! | `flex` | burn-flex, CPU, rayon threads | (always) |
//! | `ndarray` | burn-ndarray, CPU (deprecated in Burn 0.22; no bilinear backward, so inference only) | `ndarray` |
//! | `cubecl-cpu` | CubeCL's CPU runtime (MLIR JIT) | `cubecl-cpu` |
//! | `tch-cpu`, `tch-cuda:N` | LibTorch through tch (scripts/libtorch.sh) | `tch` |
//! | `cuda:N` | CubeCL CUDA | `cuda` |
//! | `rocm:N` | CubeCL ROCm/HIP | `rocm` |
//! | `wgpu` | CubeCL wgpu, the API wgpu prefers | `wgpu` |
//! | `vulkan` | CubeCL wgpu pinned to Vulkan (SPIR-V) | `vulkan` |
//!
//! A device whose feature is not compiled in is refused with the feature to build, never
//! replaced by another device.

use burn::tensor::Device;
use std::fmt;
use std::str::FromStr;

/// A `--device` value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeviceSpec {
    #[default]
    Flex,
    Ndarray,
    CubeclCpu,
    TchCpu,
    TchCuda(usize),
    Cuda(usize),
    Rocm(usize),
    Wgpu,
    Vulkan,
}

/// Every form `--device` takes, for messages.
pub const FORMS: &str =
    "flex, ndarray, cubecl-cpu, tch-cpu, tch-cuda:N, cuda:N, rocm:N, wgpu, vulkan";

/// A device this build cannot make.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "device `{spec}` needs the trainer built with the `{feature}` feature (cargo build --release -p s3m-trainer --features {feature})"
)]
pub struct NotCompiled {
    pub spec: DeviceSpec,
    pub feature: &'static str,
}

impl DeviceSpec {
    /// The cargo feature that compiles this device's backend in (`None`: always built).
    pub fn feature(self) -> Option<&'static str> {
        match self {
            Self::Flex => None,
            Self::Ndarray => Some("ndarray"),
            Self::CubeclCpu => Some("cubecl-cpu"),
            Self::TchCpu | Self::TchCuda(_) => Some("tch"),
            Self::Cuda(_) => Some("cuda"),
            Self::Rocm(_) => Some("rocm"),
            Self::Wgpu => Some("wgpu"),
            Self::Vulkan => Some("vulkan"),
        }
    }

    /// Whether this build has the device's backend.
    pub fn compiled(self) -> bool {
        match self {
            Self::Flex => true,
            Self::Ndarray => cfg!(feature = "ndarray"),
            Self::CubeclCpu => cfg!(feature = "cubecl-cpu"),
            Self::TchCpu | Self::TchCuda(_) => cfg!(feature = "tch"),
            Self::Cuda(_) => cfg!(feature = "cuda"),
            Self::Rocm(_) => cfg!(feature = "rocm"),
            Self::Wgpu => cfg!(feature = "wgpu"),
            Self::Vulkan => cfg!(feature = "vulkan"),
        }
    }

    /// One device of every backend this build has (for a side-by-side benchmark): the first
    /// GPU of a GPU backend; LibTorch's CPU device (a LibTorch build runs on machines without a
    /// GPU too, where `tch-cuda:0` would fail: name it to bench it).
    pub fn compiled_in() -> Vec<DeviceSpec> {
        [
            Self::Flex,
            Self::CubeclCpu,
            Self::TchCpu,
            Self::Cuda(0),
            Self::Rocm(0),
            Self::Wgpu,
            Self::Vulkan,
            Self::Ndarray,
        ]
        .into_iter()
        .filter(|d| d.compiled())
        .collect()
    }

    /// Whether the backend trains: burn-ndarray 0.22.1 has no backward pass for bilinear
    /// interpolation (measured: training panics there).
    pub fn trains(self) -> bool {
        self != Self::Ndarray
    }

    /// The Burn device (no autodiff; training adds it).
    pub fn device(self) -> Result<Device, NotCompiled> {
        let missing = || NotCompiled {
            spec: self,
            feature: self.feature().unwrap_or("flex"),
        };
        #[allow(unreachable_patterns, unused_variables)]
        let device = match self {
            Self::Flex => Device::flex(),
            #[cfg(feature = "ndarray")]
            #[allow(deprecated)]
            Self::Ndarray => Device::ndarray(),
            #[cfg(feature = "cubecl-cpu")]
            Self::CubeclCpu => Device::cpu(),
            #[cfg(feature = "tch")]
            #[allow(deprecated)]
            Self::TchCpu => Device::libtorch(),
            #[cfg(feature = "tch")]
            #[allow(deprecated)]
            Self::TchCuda(i) => Device::libtorch_cuda(i),
            #[cfg(feature = "cuda")]
            Self::Cuda(i) => Device::cuda(i),
            #[cfg(feature = "rocm")]
            Self::Rocm(i) => Device::rocm(i),
            #[cfg(feature = "wgpu")]
            Self::Wgpu => Device::wgpu(burn::tensor::DeviceKind::DefaultDevice),
            #[cfg(feature = "vulkan")]
            Self::Vulkan => Device::vulkan(burn::tensor::DeviceKind::DefaultDevice),
            _ => return Err(missing()),
        };
        Ok(device)
    }
}

impl fmt::Display for DeviceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Flex => f.write_str("flex"),
            Self::Ndarray => f.write_str("ndarray"),
            Self::CubeclCpu => f.write_str("cubecl-cpu"),
            Self::TchCpu => f.write_str("tch-cpu"),
            Self::TchCuda(i) => write!(f, "tch-cuda:{i}"),
            Self::Cuda(i) => write!(f, "cuda:{i}"),
            Self::Rocm(i) => write!(f, "rocm:{i}"),
            Self::Wgpu => f.write_str("wgpu"),
            Self::Vulkan => f.write_str("vulkan"),
        }
    }
}

impl FromStr for DeviceSpec {
    type Err = String;

    /// `cuda` alone means `cuda:0` (likewise `tch-cuda`, `rocm`).
    fn from_str(s: &str) -> Result<Self, String> {
        let (name, index) = match s.split_once(':') {
            Some((n, i)) => {
                let i = i
                    .parse::<usize>()
                    .map_err(|_| format!("device `{s}`: `{i}` is not a device index"))?;
                (n, Some(i))
            }
            None => (s, None),
        };
        let i = index.unwrap_or(0);
        let spec = match name {
            "flex" => Self::Flex,
            "ndarray" => Self::Ndarray,
            "cubecl-cpu" => Self::CubeclCpu,
            "tch-cpu" => Self::TchCpu,
            "tch-cuda" => Self::TchCuda(i),
            "cuda" => Self::Cuda(i),
            "rocm" => Self::Rocm(i),
            "wgpu" => Self::Wgpu,
            "vulkan" => Self::Vulkan,
            _ => return Err(format!("unknown device `{s}` (one of {FORMS})")),
        };
        if index.is_some() && !matches!(spec, Self::TchCuda(_) | Self::Cuda(_) | Self::Rocm(_)) {
            return Err(format!("device `{s}`: `{name}` takes no index"));
        }
        Ok(spec)
    }
}

/// `--devices a,b,…`: several devices of one backend for data-parallel training.
pub fn parse_list(s: &str) -> Result<Vec<DeviceSpec>, String> {
    let list = s
        .split(',')
        .map(|d| d.trim().parse())
        .collect::<Result<Vec<DeviceSpec>, String>>()?;
    if list.is_empty() {
        return Err("--devices: no device".into());
    }
    Ok(list)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_form_parses_and_prints_back() {
        for s in [
            "flex",
            "ndarray",
            "cubecl-cpu",
            "tch-cpu",
            "tch-cuda:1",
            "cuda:0",
            "cuda:3",
            "rocm:2",
            "wgpu",
            "vulkan",
        ] {
            let d: DeviceSpec = s.parse().unwrap();
            assert_eq!(d.to_string(), s);
        }
        assert_eq!("cuda".parse::<DeviceSpec>(), Ok(DeviceSpec::Cuda(0)));
        assert_eq!("tch-cuda".parse::<DeviceSpec>(), Ok(DeviceSpec::TchCuda(0)));
    }

    #[test]
    fn bad_forms_say_what_is_wrong() {
        let e = "gpu".parse::<DeviceSpec>().unwrap_err();
        assert!(
            e.contains("unknown device `gpu`") && e.contains("cuda:N"),
            "{e}"
        );
        let e = "cuda:x".parse::<DeviceSpec>().unwrap_err();
        assert!(e.contains("`x` is not a device index"), "{e}");
        let e = "flex:1".parse::<DeviceSpec>().unwrap_err();
        assert!(e.contains("takes no index"), "{e}");
        assert_eq!(
            parse_list("cuda:0, cuda:1"),
            Ok(vec![DeviceSpec::Cuda(0), DeviceSpec::Cuda(1)])
        );
        assert!(parse_list("cuda:0,gpu").is_err());
    }

    #[test]
    fn a_device_not_built_in_names_its_feature() {
        assert!(DeviceSpec::Flex.device().is_ok());
        assert!(DeviceSpec::compiled_in().contains(&DeviceSpec::Flex));
        for spec in [DeviceSpec::Cuda(0), DeviceSpec::TchCpu, DeviceSpec::Vulkan] {
            if spec.compiled() {
                continue;
            }
            let e = spec.device().unwrap_err();
            let feature = spec.feature().unwrap();
            assert_eq!(e.feature, feature);
            let msg = e.to_string();
            assert!(
                msg.contains(&format!("--features {feature}")) && msg.contains(&spec.to_string()),
                "{msg}"
            );
        }
    }
}
