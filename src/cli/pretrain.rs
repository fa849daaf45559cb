//! `aurl pretrain`: a self-supervised method (BYOL, the paper's, or SimSiam) on one task's dataset (or, variant `all`, several) into a run
//! directory; the same command (or `aurl pretrain --run DIR` alone) resumes it.

use super::command_line::{CommandLine, kebab};
use super::device::DeviceArgs;
use anyhow::{Context, Result};
use aurl_learn::features::PRESETS;
use aurl_learn::train::ema::DecaySchedule;
use aurl_learn::train::method::SslMethod;
use aurl_learn::train::run::config::{CropSize, PAPER_WARMUP_EPOCHS, default_warmup_epochs};
use aurl_learn::train::run::pretrain::PretrainRun;
use aurl_learn::train::run::{PretrainConfig, RunDir};
use aurl_learn::train::views::{Boxes, Variant};
use aurl_models::Representation;
use aurl_pipeline::plot::plot_pretraining_curve;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct PretrainArgs {
    /// The run directory (created; resumed where it holds a run).
    #[arg(long)]
    run: PathBuf,
    /// A dataset directory; several for `--variant all`. Default: the run's.
    #[arg(long = "dataset")]
    datasets: Vec<PathBuf>,
    /// The self-supervised method: `byol` (the paper's) or `simsiam` (BYOL without the
    /// target network; beyond the paper). Default: byol, or the run's.
    #[arg(long)]
    method: Option<SslMethod>,
    /// `aurl` (two crops of a clip), `act` (two recordings of an action), `aa` (both), `all`
    /// (`aurl` over several tasks). Default: aurl, or the run's.
    #[arg(long)]
    variant: Option<Variant>,
    /// The feature preset. Default: paper, or the run's.
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(PRESETS))]
    preset: Option<String>,
    /// Default: the paper's 1 000.
    #[arg(long)]
    epochs: Option<usize>,
    /// Default: the paper's 1 024.
    #[arg(long)]
    batch: Option<usize>,
    /// The peak learning rate is base-lr x batch / 256 (default 0.2).
    #[arg(long)]
    base_lr: Option<f64>,
    /// Epochs of linear warm-up before the cosine (default: the paper's 10 where they are at
    /// most a tenth of the run, else a tenth of the run; said when chosen).
    #[arg(long)]
    warmup_epochs: Option<usize>,
    /// The encoder's width multiplier (1: the paper's; 0.25 trains in minutes on a CPU).
    #[arg(long)]
    width: Option<f64>,
    /// What BYOL's projector reads: `pooled` (the reference code's, the default) or `latent`.
    #[arg(long)]
    representation: Option<Representation>,
    /// The target's decay (default 0.99).
    #[arg(long)]
    ema_decay: Option<f64>,
    /// `constant` (the reference code's) or `cosine` (to 1, BYOL's paper).
    #[arg(long)]
    ema_schedule: Option<DecaySchedule>,
    /// `reference` (bands / 4 x frames / 8) or `same-size`.
    #[arg(long)]
    crop_size: Option<CropSize>,
    /// `per-sample`, or `per-batch` (the reference code's one box per batch).
    #[arg(long)]
    crop_boxes: Option<Boxes>,
    /// Seeds the initial networks, the data order, the pairs and the crops (default 0).
    #[arg(long)]
    seed: Option<u64>,
    /// A checkpoint every this many steps (default 100).
    #[arg(long)]
    checkpoint_every: Option<usize>,
    /// Workers for the feature cache, where it must be computed.
    #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
    jobs: usize,
    #[command(flatten)]
    device: DeviceArgs,
}

impl PretrainArgs {
    /// The run's configuration: the directory's (or the paper's), with the flags given.
    pub fn config(&self) -> Result<PretrainConfig> {
        let dir = RunDir::new(&self.run);
        let resumed = dir.config().exists();
        let mut c = if resumed {
            let text = std::fs::read_to_string(dir.config())
                .with_context(|| dir.config().display().to_string())?;
            PretrainConfig::from_toml(&text)
                .map_err(|e| anyhow::anyhow!("{}: {e}", dir.config().display()))?
        } else {
            PretrainConfig::paper(Vec::new(), Variant::Aurl)
        };
        if !self.datasets.is_empty() {
            c.data.datasets = self
                .datasets
                .iter()
                .map(|d| absolute(d))
                .collect::<Result<_>>()?;
        }
        fn set<T: Copy>(slot: &mut T, value: Option<T>) {
            if let Some(v) = value {
                *slot = v;
            }
        }
        set(&mut c.method, self.method);
        set(&mut c.augment.variant, self.variant);
        set(&mut c.optim.epochs, self.epochs);
        set(&mut c.optim.batch, self.batch);
        set(&mut c.optim.warmup_epochs, self.warmup_epochs);
        if !resumed && self.warmup_epochs.is_none() {
            let warmup = default_warmup_epochs(c.optim.epochs);
            if warmup != c.optim.warmup_epochs {
                eprintln!(
                    "warm-up: {warmup} epochs, a tenth of the {}-epoch run (the paper's {PAPER_WARMUP_EPOCHS} needs at least {}; --warmup-epochs sets it)",
                    c.optim.epochs,
                    10 * PAPER_WARMUP_EPOCHS
                );
            }
            c.optim.warmup_epochs = warmup;
        }
        set(&mut c.checkpoint_every, self.checkpoint_every);
        set(&mut c.seed, self.seed);
        if let Some(v) = self.base_lr {
            c.optim.base_lr = v;
        }
        if let Some(v) = self.width {
            c.model.width = v;
        }
        if let Some(v) = self.ema_decay {
            c.optim.ema_decay = v;
        }
        if let Some(v) = self.representation {
            c.model.representation = v;
        }
        if let Some(v) = self.ema_schedule {
            c.optim.ema_schedule = v;
        }
        if let Some(v) = self.crop_size {
            c.augment.crop_size = v;
        }
        if let Some(v) = self.crop_boxes {
            c.augment.crop_boxes = v;
        }
        if let Some(v) = &self.preset {
            c.data.preset = v.clone();
        }
        Ok(c)
    }
}

