//! `aurl search`: for each test recording of a dataset, the cross-entropy method's action
//! whose simulated sound is closest to it (an upper bound on any method that predicts actions
//! from sound; simulation only). Its `predictions.csv` goes to `aurl rollout` as a method's.

use super::command_line::CommandLine;
use anyhow::Result;
use aurl_learn::eval::search::{SearchConfig, SearchPlan, search};
use aurl_sim::{Assets, SimBackend, SimConfig};
use clap::Args;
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
    /// Sound parameters that differ from the task's files (a sound override).
    #[arg(long)]
    sound: Option<PathBuf>,
}

impl SearchArgs {
    fn plan(&self) -> SearchPlan {
        SearchPlan {
            dataset: self.dataset.clone(),
            out: self.out.clone(),
            config: SearchConfig {
                budget: self.budget,
                population: self.population,
                elite: self.elite,
                seed: self.seed,
            },
            jobs: self.jobs,
        }
    }
}

/// The `aurl search` command that runs `plan` (on the embedded scenes, with the default jobs).
pub fn command_line(plan: &SearchPlan) -> CommandLine {
    CommandLine::aurl(&["search"])
        .path("dataset", &plan.dataset)
        .path("out", &plan.out)
        .arg("budget", plan.config.budget)
        .arg("population", plan.config.population)
        .arg("elite", plan.config.elite)
        .arg("seed", plan.config.seed)
}

pub fn run(args: SearchArgs) -> Result<()> {
    let plan = args.plan();
    let config = SimConfig {
        keep_contact_samples: false,
        assets: args.assets.clone().map_or(Assets::Embedded, Assets::Dir),
        sound_override: super::backend::read_sound_override(args.sound.as_deref())?,
        ..SimConfig::default()
    };
    let bar = super::progress::counter("search", "desired sounds");
    let progress = super::progress::reporter(&bar);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_line_parses_back_to_the_plan() {
        let plan = SearchPlan {
            dataset: "/data/shaking set".into(),
            out: "/runs/search".into(),
            config: SearchConfig {
                budget: 24,
                population: 8,
                elite: 0.3,
                seed: 5,
            },
            jobs: 2,
        };
        let line = command_line(&plan);
        let args: SearchArgs = crate::cli::command_line::parse(&line, 1);
        assert_eq!(args.plan().config, plan.config);
        assert_eq!((&args.dataset, &args.out), (&plan.dataset, &plan.out));
    }
}
