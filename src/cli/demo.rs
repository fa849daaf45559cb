//! `aurl demo`: the whole pipeline on embedded defaults, in minutes on a laptop's CPU: a small
//! collection in the simulator, a width-reduced BYOL, the probe and the baselines over three
//! seeds, the search, the rollouts, the data-scaling points, and the report, whose path it
//! prints at the end. It is `aurl reproduce --scale demo`.

use super::device::DeviceArgs;
use super::reproduce::execute;
use anyhow::Result;
use aurl_pipeline::protocol::{Protocol, Scale};
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct DemoArgs {
    /// Where the demo's stages and report go; the same command there resumes or reuses them.
    #[arg(long, default_value = "aurl-demo")]
    out: PathBuf,
    /// Parallel simulations and feature workers.
    #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
    jobs: usize,
    #[command(flatten)]
    device: DeviceArgs,
}

pub fn run(args: DemoArgs) -> Result<()> {
    execute(
        &Protocol::of(Scale::Demo),
        &args.out,
        &args.device,
        args.jobs,
    )
}
