//! `aurl reproduce --scale demo|paper`: the paper's whole protocol (collection, pretraining,
//! every method and seed, the search, the rollouts, the data-scaling evaluations), then the
//! tables, the figure and the report; every stage cached, so a killed or changed run redoes
//! only what is missing or changed.

use super::command_line::AurlCommands;
use super::device::DeviceArgs;
use anyhow::{Context, Result};
use aurl_learn::dataset::limits;
use aurl_pipeline::protocol::{Protocol, Scale, rates};
use aurl_pipeline::report;
use aurl_sim::{SimBackend, SimConfig};
use clap::Args;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
pub struct ReproduceArgs {
    /// `demo` (one task, minutes on a CPU) or `paper` (the paper's scale: a GPU's work).
    #[arg(long, value_enum, default_value_t = Scale::Demo)]
    pub scale: Scale,
    /// A protocol of one's own (JSON, every field of `protocol.json` in a run's directory),
    /// instead of the scale's.
    #[arg(long, conflicts_with = "scale")]
    pub protocol: Option<PathBuf>,
    /// Where every stage, the tables and the report go; the same command there resumes.
    #[arg(long, default_value = "aurl-reproduce")]
    pub out: PathBuf,
    /// Parallel simulations and feature workers.
    #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
    pub jobs: usize,
    /// Print what the protocol would run (its stages, the episodes they simulate and the
    /// clips their training passes over), and run nothing.
    #[arg(long)]
    pub plan: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

/// The protocol's workload as a table, with each stage kind's time on `device` projected from
/// the measured rates where one was measured at its settings, the totals, and the rates used.
pub fn print_plan(protocol: &Protocol, device: &str) -> Result<()> {
    let protocol = protocol.checked()?;
    let work = protocol.workload();
    let rates = rates::measured()?;
    println!(
        "| stage | stages | episodes | training clips | projected on {device} |\n|---|---|---|---|---|"
    );
    let mut used: Vec<&rates::Rate> = Vec::new();
    let (mut projected, mut unmeasured) = (0.0, Vec::new());
    for w in &work {
        let time = match rates::project(&rates, w, &protocol, device) {
            Some(p) => {
                projected += p.seconds;
                let n = match used.iter().position(|r| std::ptr::eq(*r, p.rate)) {
                    Some(n) => n,
                    None => {
                        used.push(p.rate);
                        used.len() - 1
                    }
                };
                format!("{} [{}]", rates::duration(p.seconds), n + 1)
            }
            None if w.episodes == 0 && w.training_clips == 0 => "nothing to run".into(),
            None => {
                unmeasured.push(w.kind.as_str());
                "no rate measured at these settings".into()
            }
        };
        println!(
            "| {} | {} | {} | {} | {time} |",
            w.kind, w.stages, w.episodes, w.training_clips
        );
    }
    let sum = |f: fn(&aurl_pipeline::protocol::Work) -> usize| {
        work.iter().fold(0usize, |t, w| t.saturating_add(f(w)))
    };
    println!(
        "\n{} stages, {} episodes, {} training clips",
        sum(|w| w.stages),
        sum(|w| w.episodes),
        sum(|w| w.training_clips)
    );
    println!(
        "projected on {device}: {}{}",
        rates::duration(projected),
        if unmeasured.is_empty() {
            String::new()
        } else {
            format!(
                " and what no rate was measured for ({})",
                unmeasured.join(", ")
            )
        }
    );
    for (n, r) in used.iter().enumerate() {
        println!(
            "[{}] {} a second on {} ({}, {}): {}",
            n + 1,
            r.per_s,
            if r.device == "host" {
                "the host's CPU"
            } else {
                &r.device
            },
            r.machine,
            r.date,
            r.measured
        );
    }
    Ok(())
}

/// Runs `protocol` into `out` and writes the report; prints each stage's time and the
/// report's path.
pub fn execute(protocol: &Protocol, out: &Path, device: &DeviceArgs, jobs: usize) -> Result<()> {
    let start = Instant::now();
    // What `--plan` refuses, refused before the device or any stage starts.
    let protocol = &protocol.checked()?;
    limits::within("--jobs", jobs, 1, limits::MAX_JOBS).map_err(anyhow::Error::msg)?;
    let device = device.device()?;
    let simulator = SimConfig {
        keep_contact_samples: false,
        ..SimConfig::default()
    };
    let make_backend = || Ok(SimBackend::new(simulator.clone()));
    let outcome =
        aurl_pipeline::protocol::run(protocol, out, &device, jobs, &make_backend, &AurlCommands)?;
    // As a user types it: `aurl`, whatever path the binary was started by.
    let command = std::iter::once("aurl".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    let page = report::write(&outcome, &command)?;
    println!("{}", outcome.table_1.to_markdown());
    println!("{}", outcome.table_2.to_markdown());
    for f in report::findings(&outcome) {
        println!(
            "- {}: {} ({})",
            f.claim,
            if f.holds { "holds" } else { "does not hold" },
            f.numbers
        );
    }
    // From 0.0: an empty sum of floats is -0.0.
    let ran = outcome
        .stages
        .iter()
        .filter(|s| s.ran)
        .fold(0.0, |t, s| t + s.seconds);
    println!(
        "\n{} stages ({} ran, {:.1} s of work; the rest reused); {:.1} s in all",
        outcome.stages.len(),
        outcome.stages.iter().filter(|s| s.ran).count(),
        ran,
        start.elapsed().as_secs_f64()
    );
    println!("report: {}", page.display());
    Ok(())
}

pub fn run(args: ReproduceArgs) -> Result<()> {
    let protocol = match &args.protocol {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            serde_json::from_str(&text)
                .with_context(|| format!("{}: not a protocol", path.display()))?
        }
        None => Protocol::of(args.scale),
    };
    if args.plan {
        // The device a run would refuse, the plan refuses too.
        args.device.device()?;
        return print_plan(&protocol, &args.device.device);
    }
    execute(&protocol, &args.out, &args.device, args.jobs)
}