/// The `aurl pretrain` command that trains `config` into `run`: its datasets and variant, and
/// each flag whose setting is not the paper's (where the command starts from). The settings
/// no flag reaches (LARS's momentum, eta and decay, the crops' scale and ratio) are the paper's
/// in every configuration aurl makes.
pub fn command_line(config: &PretrainConfig, run: &Path) -> CommandLine {
    let (c, p) = (config, PretrainConfig::paper(Vec::new(), Variant::Aurl));
    let mut line = CommandLine::aurl(&["pretrain"]).path("run", run);
    for d in &c.data.datasets {
        line = line.path("dataset", d);
    }
    line.changed("method", c.method.name(), p.method.name())
        .arg("variant", kebab(&c.augment.variant))
        .changed("preset", &c.data.preset, &p.data.preset)
        .changed("epochs", c.optim.epochs, p.optim.epochs)
        .changed("batch", c.optim.batch, p.optim.batch)
        .changed("base-lr", c.optim.base_lr, p.optim.base_lr)
        // Against the default for this run's length, which the command picks without the flag.
        .changed(
            "warmup-epochs",
            c.optim.warmup_epochs,
            default_warmup_epochs(c.optim.epochs),
        )
        .changed("width", c.model.width, p.model.width)
        .changed(
            "representation",
            kebab(&c.model.representation),
            kebab(&p.model.representation),
        )
        .changed("ema-decay", c.optim.ema_decay, p.optim.ema_decay)
        .changed(
            "ema-schedule",
            kebab(&c.optim.ema_schedule),
            kebab(&p.optim.ema_schedule),
        )
        .changed(
            "crop-size",
            kebab(&c.augment.crop_size),
            kebab(&p.augment.crop_size),
        )
        .changed(
            "crop-boxes",
            kebab(&c.augment.crop_boxes),
            kebab(&p.augment.crop_boxes),
        )
        .changed("seed", c.seed, p.seed)
        .changed("checkpoint-every", c.checkpoint_every, p.checkpoint_every)
}

/// `path` as an absolute path without `.` or `..`, so that a run names its data the same
/// whatever directory it is resumed from and however the path is spelled.
pub fn absolute(path: &std::path::Path) -> Result<PathBuf> {
    std::fs::canonicalize(path).with_context(|| format!("{}: not a directory here", path.display()))
}

pub fn run(args: PretrainArgs) -> Result<()> {
    let config = args.config()?;
    let device = args.device.device()?;
    let dir = RunDir::new(&args.run);
    let features = super::progress::counter("features", "episodes");
    let mut run = PretrainRun::open(
        dir.clone(),
        config,
        args.jobs,
        &super::progress::reporter(&features),
    )?;
    features.finish_and_clear();
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template("pretrain [{bar:40}] step {pos}/{len}, {msg}, ETA {eta}")
            .expect("the template is valid")
            .progress_chars("=> "),
    );
    let result = run.train(&device, &mut |p| {
        bar.set_length(p.total_steps as u64);
        bar.set_position(p.step as u64);
        bar.set_message(format!(
            "epoch {}, loss {:.4}, {:.1} samples/s",
            p.epoch, p.loss, p.samples_per_s
        ));
    });
    bar.finish_and_clear();
    // The curve so far, whether it ended or stopped.
    if let Err(e) = plot_pretraining_curve(&dir, &format!("{} loss", run.config.method.label())) {
        tracing::warn!("{}: {e}", dir.loss_plot().display());
    }
    let summary = result?;
    for damage in &summary.passed_over {
        eprintln!("warning: {damage}");
    }
    let from = if summary.resumed_from > 0 {
        format!(" (resumed at step {})", summary.resumed_from)
    } else {
        String::new()
    };
    println!(
        "{}: {} steps{from}, final loss {}; checkpoint {}",
        args.run.display(),
        summary.steps,
        summary
            .final_loss
            .map_or("(no step run)".into(), |l| format!("{l:.5}")),
        summary.checkpoint.display()
    );
    Ok(())
}
