//! `aurl features`: a dataset's features by a preset, computed once into a cache beside it.

use anyhow::Result;
use aurl_learn::features::{CacheStatus, PRESETS, Preset, cache, load_or_build};
use clap::Args;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct FeaturesArgs {
    /// The dataset directory.
    dir: PathBuf,
    /// Which recipe: `paper` or `reference-code` (the authors' code's).
    #[arg(long, default_value = "paper", value_parser = clap::builder::PossibleValuesParser::new(PRESETS))]
    preset: String,
    /// Parallel workers.
    #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
    jobs: usize,
}

pub fn run(args: FeaturesArgs) -> Result<()> {
    let preset = Preset::named(&args.preset)?;
    let bar = super::progress::counter("features", "episodes");
    let start = Instant::now();
    let (features, status) = load_or_build(
        &args.dir,
        &preset,
        args.jobs,
        &super::progress::reporter(&bar),
    )?;
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    let path = cache::cache_path(&args.dir, &preset);
    let what = match &status {
        CacheStatus::Reused => "reused".to_string(),
        CacheStatus::Built => "computed".to_string(),
        CacheStatus::Rebuilt(why) => format!("recomputed ({why})"),
    };
    let [n, c, m, t] = features.shape;
    println!(
        "{}: {n} episodes x {c} microphones x {m} mels x {t} frames, {what} in {seconds:.2} s ({:.0} episodes/s)",
        path.display(),
        n as f64 / seconds.max(1e-9)
    );
    let mut subsets = vec![("all episodes".to_string(), features.stats(None))];
    // With a split beside the data, the probe's statistics: the train split's.
    let layout = aurl_learn::dataset::Layout::new(&args.dir);
    if layout.split().exists() {
        let split = aurl_learn::dataset::read_split(&layout)?;
        subsets.push((
            format!("train split, {} episodes", split.train_episodes.len()),
            features.stats(Some(&split.train_episodes)),
        ));
    }
    for (name, stats) in subsets {
        for (ch, (mean, std)) in stats.mean.iter().zip(&stats.std).enumerate() {
            println!("  channel {ch}: mean {mean:.6e}, std {std:.6e} ({name})");
        }
    }
    Ok(())
}
