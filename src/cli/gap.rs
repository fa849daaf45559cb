//! `aurl gap A B`: how far two datasets of one task sound apart, printed, and with `--out`
//! written as `gap.json`, `clips.csv`, `pairs.csv` and a page (`index.html`) that stands
//! alone.

use anyhow::{Context, Result};
use aurl_gym::TaskId;
use aurl_learn::eval::tables::{PAPER_TABLE_2, label, paper_figure};
use aurl_learn::eval::transfer::{Transfer, score_on};
use aurl_learn::gap::{self, Distribution, Gap};
use clap::Args;
use std::path::{Path, PathBuf};

/// The learner's view's file beside the gap's.
const LEARNER_JSON: &str = "learner.json";

#[derive(Args)]
pub struct GapArgs {
    /// The first dataset (the simulator's, say).
    a: PathBuf,
    /// The second, of the same task (the robot's, say).
    b: PathBuf,
    /// Write gap.json, clips.csv, pairs.csv and the page index.html (with its media/) into
    /// this directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Parallel workers.
    #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
    jobs: usize,
    /// A trained model (`aurl probe`'s or `aurl supervised`'s OUT, as NAME=DIR) to score on
    /// both datasets' test splits: the learner's view. Repeatable.
    #[arg(long = "model")]
    models: Vec<String>,
}

/// Each `--model NAME=DIR` scored on both sides' test splits.
fn learner(args: &GapArgs) -> Result<Vec<Transfer>> {
    let mut scores = Vec::new();
    for given in &args.models {
        let (name, dir) = given
            .split_once('=')
            .with_context(|| format!("--model {given}: NAME=DIR"))?;
        scores.extend(score_on(name, Path::new(dir), &[&args.a, &args.b])?);
    }
    Ok(scores)
}

pub fn run(args: GapArgs) -> Result<()> {
    let bar = super::progress::counter("gap", "actions");
    let gap = gap::compare(
        &args.a,
        &args.b,
        args.jobs,
        &super::progress::reporter(&bar),
    )?;
    bar.finish_and_clear();
    let learner = learner(&args)?;
    print!("{}", describe(&gap));
    for t in &learner {
        println!(
            "the learner: {} on {}'s test split, {} episodes: MSE {:.4}",
            t.model,
            t.dataset.display(),
            t.test_episodes,
            t.mse
        );
    }
    if let Some(out) = &args.out {
        gap::files::write(&gap, out)?;
        aurl_gym::write_atomic(
            &out.join(LEARNER_JSON),
            serde_json::to_string_pretty(&learner)?.as_bytes(),
        )?;
        let paper_random = paper_random(&gap.task);
        let command = super::command_line::CommandLine::aurl(&["gap"])
            .word(args.a.display())
            .word(args.b.display())
            .path("out", out)
            .to_string();
        let page = aurl_pipeline::gap_report::write(&gap, &learner, out, paper_random, &command)?;
        println!(
            "wrote {}, {} and {} beside {}",
            gap::files::GAP_JSON,
            gap::files::CLIPS_CSV,
            gap::files::PAIRS_CSV,
            page.display()
        );
    }
    Ok(())
}

/// The paper's real-robot Random row of Table 2 for `task`, where it has one.
fn paper_random(task: &str) -> Option<f64> {
    let task: TaskId = task.parse().ok()?;
    paper_figure(&PAPER_TABLE_2, label::RANDOM, task)
}

fn spread(d: Option<&Distribution>) -> String {
    d.map_or_else(
        || "-".into(),
        |d| format!("{:.3} [{:.3}, {:.3}]", d.median, d.p10, d.p90),
    )
}

/// The gap as a reader wants it first: each side's scale, the matching, and each figure's
/// median and 10th to 90th percentiles.
pub fn describe(gap: &Gap) -> String {
    use std::fmt::Write;
    let mut text = String::new();
    let paper_random = paper_random(&gap.task);
    writeln!(
        text,
        "{}: {} microphone(s), compared at {} Hz",
        gap.task,
        gap.microphones.len(),
        gap.rate
    )
    .unwrap();
    for (name, side) in [("A", &gap.a), ("B", &gap.b)] {
        let scale = side.repeats.map_or_else(
            || "no repeats that differ".into(),
            |r| {
                format!(
                    "repeats {:.4} +- {:.4} over {} pairs",
                    r.mean, r.std, r.pairs
                )
            },
        );
        let random = side.random_pairs.map_or_else(
            || "-".into(),
            |d| format!("{:.2} (median {:.2})", d.mean, d.median),
        );
        writeln!(
            text,
            "{name}: {} ({}, {} Hz): {} actions, {} episodes; {scale}; random pairs on its scale {random}",
            side.dir.display(),
            side.backend,
            side.sample_rate,
            side.actions,
            side.episodes,
        )
        .unwrap();
    }
    if let Some(p) = paper_random {
        writeln!(
            text,
            "the paper's real robot: random pairs {p:.2} (Table 2, Random)"
        )
        .unwrap();
    }
    let (exact, farthest) = gap.matching();
    writeln!(
        text,
        "actions paired: {} ({exact} exactly, the farthest {farthest:.4} apart in the normalised space), {} pairs of clips",
        gap.action_pairs.len(),
        gap.pairs.len()
    )
    .unwrap();
    let on = |v: Option<f64>| v.map_or_else(|| "-".into(), |v| format!("{v:.2}"));
    writeln!(
        text,
        "in Table 2's terms: A's sound of an action on B's scale {}, B's on A's {}",
        on(gap.a_on_b()),
        on(gap.b_on_a())
    )
    .unwrap();
    writeln!(text, "per clip, median [p10, p90]:  A  |  B").unwrap();
    let names: std::collections::BTreeSet<&String> =
        gap.a.figures.keys().chain(gap.b.figures.keys()).collect();
    for name in names {
        writeln!(
            text,
            "  {name}: {}  |  {}",
            spread(gap.a.figures.get(name)),
            spread(gap.b.figures.get(name))
        )
        .unwrap();
    }
    writeln!(text, "per pair, B against A, median [p10, p90]:").unwrap();
    for (name, d) in &gap.pair_figures {
        writeln!(text, "  {name}: {}", spread(Some(d))).unwrap();
    }
    text
}
