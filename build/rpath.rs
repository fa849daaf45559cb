//! Build script shared by every package that links MuJoCo into an executable (the command, its
//! tests and benches, and the sim crate's own tests): cargo's link-arg instructions apply only to
//! the package whose build script emits them, so each such package points here.
//!
//! It bakes the MuJoCo library directory into the executable's run path, so that the binaries run
//! without LD_LIBRARY_PATH wherever the library was provisioned (see xtask/ and .cargo/config.toml),
//! and, in a build with the `tch` feature, libtorch's (`cargo xtask setup --torch`).
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-env-changed=LIBTORCH");
    println!("cargo::rerun-if-changed=build/rpath.rs");
    let target_os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if target_os != "linux" && target_os != "macos" {
        return;
    }
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
    if std::env::var_os("CARGO_FEATURE_TCH").is_some()
        && let Ok(dir) = std::env::var("LIBTORCH")
    {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}/lib");
    }
}
