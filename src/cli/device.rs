//! `--device` and `--threads`: where training runs. The CPU (burn's `flex` backend) always; a
//! GPU through wgpu when aurl is built with `--features wgpu`; libtorch, on the CPU or an
//! NVIDIA GPU, with `--features tch`; an NVIDIA GPU through CUDA with `--features cuda`.

use anyhow::{Result, bail};
use burn::tensor::Device;
use clap::Args;

#[derive(Args, Clone, Debug)]
pub struct DeviceArgs {
    /// `cpu`; `wgpu` (the most capable GPU), `wgpu:N` (the Nth discrete GPU) or `wgpu:cpu`
    /// (a software Vulkan such as Mesa's lavapipe), in a build with `--features wgpu`;
    /// `vulkan[:N]` (SPIR-V kernels, Vulkan GPUs only), with `--features vulkan`; `tch`
    /// (libtorch on the CPU) or `tch-cuda[:N]`, with `--features tch`; `cuda` or `cuda:N`, with
    /// `--features cuda`.
    #[arg(long, default_value = "cpu")]
    pub device: String,
    /// CPU threads for the tensor kernels (default: every core). One thread makes a run
    /// reproducible bit for bit, resumes included.
    #[arg(long)]
    pub threads: Option<usize>,
}

impl DeviceArgs {
    /// The autodiff device training runs on.
    pub fn device(&self) -> Result<Device> {
        if let Some(n) = self.threads {
            if n == 0 {
                bail!("--threads: at least 1");
            }
            // The CPU kernels run on rayon's global pool; it is built once per process.
            if rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build_global()
                .is_err()
            {
                tracing::warn!("--threads {n}: the thread pool was already built");
            }
        }
        Ok(named(&self.device)?.autodiff())
    }
}

/// The device `--device name` names, without autodiff.
pub fn named(name: &str) -> Result<Device> {
    let (kind, index) = match name.split_once(':') {
        Some((kind, index)) => (kind, Some(index)),
        None => (name, None),
    };
    match (kind, index) {
        ("cpu", None) => Ok(Device::flex()),
        ("wgpu", _) => wgpu(name, index),
        ("vulkan", _) => vulkan(name, index),
        ("tch", None) => tch(name, None),
        ("tch-cuda", _) => tch(name, Some(index.unwrap_or("0"))),
        ("cuda", _) => cuda(name, index),
        _ => bail!(
            "--device {name:?}: cpu, wgpu, wgpu:N, wgpu:cpu, vulkan, vulkan:N, tch, tch-cuda, tch-cuda:N, cuda or cuda:N"
        ),
    }
}

/// `N` of `kind:N`.
#[cfg_attr(
    not(any(feature = "wgpu", feature = "cuda", feature = "tch")),
    allow(dead_code)
)]
fn gpu_index(name: &str, index: &str) -> Result<usize> {
    index.parse::<usize>().map_err(|_| {
        anyhow::anyhow!("--device {name:?}: the part after ':' is a GPU index (0, 1, …)")
    })
}

/// The adapter `wgpu` and `vulkan` name: the most capable, the Nth discrete GPU, or a CPU.
#[cfg(feature = "wgpu")]
fn adapter(name: &str, index: Option<&str>) -> Result<burn::tensor::DeviceKind> {
    use burn::tensor::DeviceKind;
    Ok(match index {
        None => DeviceKind::DefaultDevice,
        Some("cpu") => DeviceKind::Cpu,
        Some(n) => DeviceKind::DiscreteGpu(gpu_index(name, n)?),
    })
}

#[cfg(feature = "wgpu")]
fn wgpu(name: &str, index: Option<&str>) -> Result<Device> {
    Ok(Device::wgpu(adapter(name, index)?))
}

#[cfg(feature = "vulkan")]
fn vulkan(name: &str, index: Option<&str>) -> Result<Device> {
    Ok(Device::vulkan(adapter(name, index)?))
}

#[cfg(not(feature = "vulkan"))]
fn vulkan(name: &str, _index: Option<&str>) -> Result<Device> {
    bail!(
        "--device {name}: this aurl was built without burn's SPIR-V path; build it with `cargo build --release --features vulkan`"
    )
}

#[cfg(not(feature = "wgpu"))]
fn wgpu(name: &str, _index: Option<&str>) -> Result<Device> {
    bail!(
        "--device {name}: this aurl was built without wgpu; build it with `cargo build --release --features wgpu`"
    )
}

/// libtorch on the CPU (`cuda: None`) or on CUDA GPU `cuda`. burn 0.22 marks its tch backend
/// deprecated in favour of its CubeCL ones; it is kept here as the one that runs PyTorch's own
/// kernels.
#[cfg(feature = "tch")]
#[allow(deprecated)]
fn tch(name: &str, cuda: Option<&str>) -> Result<Device> {
    Ok(match cuda {
        None => Device::libtorch(),
        Some(n) => Device::libtorch_cuda(gpu_index(name, n)?),
    })
}

#[cfg(not(feature = "tch"))]
fn tch(name: &str, _cuda: Option<&str>) -> Result<Device> {
    bail!(
        "--device {name}: this aurl was built without libtorch; run `cargo xtask setup --torch`, then build it with `cargo build --release --features tch`"
    )
}

#[cfg(feature = "cuda")]
fn cuda(name: &str, index: Option<&str>) -> Result<Device> {
    let index = match index {
        Some(n) => gpu_index(name, n)?,
        None => 0,
    };
    Ok(Device::cuda(index))
}

#[cfg(not(feature = "cuda"))]
fn cuda(name: &str, _index: Option<&str>) -> Result<Device> {
    bail!(
        "--device {name}: this aurl was built without CUDA; build it with `cargo build --release --features cuda` on a machine with the CUDA toolkit and a network (burn's CUDA backend downloads an LLVM bundle when it builds)"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_that_are_not_devices_are_refused_naming_the_choices() {
        for name in ["gpu", "cpu:0", "cuda:x", "wgpu:-1", "", "tpu:0"] {
            let e = format!("{:#}", named(name).unwrap_err());
            assert!(
                e.contains(&format!("{name:?}")) || e.contains(name),
                "{name}: {e}"
            );
        }
        assert!(format!("{:#}", named("gpu").unwrap_err()).contains("wgpu:N"));
    }

    #[test]
    fn cpu_is_flex() {
        assert_eq!(named("cpu").unwrap(), Device::flex());
    }

    #[cfg(feature = "wgpu")]
    #[test]
    fn wgpu_names_pick_the_adapter_kind() {
        use burn::tensor::DeviceKind;
        assert_eq!(
            named("wgpu").unwrap(),
            Device::wgpu(DeviceKind::DefaultDevice)
        );
        assert_eq!(named("wgpu:cpu").unwrap(), Device::wgpu(DeviceKind::Cpu));
        assert_eq!(
            named("wgpu:1").unwrap(),
            Device::wgpu(DeviceKind::DiscreteGpu(1))
        );
    }
}
