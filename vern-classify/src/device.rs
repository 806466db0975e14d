//! Which device runs the network: the CPU, or an NVIDIA GPU through candle's CUDA backend
//! when the crate is built with its `cuda` feature.

use core::fmt;
use core::str::FromStr;

use candle_core::Device;

use crate::error::{ClassifyError, Result};

/// A device by name, as `--device` and the ROS node's `classifier.device` take it: `cpu`,
/// `cuda` (the first GPU) or `cuda:N`.
///
/// # Examples
/// ```
/// use vern_classify::DeviceChoice;
/// assert_eq!("cpu".parse::<DeviceChoice>(), Ok(DeviceChoice::Cpu));
/// assert_eq!("cuda:1".parse::<DeviceChoice>(), Ok(DeviceChoice::Cuda(1)));
/// assert_eq!(DeviceChoice::Cuda(0).to_string(), "cuda:0");
/// assert!("gpu".parse::<DeviceChoice>().is_err());
/// let cpu = DeviceChoice::Cpu.open()?;
/// assert!(cpu.is_cpu());
/// # Ok::<(), vern_classify::ClassifyError>(())
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum DeviceChoice {
    /// The CPU (default).
    #[default]
    Cpu,
    /// The CUDA GPU of this ordinal.
    Cuda(usize),
}

impl DeviceChoice {
    /// Opens the device.
    ///
    /// # Errors
    /// [`ClassifyError::Device`] for a GPU when the crate was built without its `cuda`
    /// feature, or when CUDA cannot open that GPU.
    pub fn open(self) -> Result<Device> {
        match self {
            DeviceChoice::Cpu => Ok(Device::Cpu),
            DeviceChoice::Cuda(n) => open_cuda(n),
        }
    }

    /// `true` when this build can run the network on a GPU (the `cuda` feature).
    pub const fn cuda_built() -> bool {
        cfg!(feature = "cuda")
    }
}

#[cfg(feature = "cuda")]
fn open_cuda(n: usize) -> Result<Device> {
    Device::new_cuda(n).map_err(|e| ClassifyError::Device(format!("cuda:{n}: {e}")))
}

#[cfg(not(feature = "cuda"))]
fn open_cuda(n: usize) -> Result<Device> {
    Err(ClassifyError::Device(format!(
        "cuda:{n}: this build has no CUDA; build with the `cuda` feature (of vern-classify, \
         vern-nav, vern-eval or vern-ros2)"
    )))
}

impl fmt::Display for DeviceChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DeviceChoice::Cpu => f.write_str("cpu"),
            DeviceChoice::Cuda(n) => write!(f, "cuda:{n}"),
        }
    }
}

/// Why a device name does not parse.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0:?} is no device: cpu, cuda or cuda:N")]
pub struct ParseDeviceError(String);

impl FromStr for DeviceChoice {
    type Err = ParseDeviceError;

    fn from_str(s: &str) -> core::result::Result<Self, Self::Err> {
        match s.trim() {
            "cpu" => Ok(DeviceChoice::Cpu),
            "cuda" => Ok(DeviceChoice::Cuda(0)),
            t => t
                .strip_prefix("cuda:")
                .and_then(|n| n.parse().ok())
                .map(DeviceChoice::Cuda)
                .ok_or_else(|| ParseDeviceError(s.to_owned())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bad_ones_are_named() {
        for d in [
            DeviceChoice::Cpu,
            DeviceChoice::Cuda(0),
            DeviceChoice::Cuda(3),
        ] {
            assert_eq!(d.to_string().parse::<DeviceChoice>(), Ok(d));
        }
        assert_eq!("cuda".parse::<DeviceChoice>(), Ok(DeviceChoice::Cuda(0)));
        for bad in ["", "CPU", "cuda:", "cuda:-1", "cuda:x", "metal"] {
            let e = bad.parse::<DeviceChoice>().unwrap_err();
            assert!(e.to_string().contains(&format!("{bad:?}")), "{e}");
        }
    }

    #[cfg(not(feature = "cuda"))]
    #[test]
    fn a_gpu_without_the_cuda_feature_is_a_typed_error_that_says_so() {
        let e = DeviceChoice::Cuda(0).open().unwrap_err();
        assert!(matches!(e, ClassifyError::Device(_)));
        assert!(e.to_string().contains("`cuda` feature"), "{e}");
    }
}
