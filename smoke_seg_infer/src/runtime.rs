//! ONNX Runtime is loaded at run time (ort's `load-dynamic`), from, in order:
//! 1. a configured path (a node parameter or CLI flag);
//! 2. the `ORT_DYLIB_PATH` environment variable;
//! 3. the library `scripts/setup.sh` installs in the checkout's `.cache/onnxruntime/`
//!    (its path is compiled in as `SMOKE_SEG_DEFAULT_ORT_DYLIB`).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The ONNX Runtime release ort 2.0.0-rc.15 is built for.
pub const ORT_VERSION: &str = "1.31.1";

#[derive(Debug, Clone, thiserror::Error)]
pub enum RuntimeError {
    #[error(
        "ONNX Runtime {ORT_VERSION} was not found (tried: {tried}). Run `make setup` (scripts/setup.sh fetches \
         libonnxruntime.so.{ORT_VERSION} from the PyPI onnxruntime=={ORT_VERSION} wheel), or point ORT_DYLIB_PATH \
         or the node's onnxruntime_path parameter (the trainer's --ort-path) at libonnxruntime.so.{ORT_VERSION}"
    )]
    NotFound { tried: String },
    #[error("cannot load ONNX Runtime from {path}: {message}. It must be ONNX Runtime {ORT_VERSION} or newer")]
    Load { path: PathBuf, message: String },
    #[error("ONNX Runtime was already loaded from {loaded}; cannot switch to {requested} in the same process")]
    AlreadyLoaded { loaded: PathBuf, requested: PathBuf },
}

/// Where inference runs. CUDA and TensorRT need this crate's cargo features of the same name
/// (and an ONNX Runtime build with those providers, as on Jetson-class targets).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ExecutionProvider {
    #[default]
    Cpu,
    Cuda,
    TensorRt,
}

/// Whether ONNX Runtime's int8 CPU kernels can saturate on full-range int8 weights here: on
/// x86 without VNNI (AVX2 alone) a uint8 activation times an int8 weight is summed in pairs
/// into 16 bits (255 * 127 * 2 > 32767). VNNI (AVX-512 or AVX) sums in 32 bits; other CPUs
/// take other kernels.
pub fn cpu_int8_saturates() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        !(std::arch::is_x86_feature_detected!("avx512vnni") || std::arch::is_x86_feature_detected!("avxvnni"))
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Execution settings for a session.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SessionConfig {
    /// Intra-op threads (0: ONNX Runtime's default, one per core).
    pub threads: usize,
    pub provider: ExecutionProvider,
    /// Let idle intra-op threads spin (ONNX Runtime's default). Spinning shaves a little off an
    /// inference running alone but burns the cores that the pipeline's other stages need; the
    /// node turns it off.
    pub spinning: bool,
}

impl Default for SessionConfig {
    fn default() -> Self {
        SessionConfig { threads: 2, provider: ExecutionProvider::Cpu, spinning: true }
    }
}

/// The loaded ONNX Runtime: where it came from, and the process's one environment.
pub struct Runtime {
    pub path: PathBuf,
    pub env: ort::environment::Environment,
}

static RUNTIME: OnceLock<Result<Runtime, RuntimeError>> = OnceLock::new();

/// Where to look, in order, with where each candidate came from.
pub fn candidates(configured: Option<&Path>) -> Vec<(&'static str, PathBuf)> {
    let mut v = Vec::new();
    if let Some(p) = configured {
        v.push(("configured path", p.to_path_buf()));
    }
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH").filter(|p| !p.is_empty()) {
        v.push(("ORT_DYLIB_PATH", PathBuf::from(p)));
    }
    if let Some(p) = option_env!("SMOKE_SEG_DEFAULT_ORT_DYLIB") {
        v.push(("scripts/setup.sh default", PathBuf::from(p)));
    }
    v
}

/// Loads ONNX Runtime once per process. Later calls return the first result; asking for a
/// different configured path after a load is an error.
pub fn init_runtime(configured: Option<&Path>) -> Result<&'static Runtime, RuntimeError> {
    let result = RUNTIME.get_or_init(|| {
        let cands = candidates(configured);
        let Some((_, path)) = cands.iter().find(|(_, p)| p.is_file()) else {
            let tried =
                cands.iter().map(|(from, p)| format!("{} ({from})", p.display())).collect::<Vec<_>>().join(", ");
            return Err(RuntimeError::NotFound {
                tried: if tried.is_empty() { "nothing configured".into() } else { tried },
            });
        };
        let load = |message: String| RuntimeError::Load { path: path.clone(), message };
        let env = ort::init_from(path)
            .map_err(|e| load(e.to_string()))?
            .with_name("smoke_seg")
            .build()
            .map_err(|e| load(e.to_string()))?;
        tracing::debug!(path = %path.display(), "loaded ONNX Runtime");
        Ok(Runtime { path: path.clone(), env })
    });
    match result {
        Ok(loaded) => match configured {
            Some(p) if p != loaded.path && p.is_file() => {
                Err(RuntimeError::AlreadyLoaded { loaded: loaded.path.clone(), requested: p.to_path_buf() })
            }
            _ => Ok(loaded),
        },
        Err(e) => Err(e.clone()),
    }
}
