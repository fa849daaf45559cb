//! `aurl benchmark`: how fast BYOL pretraining runs on a device, and what one task's
//! paper-scale pretraining would take there.
//!
//! One step is what `aurl pretrain` takes: the online network on both views, the target on
//! both, the symmetric loss, the backward pass, LARS and the target's moving average. The
//! views are normal noise of the shape of (a) the reference code's crops (2 x 4 x 14) or
//! (b) whole clips (2 x 16 x 113); the step's cost does not depend on their values. Steps are
//! timed after warm-up steps, which compile the GPU's kernels (and tune them, where burn
//! autotunes), and each is waited for to its end (`Device::sync`): a GPU queues work, and an
//! unsynchronised clock would time the queueing. `scripts/bench_byol_step.py` takes the same
//! step in PyTorch, and `benches/byol_step_vs_pytorch.sh` runs the two in one go.

use super::device::DeviceArgs;
use anyhow::{Result, bail};
use aurl_learn::train::ema::Decay;
use aurl_learn::train::lars::LarsConfig;
use aurl_learn::train::method::SslMethod;
use aurl_learn::train::pretrain::Pretrainer;
use aurl_learn::train::schedule::WarmupCosine;
use aurl_models::{ByolConfig, EncoderConfig, Representation};
use burn::tensor::{Device, Distribution, Tensor};
use clap::{Args, ValueEnum};
use std::time::Instant;

/// One task's pretraining at the paper's scale: 1 000 epochs over 5 000 clips.
const PAPER_EPOCHS: usize = 1_000;
const PAPER_CLIPS: usize = 5_000;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Input {
    /// The reference code's crops: 2 microphones x 4 bands x 14 frames.
    Crops,
    /// Whole clips: 2 microphones x 16 bands x 113 frames.
    Whole,
}

impl Input {
    fn shape(self) -> [usize; 3] {
        match self {
            Input::Crops => [2, 4, 14],
            Input::Whole => [2, 16, 113],
        }
    }
}

#[derive(Args)]
pub struct BenchmarkArgs {
    /// What each view is.
    #[arg(long, value_enum, default_value = "crops")]
    input: Input,
    /// Views a step (default: the paper's 1 024).
    #[arg(long, default_value_t = 1024)]
    batch: usize,
    /// The encoder's width multiplier (1: the paper's).
    #[arg(long, default_value_t = 1.0)]
    width: f64,
    /// Timed steps; the median is reported.
    #[arg(long, default_value_t = 5)]
    steps: usize,
    /// Untimed steps first, in which a GPU compiles (and tunes) its kernels.
    #[arg(long, default_value_t = 2)]
    warmup_steps: usize,
    /// Print one JSON object instead of the sentence.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    device: DeviceArgs,
}

/// What was measured.
#[derive(serde::Serialize)]
struct Measured {
    device: String,
    input: String,
    batch: usize,
    width: f64,
    steps: usize,
    median_step_s: f64,
    samples_per_s: f64,
    /// The process's peak resident memory (Linux's `VmHWM`).
    peak_host_mib: Option<u64>,
    /// The most the device's allocator held after any step (the pages it keeps for reuse);
    /// `None` on a backend that does not say.
    device_reserved_mib: Option<u64>,
    /// 1 000 epochs over 5 000 clips at `samples_per_s`.
    paper_scale_pretraining_h: f64,
}

pub fn run(args: BenchmarkArgs) -> Result<()> {
    if args.batch == 0 || args.steps == 0 {
        bail!("--batch and --steps: at least 1");
    }
    if !(args.width.is_finite() && args.width > 0.0) {
        bail!("--width {}: a positive multiplier", args.width);
    }
    let device = args.device.device()?;
    let config = ByolConfig {
        encoder: EncoderConfig {
            in_channels: 2,
            width: args.width,
        },
        representation: Representation::Pooled,
    };
    let total = args.warmup_steps + args.steps;
    let schedule = WarmupCosine::paper(args.batch, 1, total.max(2));
    let mut trainer = Pretrainer::new(
        SslMethod::Byol,
        &config,
        &LarsConfig::new(),
        schedule,
        Decay::constant(0.99),
        &device,
        0,
    )?;
    let [mics, bands, frames] = args.input.shape();
    let shape = [args.batch, mics, bands, frames];
    let view = || Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), &device);
    let mut times = Vec::with_capacity(args.steps);
    let mut reserved: Option<u64> = None;
    for k in 0..total {
        let (a, b) = (view(), view());
        sync(&device)?;
        let start = Instant::now();
        trainer.step(a, b)?;
        sync(&device)?;
        if k >= args.warmup_steps {
            times.push(start.elapsed().as_secs_f64());
        }
        if let Some(usage) = device.memory_pool_usage() {
            reserved = Some(reserved.unwrap_or(0).max(usage.bytes_reserved));
        }
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let samples_per_s = args.batch as f64 / median;
    let measured = Measured {
        device: args.device.device.clone(),
        input: format!("{:?}", args.input).to_lowercase(),
        batch: args.batch,
        width: args.width,
        steps: args.steps,
        median_step_s: median,
        samples_per_s,
        peak_host_mib: peak_resident_mib(),
        device_reserved_mib: reserved.map(|b| b >> 20),
        paper_scale_pretraining_h: (PAPER_EPOCHS * PAPER_CLIPS) as f64 / samples_per_s / 3600.0,
    };
    if args.json {
        println!("{}", serde_json::to_string(&measured)?);
        return Ok(());
    }
    let mib = |m: Option<u64>| m.map_or("?".into(), |m| m.to_string());
    println!(
        "{}: {} batch {} of {mics} x {bands} x {frames}, width {}: {:.3} s a step (median of {}), {:.1} samples/s, peak memory {} MiB host, {} MiB device; {} epochs over {} clips: {:.2} h",
        measured.device,
        measured.input,
        args.batch,
        args.width,
        median,
        args.steps,
        samples_per_s,
        mib(measured.peak_host_mib),
        mib(measured.device_reserved_mib),
        PAPER_EPOCHS,
        PAPER_CLIPS,
        measured.paper_scale_pretraining_h
    );
    Ok(())
}

fn sync(device: &Device) -> Result<()> {
    device
        .sync()
        .map_err(|e| anyhow::anyhow!("the device failed a step: {e:?}"))
}

/// The process's peak resident set (Linux's `VmHWM`), MiB.
fn peak_resident_mib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024)
}
