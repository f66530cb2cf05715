//! Embeds libtorch's directory as an rpath so the training binaries and tests run
//! without LD_LIBRARY_PATH. torch-sys (`links = "tch"`) reports it as DEP_TCH_LIBTORCH_LIB.
//!
//! Where that libtorch has its CUDA libraries (`SMOKE_SEG_CUDA=1 scripts/setup.sh`), the
//! binaries link `libtorch_cuda.so` without `--as-needed`: nothing calls it by name, it only
//! registers CUDA with libtorch when loaded, and the linker would drop it otherwise.
//! `SMOKE_SEG_LIBTORCH_DIR` and `SMOKE_SEG_LIBTORCH_CUDA` tell `device.rs` what was linked.
fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    let Ok(dir) = std::env::var("DEP_TCH_LIBTORCH_LIB") else { return };
    println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    println!("cargo:rustc-env=SMOKE_SEG_LIBTORCH_DIR={dir}");
    let cuda = std::path::Path::new(&dir).join("libtorch_cuda.so");
    // The directory, not the file: a missing file would rerun this script on every build.
    println!("cargo:rerun-if-changed={dir}");
    if cuda.is_file() {
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed,-L{dir},-ltorch_cuda,--as-needed");
        println!("cargo:rustc-env=SMOKE_SEG_LIBTORCH_CUDA=1");
    }
}
