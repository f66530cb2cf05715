//! Where the work runs: `--device auto|cpu|cuda` of `train`, `teach`, `eval` and `bench-train`.
//!
//! tch commands (train, teach, bench-train) put their var stores and batches on the chosen
//! device; `eval` runs ONNX Runtime and maps the choice to an execution provider. A CUDA device
//! needs libtorch's CUDA libraries, which `scripts/setup.sh` fetches only when asked
//! (`SMOKE_SEG_CUDA=1`); `build.rs` records whether the libtorch it linked has them.

use tch::Device;

/// The `--device` flag.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum DeviceChoice {
    /// The first CUDA GPU when libtorch sees one, else the CPU.
    #[default]
    Auto,
    Cpu,
    Cuda,
}

/// Why `--device cuda` cannot be had.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum DeviceError {
    #[error(
        "--device cuda: this build's libtorch ({0}) holds only its CPU libraries; run \
         `SMOKE_SEG_CUDA=1 scripts/setup.sh` (it adds libtorch's CUDA libraries and NVIDIA's \
         runtime wheels, about 3 GB) and build again, or use --device cpu"
    )]
    CpuOnlyLibtorch(&'static str),
    #[error(
        "--device cuda: libtorch has its CUDA libraries but sees no GPU (no NVIDIA driver, or \
         CUDA_VISIBLE_DEVICES hides it); check `nvidia-smi`, or use --device cpu"
    )]
    NoGpu,
    #[error(
        "--device cuda for eval needs ONNX Runtime's CUDA provider: build with `--features cuda` and \
         give --ort-path a GPU build of libonnxruntime (the onnxruntime-gpu wheel), or use --device cpu"
    )]
    NoCudaProvider,
}

/// The libtorch directory this binary was linked against (build.rs).
pub const LIBTORCH_DIR: &str = match option_env!("SMOKE_SEG_LIBTORCH_DIR") {
    Some(d) => d,
    None => "unknown",
};

/// Whether the linked libtorch has its CUDA libraries (`libtorch_cuda.so`; build.rs).
pub const LIBTORCH_HAS_CUDA: bool = option_env!("SMOKE_SEG_LIBTORCH_CUDA").is_some();

impl DeviceChoice {
    /// The tch device: `cuda` is refused, with the fix, where no GPU can be used.
    pub fn resolve(self) -> Result<Device, DeviceError> {
        let gpu = tch::Cuda::is_available();
        match self {
            DeviceChoice::Cpu => Ok(Device::Cpu),
            DeviceChoice::Auto if gpu => Ok(Device::Cuda(0)),
            DeviceChoice::Auto => Ok(Device::Cpu),
            DeviceChoice::Cuda if gpu => Ok(Device::Cuda(0)),
            DeviceChoice::Cuda if !LIBTORCH_HAS_CUDA => Err(DeviceError::CpuOnlyLibtorch(LIBTORCH_DIR)),
            DeviceChoice::Cuda => Err(DeviceError::NoGpu),
        }
    }

    /// The choice a resolved device stands for (what a run's config.json records).
    pub fn of(device: Device) -> Self {
        if device.is_cuda() {
            DeviceChoice::Cuda
        } else {
            DeviceChoice::Cpu
        }
    }

    /// ONNX Runtime's execution provider for `eval`: CUDA only in a build with the `cuda`
    /// feature (`auto` takes it there when libtorch sees a GPU).
    pub fn execution_provider(self) -> Result<smoke_seg_infer::ExecutionProvider, DeviceError> {
        use smoke_seg_infer::ExecutionProvider;
        let built = cfg!(feature = "cuda");
        match self {
            DeviceChoice::Cpu => Ok(ExecutionProvider::Cpu),
            DeviceChoice::Auto if built && tch::Cuda::is_available() => Ok(ExecutionProvider::Cuda),
            DeviceChoice::Auto => Ok(ExecutionProvider::Cpu),
            DeviceChoice::Cuda if built => Ok(ExecutionProvider::Cuda),
            DeviceChoice::Cuda => Err(DeviceError::NoCudaProvider),
        }
    }
}

/// A device for messages: "cpu" or "cuda:0".
pub fn describe(device: Device) -> String {
    match device {
        Device::Cuda(i) => format!("cuda:{i}"),
        Device::Cpu => "cpu".to_string(),
        other => format!("{other:?}").to_lowercase(),
    }
}

/// Waits for the device's queued work (timings on a GPU); nothing on the CPU.
pub fn synchronize(device: Device) {
    if let Device::Cuda(i) = device {
        tch::Cuda::synchronize(i as i64);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_is_always_there_and_auto_follows_the_gpu() {
        assert_eq!(DeviceChoice::Cpu.resolve(), Ok(Device::Cpu));
        let auto = DeviceChoice::Auto.resolve();
        assert_eq!(auto, Ok(if tch::Cuda::is_available() { Device::Cuda(0) } else { Device::Cpu }));
        assert_eq!(DeviceChoice::of(Device::Cpu), DeviceChoice::Cpu);
        assert_eq!(DeviceChoice::of(Device::Cuda(0)), DeviceChoice::Cuda);
    }

    #[test]
    fn cuda_without_a_gpu_is_refused_with_the_fix() {
        match DeviceChoice::Cuda.resolve() {
            Ok(d) => assert!(tch::Cuda::is_available() && d.is_cuda()),
            Err(e) => {
                assert!(!tch::Cuda::is_available());
                let text = e.to_string();
                if LIBTORCH_HAS_CUDA {
                    assert_eq!(e, DeviceError::NoGpu);
                    assert!(text.contains("nvidia-smi"), "{text}");
                } else {
                    assert!(matches!(e, DeviceError::CpuOnlyLibtorch(_)));
                    assert!(text.contains("SMOKE_SEG_CUDA=1 scripts/setup.sh"), "{text}");
                    assert!(text.contains(LIBTORCH_DIR), "{text}");
                }
            }
        }
    }

    #[test]
    fn eval_takes_the_cuda_provider_only_where_it_was_built() {
        use smoke_seg_infer::ExecutionProvider;
        assert_eq!(DeviceChoice::Cpu.execution_provider(), Ok(ExecutionProvider::Cpu));
        if cfg!(feature = "cuda") {
            assert_eq!(DeviceChoice::Cuda.execution_provider(), Ok(ExecutionProvider::Cuda));
        } else {
            assert_eq!(DeviceChoice::Cuda.execution_provider(), Err(DeviceError::NoCudaProvider));
            assert_eq!(DeviceChoice::Auto.execution_provider(), Ok(ExecutionProvider::Cpu));
        }
    }
}
