//! `aurl probe`, `aurl supervised` and `aurl baseline`: one method scored on a task's test
//! split, into its own directory (predictions, score, model).

use super::command_line::{CommandLine, kebab};
use super::device::DeviceArgs;
use super::pretrain::absolute;
use anyhow::{Context, Result, bail};
use aurl_learn::features::PRESETS;
use aurl_learn::train::run::RunDir;
use aurl_learn::train::run::config::{CropSize, PretrainConfig};
use aurl_learn::train::run::evaluate::{EvalConfig, Method, evaluate};
use aurl_pipeline::plot::plot_training_curve;
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// What every evaluation takes.
#[derive(Args)]
pub struct EvalArgs {
    /// The task's dataset directory (with a split: `aurl dataset split`).
    #[arg(long)]
    dataset: PathBuf,
    /// Where the predictions, score and model go.
    #[arg(long)]
    out: PathBuf,
    /// The feature preset (default: the pretraining run's, else paper).
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(PRESETS))]
    preset: Option<String>,
    /// Training epochs.
    #[arg(long, default_value_t = 100)]
    epochs: usize,
    /// The paper's 1 024.
    #[arg(long, default_value_t = 1024)]
    batch: usize,
    /// Adam's rate (the paper's 1e-4).
    #[arg(long, default_value_t = 1e-4)]
    lr: f64,
    /// Adam's weight decay (the paper's 1e-4).
    #[arg(long, default_value_t = 1e-4)]
    weight_decay: f32,
    /// Seeds the fresh networks, the data order, the crops and Random's draws.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Train on only this many of the train split's unique actions (all their repeats),
    /// drawn by --seed: the data-scaling figure's points.
    #[arg(long)]
    train_actions: Option<usize>,
    /// Workers for the feature cache, where it must be computed.
    #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
    jobs: usize,
    #[command(flatten)]
    device: DeviceArgs,
}

#[derive(Args)]
pub struct ProbeArgs {
    /// The pretraining run whose encoder is probed (its newest checkpoint).
    #[arg(long, required_unless_present = "random_encoder")]
    run: Option<PathBuf>,
    /// Train the whole encoder with the head (the reference code's default) instead of a
    /// linear probe on the frozen latent.
    #[arg(long, conflicts_with = "random_encoder")]
    finetune: bool,
    /// Probe a randomly initialised frozen encoder (what the architecture alone gives).
    #[arg(long, conflicts_with = "run")]
    random_encoder: bool,
    /// The random encoder's width.
    #[arg(long, default_value_t = 1.0)]
    width: f64,
    #[command(flatten)]
    eval: EvalArgs,
}

#[derive(Args)]
pub struct SupervisedArgs {
    /// Train with BYOL's crops (Sup+Aug).
    #[arg(long)]
    augment: bool,
    /// Sup+Aug's crop: `same-size` (back to the input's size) or `reference`.
    #[arg(long, default_value = "same-size")]
    crop_size: CropSize,
    /// The encoder's width multiplier.
    #[arg(long, default_value_t = 1.0)]
    width: f64,
    #[command(flatten)]
    eval: EvalArgs,
}

#[derive(Clone, Copy, ValueEnum)]
enum Baseline {
    Random,
    Oracle,
    PreVideo,
    PreAudio,
}

#[derive(Args)]
pub struct BaselineArgs {
    /// `random` (a random train action), `oracle` (the train action nearest the truth),
    /// `pre-video` (the paper's video baseline: a linear probe on an ImageNet ResNet-18's
    /// features of each episode's frames, which the dataset stores: `aurl collect --frames 5`)
    /// or `pre-audio` (the paper's audio baseline: a linear probe on data2vec's mean-pooled
    /// representation of each clip).
    method: Baseline,
    /// pre-video: torchvision's ResNet-18 ImageNet weights, as torchvision's `.pth` or as
    /// safetensors; pre-audio: data2vec-audio-base's Hugging Face snapshot (the directory with
    /// its config.json) or its weights file ("Evaluation" in the README).
    #[arg(
        long,
        value_name = "FILE",
        required_if_eq_any([("method", "pre-video"), ("method", "pre-audio")])
    )]
    weights: Option<PathBuf>,
    #[command(flatten)]
    eval: EvalArgs,
}

fn config(eval: &EvalArgs, method: Method, pretrained: Option<PathBuf>) -> Result<EvalConfig> {
    let preset = match (&eval.preset, &pretrained) {
        (Some(p), _) => p.clone(),
        (None, Some(run)) => {
            let path = RunDir::new(run).config();
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("{}: not a pretraining run", run.display()))?;
            PretrainConfig::from_toml(&text)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?
                .data
                .preset
        }
        (None, None) => "paper".into(),
    };
    Ok(EvalConfig {
        preset,
        pretrained: pretrained.as_deref().map(absolute).transpose()?,
        epochs: eval.epochs,
        batch: eval.batch,
        lr: eval.lr,
        weight_decay: eval.weight_decay,
        seed: eval.seed,
        train_actions: eval.train_actions,
        ..EvalConfig::paper(method, absolute(&eval.dataset)?, eval.epochs)
    })
}

