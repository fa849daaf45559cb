//! `aurl dataset ...`: work on dataset directories.

use anyhow::{Result, bail};
use aurl_learn::dataset::{merge, split, verify};
use clap::{Args, Subcommand};
use std::path::PathBuf;

#[derive(Args)]
pub struct DatasetArgs {
    #[command(subcommand)]
    command: DatasetCommand,
}

#[derive(Subcommand)]
enum DatasetCommand {
    /// Checks that every file is present and readable, the counts and ids agree and the
    /// checksums match; lists every problem by file and exits non-zero if there is one.
    Verify {
        dir: PathBuf,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Splits by unique action (every repeat of an action on one side) and saves the split
    /// beside the data as split.json.
    Split {
        dir: PathBuf,
        /// Unique actions held out for testing (the paper's code: 200 of 1000).
        #[arg(long, default_value_t = 200)]
        test_actions: usize,
        #[arg(long, default_value_t = 42)]
        seed: u64,
    },
    /// Joins the shards of one collection (`aurl collect --shard K/M` for every K, e.g. from
    /// several machines) into a new directory, verifying each first.
    Merge {
        /// The shard directories.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// The merged dataset (a new or empty directory).
        #[arg(long)]
        out: PathBuf,
    },
}

pub fn run(args: DatasetArgs) -> Result<()> {
    match args.command {
        DatasetCommand::Verify { dir, json } => {
            let report = verify(&dir)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                for p in &report.problems {
                    println!("{p}");
                }
                println!(
                    "{}: {} of {} episodes good, {} problems",
                    dir.display(),
                    report.good,
                    report.expected,
                    report.problems.len()
                );
            }
            if !report.is_ok() {
                bail!("{} has {} problems", dir.display(), report.problems.len());
            }
            Ok(())
        }
        DatasetCommand::Split {
            dir,
            test_actions,
            seed,
        } => {
            let s = split(&dir, test_actions, seed)?;
            println!(
                "{}: {} test actions ({} episodes), {} train actions ({} episodes), seed {seed}; wrote {}",
                dir.display(),
                s.test_actions.len(),
                s.test_episodes.len(),
                s.train_actions.len(),
                s.train_episodes.len(),
                dir.join("split.json").display()
            );
            Ok(())
        }
        DatasetCommand::Merge { shards, out } => {
            let command = std::env::args().collect::<Vec<_>>().join(" ");
            let report = merge(&shards, &out, &command)?;
            println!(
                "{}: merged {} shards, {} of {} episodes good",
                out.display(),
                shards.len(),
                report.good,
                report.expected
            );
            if !report.is_ok() {
                bail!("the merged dataset has problems: {:?}", report.problems);
            }
            Ok(())
        }
    }
}
