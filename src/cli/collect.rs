//! `aurl collect`: the paper's collection (unique actions x repeats) in simulation, into a
//! dataset directory, resumable.

use super::parse_task;
use anyhow::Result;
use aurl_learn::collect::{Plan, collect};
use aurl_learn::dataset::Shard;
use aurl_sim::{Assets, SimBackend, SimConfig};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct CollectArgs {
    /// Task name or alias (see `aurl tasks`).
    #[arg(long)]
    task: String,
    /// Unique actions to draw (the paper: 1000 per task).
    #[arg(long)]
    actions: usize,
    /// Executions of each action, with a reset between (the paper: 5).
    #[arg(long, default_value_t = 5)]
    repeats: usize,
    /// The dataset directory; rerunning the same command there resumes it.
    #[arg(long)]
    out: PathBuf,
    /// Seed of the action draws and of every episode.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Parallel simulations (one MuJoCo data each).
    #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
    jobs: usize,
    /// Collect only the unique actions whose id is K modulo M (K counted from 0), e.g. one
    /// shard per job of a cluster's job array; `aurl dataset merge` joins them.
    #[arg(long, default_value = "0/1")]
    shard: Shard,
    /// Read the robot, tool, cell and sound descriptions from this copy of assets/ur10_urdf.
    #[arg(long)]
    assets: Option<PathBuf>,
}

pub fn run(args: CollectArgs) -> Result<()> {
    let spec = parse_task(&args.task)?;
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let plan = Plan {
        spec: spec.clone(),
        actions: args.actions,
        repeats: args.repeats,
        seed: args.seed,
        shard: args.shard,
        jobs: args.jobs,
        command,
    };
    let mut config = SimConfig {
        keep_contact_samples: false,
        ..SimConfig::default()
    };
    if let Some(dir) = &args.assets {
        config.assets = Assets::Dir(dir.clone());
    }
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} episodes, {per_sec}, ETA {eta}",
        )
        .expect("the template is valid")
        .progress_chars("=> "),
    );
    bar.set_prefix(spec.name);
    let start = Instant::now();
    let summary = collect(
        &args.out,
        &plan,
        || Ok::<_, aurl_sim::SimError>(SimBackend::new(config.clone())),
        &|done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        },
    )?;
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    println!(
        "{}: {} episodes in {} ({} already there, {} collected in {seconds:.1} s, {:.1} episodes/s; {} stopped early, their rows say why)",
        spec.name,
        summary.total,
        args.out.display(),
        summary.resumed,
        summary.collected,
        summary.collected as f64 / seconds.max(1e-9),
        summary.faults
    );
    if !summary.redone.is_empty() {
        println!(
            "recorded again, being damaged: {} episodes",
            summary.redone.len()
        );
        for why in &summary.redone {
            println!("  {why}");
        }
    }
    Ok(())
}
