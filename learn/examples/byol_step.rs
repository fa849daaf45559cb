//! How fast one BYOL step runs on this machine's CPU (burn's `flex` backend): the online
//! network on both views, the target on both, the backward pass, LARS and the target's
//! average, at the paper's width, on (a) the reference code's crops (2 x 4 x 14, batch 256) and
//! (b) whole spectrograms (2 x 16 x 113, batch 64). The median of `STEPS` steps after one
//! warm-up step, in samples per second, and the process's peak resident memory.
//! `scripts/bench_byol_step.py` takes the same step in PyTorch; `benches/byol_step_vs_pytorch.sh`
//! runs both, one configuration per process, so that each peak is its own.
//!
//!     cargo run --release -p aurl-learn --example byol_step -- [STEPS] [WIDTH] [crops|whole]

use aurl_learn::train::ema::Decay;
use aurl_learn::train::lars::LarsConfig;
use aurl_learn::train::pretrain::Pretrainer;
use aurl_learn::train::schedule::WarmupCosine;
use aurl_models::{ByolConfig, EncoderConfig, Representation};
use burn::tensor::{Device, Distribution, Tensor};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let steps: usize = args.next().map_or(5, |a| a.parse().expect("STEPS"));
    let width: f64 = args.next().map_or(1.0, |a| a.parse().expect("WIDTH"));
    let only = args.next();
    let device = Device::flex().autodiff();
    println!("width {width}, {steps} timed steps after one warm-up, median");
    for (name, batch, bands, frames) in [("crops", 256, 4, 14), ("whole", 64, 16, 113)] {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let config = ByolConfig {
            encoder: EncoderConfig {
                in_channels: 2,
                width,
            },
            representation: Representation::Pooled,
        };
        let schedule = WarmupCosine::paper(batch, 10, 100);
        let mut trainer = Pretrainer::new(
            &config,
            &LarsConfig::new(),
            schedule,
            Decay::constant(0.99),
            &device,
        )
        .unwrap();
        let view = || {
            Tensor::<4>::random(
                [batch, 2, bands, frames],
                Distribution::Normal(0.0, 1.0),
                &device,
            )
        };
        let mut times = Vec::new();
        for k in 0..=steps {
            let (a, b) = (view(), view());
            let start = Instant::now();
            trainer.step(a, b).unwrap();
            if k > 0 {
                times.push(start.elapsed().as_secs_f64());
            }
        }
        times.sort_by(f64::total_cmp);
        let median = times[times.len() / 2];
        println!(
            "{name}: batch {batch} of 2 x {bands} x {frames}: {median:.2} s a step, {:.1} samples/s, peak memory {} MiB",
            batch as f64 / median,
            peak_resident_mib().map_or("?".into(), |m| m.to_string())
        );
    }
}

/// The process's peak resident set (Linux's `VmHWM`), MiB.
fn peak_resident_mib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024)
}
