//! `aurl dataset ...`: work on dataset directories.

use super::command_line::CommandLine;
use super::parse_task;
use anyhow::{Result, bail};
use aurl_learn::dataset::{merge, split, verify};
use aurl_learn::import::{ImportOptions, import_aurl};
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};

/// The `aurl dataset split` command that splits `dir` as `split(dir, test_actions, seed)` does.
pub fn split_command_line(dir: &Path, test_actions: usize, seed: u64) -> CommandLine {
    CommandLine::aurl(&["dataset", "split"])
        .word(dir.display())
        .arg("test-actions", test_actions)
        .arg("seed", seed)
}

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
    /// Imports the public AuRL dataset of one task (a folder per sample with audio-clip.wav
    /// and params.pt) into a dataset directory, so that the real recordings go through the
    /// same features, training and evaluation. Rerunning the same command resumes it.
    ImportAurl {
        /// The task's AuRL directory (the folder holding the sample folders).
        src: PathBuf,
        /// The dataset directory to write.
        dir: PathBuf,
        /// The task the recordings are of (the layout does not say).
        #[arg(long)]
        task: String,
        /// Repeats per unique action [default: the most common count in the source]. Actions
        /// recorded more often keep their first ones; actions recorded less often are left
        /// out; both are listed in dataset.json.
        #[arg(long)]
        repeats: Option<usize>,
        /// Samples per clip at 44.1 kHz: shorter recordings are zero-padded, longer ones cut
        /// [default: the longest recording's].
        #[arg(long)]
        clip_samples: Option<usize>,
        /// Leave out damaged samples (listed in dataset.json) instead of refusing the import.
        #[arg(long)]
        skip_damaged: bool,
        /// Parallel file copies.
        #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
        jobs: usize,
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
        DatasetCommand::ImportAurl {
            src,
            dir,
            task,
            repeats,
            clip_samples,
            skip_damaged,
            jobs,
        } => {
            let options = ImportOptions {
                spec: parse_task(&task)?,
                repeats,
                clip_samples,
                skip_damaged,
                jobs,
                command: std::env::args().collect::<Vec<_>>().join(" "),
            };
            let bar = super::progress::counter("import", "episodes");
            let s = import_aurl(&src, &dir, &options, &super::progress::reporter(&bar))?;
            bar.finish_and_clear();
            println!(
                "{}: {} sample folders -> {} unique actions x {} repeats = {} episodes in {} ({} already there, {} imported)",
                src.display(),
                s.folders,
                s.actions,
                s.repeats,
                s.episodes,
                dir.display(),
                s.resumed,
                s.imported
            );
            println!(
                "left out: {} damaged, {} repeats beyond {}, {} samples of actions recorded fewer times; {} clips zero-padded, {} cut (all listed in {})",
                s.damaged.len(),
                s.surplus.len(),
                s.repeats,
                s.incomplete.len(),
                s.padded,
                s.cut,
                dir.join("dataset.json").display()
            );
            if !s.redone.is_empty() {
                println!("imported again, being damaged: {} episodes", s.redone.len());
                for why in &s.redone {
                    println!("  {why}");
                }
            }
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_split_command_line_parses_back() {
        let line = split_command_line(Path::new("/data/my set"), 40, 42);
        let args: DatasetArgs = crate::cli::command_line::parse(&line, 1);
        match args.command {
            DatasetCommand::Split {
                dir,
                test_actions,
                seed,
            } => assert_eq!(
                (dir.as_path(), test_actions, seed),
                (Path::new("/data/my set"), 40, 42)
            ),
            _ => panic!("{line}: not a split"),
        }
    }
}