fn execute(eval: &EvalArgs, config: EvalConfig) -> Result<()> {
    let device = eval.device.device()?;
    let dir = RunDir::new(&eval.out);
    let learns = config.method.learns();
    let bar = ProgressBar::new(if learns { config.epochs as u64 } else { 0 }).with_style(
        ProgressStyle::with_template("{prefix} [{bar:40}] epoch {pos}/{len}, {msg}, ETA {eta}")
            .expect("the template is valid")
            .progress_chars("=> "),
    );
    bar.set_prefix(config.method.name());
    let result = evaluate(
        dir.clone(),
        &config,
        eval.jobs,
        &device,
        &mut |epoch, loss| {
            bar.set_position(epoch as u64 + 1);
            bar.set_message(format!("loss {loss:.5}"));
        },
    );
    bar.finish_and_clear();
    let result = result?;
    if learns {
        let title = format!("{} on {}: train loss", config.method.name(), result.task);
        if let Err(e) = plot_training_curve(&dir, &title) {
            tracing::warn!("{}: {e}", dir.loss_plot().display());
        }
    }
    println!(
        "{} on {}: test MSE {:.5} over {} test episodes ({} train), {:.1} s; {}",
        config.method.name(),
        result.task,
        result.mse,
        result.test_episodes,
        result.train_episodes,
        result.seconds,
        eval.out.join("predictions.csv").display()
    );
    Ok(())
}

impl ProbeArgs {
    pub fn config(&self) -> Result<EvalConfig> {
        let (method, run) = match (self.random_encoder, self.finetune, &self.run) {
            (true, _, _) => (Method::RandomEncoder, None),
            (false, true, Some(run)) => (Method::Finetune, Some(run.clone())),
            (false, false, Some(run)) => (Method::Probe, Some(run.clone())),
            (false, _, None) => bail!("give the pretraining run (--run) or --random-encoder"),
        };
        let mut c = config(&self.eval, method, run)?;
        c.width = self.width;
        Ok(c)
    }
}

impl SupervisedArgs {
    pub fn config(&self) -> Result<EvalConfig> {
        let method = if self.augment {
            Method::SupAug
        } else {
            Method::Supervised
        };
        let mut c = config(&self.eval, method, None)?;
        c.width = self.width;
        c.crop_size = self.crop_size;
        Ok(c)
    }
}

impl BaselineArgs {
    pub fn config(&self) -> Result<EvalConfig> {
        let method = match self.method {
            Baseline::Random => Method::Random,
            Baseline::Oracle => Method::Oracle,
            Baseline::PreVideo => Method::PreVideo,
            Baseline::PreAudio => Method::PreAudio,
        };
        Ok(EvalConfig {
            weights: self
                .weights
                .as_deref()
                .map(|w| {
                    std::fs::canonicalize(w)
                        .with_context(|| format!("--weights {}: no such file here", w.display()))
                })
                .transpose()?,
            ..config(&self.eval, method, None)?
        })
    }
}

pub fn probe(args: ProbeArgs) -> Result<()> {
    let c = args.config()?;
    execute(&args.eval, c)
}

pub fn supervised(args: SupervisedArgs) -> Result<()> {
    let c = args.config()?;
    execute(&args.eval, c)
}

pub fn baseline(args: BaselineArgs) -> Result<()> {
    let c = args.config()?;
    execute(&args.eval, c)
}

/// The command (`aurl probe`, `supervised` or `baseline`) that scores `config` into `out`,
/// each setting spelled out. The baselines take no width or crop: theirs must be the
/// defaults.
pub fn command_line(config: &EvalConfig, out: &Path) -> CommandLine {
    let c = config;
    let run = |line: CommandLine| match &c.pretrained {
        Some(run) => line.path("run", run),
        None => line,
    };
    let line = match c.method {
        Method::Probe => run(CommandLine::aurl(&["probe"])),
        Method::Finetune => run(CommandLine::aurl(&["probe"])).switch("finetune", true),
        Method::RandomEncoder => CommandLine::aurl(&["probe"]).switch("random-encoder", true),
        Method::Supervised => CommandLine::aurl(&["supervised"]),
        Method::SupAug => CommandLine::aurl(&["supervised"])
            .switch("augment", true)
            .arg("crop-size", kebab(&c.crop_size)),
        Method::PreVideo => CommandLine::aurl(&["baseline"]).word("pre-video"),
        Method::PreAudio => CommandLine::aurl(&["baseline"]).word("pre-audio"),
        Method::Random => CommandLine::aurl(&["baseline"]).word("random"),
        Method::Oracle => CommandLine::aurl(&["baseline"]).word("oracle"),
    };
    let line = match &c.weights {
        Some(weights) => line.path("weights", weights),
        None => line,
    };
    let line = if c.method.on_the_encoder() {
        line.arg("width", c.width)
    } else {
        line
    };
    let line = line
        .path("dataset", &c.dataset)
        .path("out", out)
        .arg("preset", &c.preset)
        .arg("epochs", c.epochs)
        .arg("batch", c.batch)
        .arg("lr", c.lr)
        .arg("weight-decay", c.weight_decay)
        .arg("seed", c.seed);
    match c.train_actions {
        Some(n) => line.arg("train-actions", n),
        None => line,
    }
}
