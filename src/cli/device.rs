//! `--device` and `--threads`: where training runs. The CPU (burn's `flex` backend) always; a
//! CUDA GPU when aurl is built with `--features cuda`.

use anyhow::{Result, bail};
use burn::tensor::Device;
use clap::Args;

#[derive(Args, Clone, Debug)]
pub struct DeviceArgs {
    /// `cpu`, or `cuda` / `cuda:N` (a build with `--features cuda`).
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
        let base = match self.device.as_str() {
            "cpu" => Device::flex(),
            other if other == "cuda" || other.starts_with("cuda:") => cuda(other)?,
            other => bail!("--device {other:?}: cpu or cuda[:N]"),
        };
        Ok(base.autodiff())
    }
}

#[cfg(feature = "cuda")]
fn cuda(name: &str) -> Result<Device> {
    let index = match name.strip_prefix("cuda:") {
        Some(n) => n
            .parse::<usize>()
            .map_err(|_| anyhow::anyhow!("--device {name:?}: cuda:N with N a GPU index"))?,
        None => 0,
    };
    Ok(Device::cuda(index))
}

#[cfg(not(feature = "cuda"))]
fn cuda(name: &str) -> Result<Device> {
    bail!(
        "--device {name}: this aurl was built without CUDA; build it with `cargo build --release --features cuda` on a machine with the CUDA toolkit"
    )
}
