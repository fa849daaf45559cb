//! `aurl calibrate`: sound parameters fitted to a dataset's recordings, written as a sound
//! override (`--sound FILE` for collect, listen, twin) with a report beside it.

use anyhow::{Context, Result, bail};
use aurl_learn::calibrate::{CalibrationPlan, Parameter, calibrate};
use aurl_sim::{SimBackend, SimConfig};
use aurl_sound::SoundParams;
use aurl_sound::knobs::{self, Knob};
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct CalibrateArgs {
    /// The task (the recordings' own).
    #[arg(long)]
    task: String,
    /// The dataset of recordings to match (a robot's, or the twin's).
    #[arg(long, required_unless_present = "list")]
    to: Option<PathBuf>,
    /// The parameters to fit, comma-separated (default: gain, every loss:MATERIAL and
    /// frequency-scale; `aurl calibrate --task T --list` shows the task's).
    #[arg(long, value_delimiter = ',')]
    params: Option<Vec<String>>,
    /// Candidates in all (each simulates --clips episodes).
    #[arg(long, default_value_t = 64)]
    budget: usize,
    /// The recordings matched: the dataset's first, in episode order.
    #[arg(long, default_value_t = 8)]
    clips: usize,
    /// Seeds the episodes of recordings that have no seed of their own (imported ones).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// List the task's parameters with their ranges and stop.
    #[arg(long)]
    list: bool,
    /// The override to write; FILE.json gets the report, FILE.log.jsonl the candidates (which
    /// a rerun of the same command resumes from).
    #[arg(long, required_unless_present = "list")]
    out: Option<PathBuf>,
}

fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(suffix);
    PathBuf::from(name)
}

pub fn run(args: CalibrateArgs) -> Result<()> {
    let spec = super::parse_task(&args.task)?;
    let params = SoundParams::load(&aurl_sim::Assets::Embedded, spec.id)?;
    if args.list {
        for k in knobs::available(&params) {
            println!(
                "{}: {} (from {} to {}{})",
                k.name,
                k.default,
                k.low,
                k.high,
                if k.log { ", log scale" } else { "" }
            );
        }
        return Ok(());
    }
    let out = args.out.clone().expect("clap requires --out");
    let to = args.to.clone().expect("clap requires --to");
    let metadata = aurl_learn::dataset::read_metadata(&aurl_learn::dataset::Layout::new(&to))?;
    if metadata.task != spec.name {
        bail!(
            "{} holds {} recordings; --task is {}",
            to.display(),
            metadata.task,
            spec.name
        );
    }
    let chosen: Vec<Knob> = knobs::chosen(&params, args.params.as_deref())?;
    let plan = CalibrationPlan {
        target: to.clone(),
        parameters: chosen
            .iter()
            .map(|k| Parameter {
                name: k.name.clone(),
                start: k.position(k.default),
            })
            .collect(),
        budget: args.budget,
        clips: args.clips,
        seed: args.seed,
    };
    let values_at =
        |point: &[f64]| -> Vec<f64> { chosen.iter().zip(point).map(|(k, &u)| k.at(u)).collect() };
    let make_backend = |point: &[f64]| {
        let o = knobs::override_for(&params, &chosen, &values_at(point), &out)
            .map_err(|e| e.to_string())?;
        Ok(SimBackend::new(SimConfig {
            keep_contact_samples: false,
            sound_override: Some(o),
            ..SimConfig::default()
        }))
    };
    let log = with_suffix(&out, ".log.jsonl");
    let bar = super::progress::counter("calibrate", "candidates");
    let found = calibrate(&plan, &log, make_backend, &super::progress::reporter(&bar))?;
    bar.finish_and_clear();
    let fitted = values_at(&found.best);
    let override_file = knobs::override_for(&params, &chosen, &fitted, &out)?;
    let toml = toml::to_string(override_file.document()).context("the fitted override as TOML")?;
    let header = format!(
        "# Sound parameters fitted by `aurl calibrate` to {} ({} candidates); the report is {}.\n",
        to.display(),
        found.evaluated,
        with_suffix(&out, ".json").display()
    );
    aurl_gym::write_atomic(&out, format!("{header}{toml}").as_bytes())?;
    let report = serde_json::json!({
        "task": spec.name,
        "calibration": found,
        "parameters": chosen.iter().zip(&fitted).map(|(k, v)| serde_json::json!({
            "name": k.name, "default": k.default, "fitted": v, "low": k.low, "high": k.high, "log": k.log,
        })).collect::<Vec<_>>(),
    });
    aurl_gym::write_atomic(
        &with_suffix(&out, ".json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    for (k, v) in chosen.iter().zip(&fitted) {
        println!(
            "{}: {} -> {v:.6} (range {} to {})",
            k.name, k.default, k.low, k.high
        );
    }
    println!(
        "objective ({}): {:.4} with the starting values, {:.4} fitted; {} candidates ({} new)",
        found.objective, found.before.objective, found.after.objective, found.evaluated, found.new
    );
    println!("wrote {}", out.display());
    Ok(())
}
