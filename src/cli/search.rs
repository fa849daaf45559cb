//! `aurl search`: for each test recording of a dataset, the cross-entropy method's action
//! whose simulated sound is closest to it (an upper bound on any method that predicts actions
//! from sound; simulation only). Its `predictions.csv` goes to `aurl rollout` as a method's.

use anyhow::Result;
use aurl_learn::eval::search::{SearchConfig, SearchPlan, search};
use aurl_sim::{Assets, SimBackend, SimConfig};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

#[derive(Args)]
pub struct SearchArgs {
    /// The dataset whose test recordings are the desired sounds.
    #[arg(long)]
    dataset: PathBuf,
    /// Where the found actions (`predictions.csv`), the score and the per-episode searches go;
    /// rerunning the same command there resumes it.
    #[arg(long)]
    out: PathBuf,
    /// Simulated episodes per desired sound.
    #[arg(long, default_value_t = 64)]
    budget: usize,
    /// Candidates per generation.
    #[arg(long, default_value_t = 16)]
    population: usize,
    /// Fraction of each generation that fits the next.
    #[arg(long, default_value_t = 0.25)]
    elite: f64,
    /// Seeds the candidates and the resets.
    #[arg(long, default_value_t = 11)]
    seed: u64,
    /// Parallel simulations.
    #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
    jobs: usize,
    /// Read the robot, tool, cell and sound descriptions from this copy of assets/ur10_urdf.
    #[arg(long)]
    assets: Option<PathBuf>,
}

pub fn run(args: SearchArgs) -> Result<()> {
    let plan = SearchPlan {
        dataset: args.dataset.clone(),
        out: args.out.clone(),
        config: SearchConfig {
            budget: args.budget,
            population: args.population,
            elite: args.elite,
            seed: args.seed,
        },
        jobs: args.jobs,
    };
    let config = SimConfig {
        keep_contact_samples: false,
        assets: args.assets.clone().map_or(Assets::Embedded, Assets::Dir),
        ..SimConfig::default()
    };
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template(
            "search [{bar:40}] {pos}/{len} desired sounds, {per_sec}, ETA {eta}",
        )
        .expect("the template is valid")
        .progress_chars("=> "),
    );
    let progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let predictions = search(
        &plan,
        || Ok::<_, aurl_sim::SimError>(SimBackend::new(config.clone())),
        &progress,
    )?;
    bar.finish_and_clear();
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(args.out.join("result.json"))?)?;
    println!(
        "search: {} desired sounds, {} episodes each; test MSE of the found actions {:.5}; {}",
        predictions.rows.len(),
        args.budget,
        result["mse"].as_f64().unwrap_or(f64::NAN),
        args.out.join("predictions.csv").display()
    );
    Ok(())
}
