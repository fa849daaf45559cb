//! [`Protocol::checked`]: every setting a stage reads, checked before the first stage, so that
//! what a stage's own command would refuse hours into a run (a single repeat, which leaves the
//! rollouts, the last stage, no scale) is refused at once, by `--plan` and by a run alike.
//! Where the learn crate states a range in a public function (the collection's bounds, a
//! pretraining configuration's check, the search's), the check is that function's; the range
//! it keeps private (an evaluation's configuration check) is restated here, once.
//! Each refusal is `FIELD = VALUE: the allowed range`, FIELD as `protocol.json` spells it.

use super::{Protocol, pretrain_config, variant_name};
use anyhow::{Result, anyhow, bail};
use aurl_learn::dataset::limits;
use aurl_learn::features::PRESETS;
use aurl_learn::train::method::SslMethod;
use aurl_learn::train::views::Variant;
use std::collections::BTreeSet;
use std::path::PathBuf;

/// The fewest repeats of an action: the rollouts put each distance on the scale of the
/// distances between repeats of one test action, and the Act and AA variants pair two
/// recordings of an action.
pub const MIN_REPEATS: usize = 2;

/// The most epochs of any training stage: a thousand times the paper's BYOL schedule, and a
/// bound on the steps' arithmetic (epochs x steps per epoch), which no stage bounds itself.
pub const MAX_EPOCHS: usize = 1_000_000;

/// Evaluations and BYOL take at least two samples a batch (BatchNorm's statistics; learn's
/// `EvalConfig` and `PretrainConfig` checks).
const MIN_BATCH: usize = 2;

/// `within` (learn's bounded count, `FIELD = VALUE: must be within MIN..=MAX`) as an error.
fn within(field: &str, value: usize, min: usize, max: usize) -> Result<()> {
    limits::within(field, value, min, max).map_err(anyhow::Error::msg)
}

/// A count with no upper bound but memory.
fn at_least(field: &str, value: usize, min: usize) -> Result<()> {
    if value < min {
        bail!("{field} = {value}: at least {min}");
    }
    Ok(())
}

/// A learning rate: what learn's `EvalConfig` check takes (private there).
fn rate(field: &str, value: f64) -> Result<()> {
    if !(value.is_finite() && value > 0.0) {
        bail!("{field} = {value}: a finite number above 0");
    }
    Ok(())
}

/// Values given at most once each (a repeated one would run its stages twice and give Table 1
/// two rows of one seed, refused only at the end).
fn once<T: Ord + std::fmt::Debug>(field: &str, values: &[T]) -> Result<()> {
    let mut seen = BTreeSet::new();
    if !values.iter().all(|v| seen.insert(v)) {
        bail!("{field} = {values:?}: each at most once");
    }
    Ok(())
}

impl Protocol {
    /// The protocol with its tasks under their canonical names, checked whole before any
    /// stage runs: every field, within the range the stage that reads it takes, and what would
    /// fail late (a scaling size the split cannot give, a batch larger than its data) fails
    /// first.
    pub fn checked(&self) -> Result<Protocol> {
        let mut p = self.clone();
        if p.tasks.is_empty() {
            bail!("tasks = []: at least one task");
        }
        p.tasks = p
            .tasks
            .iter()
            .map(|t| {
                t.parse::<aurl_gym::TaskId>()
                    .map(|id| id.name().to_string())
                    .map_err(|e| anyhow!("tasks = {:?}: {e}", self.tasks))
            })
            .collect::<Result<_>>()?;
        once("tasks", &p.tasks)?;
        if p.seeds.is_empty() {
            bail!("seeds = []: at least one seed");
        }
        once("seeds", &p.seeds)?;
        once(
            "variants",
            &p.variants
                .iter()
                .map(|&v| variant_name(v))
                .collect::<Vec<_>>(),
        )?;
        once(
            "beyond",
            &p.beyond.iter().map(|m| m.name()).collect::<Vec<_>>(),
        )?;
        if let Some(paper_s) = p.beyond.iter().find(|m| m.is_paper_s()) {
            bail!(
                "beyond = {:?}: {} is the paper's method, which `variants` runs",
                p.beyond.iter().map(|m| m.name()).collect::<Vec<_>>(),
                paper_s.name()
            );
        }

        // Collection and split: what the rollouts need of the repeats, then `aurl collect`'s
        // bounds.
        if !(MIN_REPEATS..=limits::MAX_REPEATS).contains(&p.repeats) {
            bail!(
                "repeats = {}: must be within {MIN_REPEATS}..={} (the rollouts' scale is the distance between repeats of an action)",
                p.repeats,
                limits::MAX_REPEATS
            );
        }
        limits::check_plan(p.actions, p.repeats, 1, ["actions", "repeats"])
            .map_err(anyhow::Error::msg)?;
        if p.test_actions == 0 || p.test_actions >= p.actions {
            bail!(
                "test_actions = {}: must be within 1..={} (at least 1 and fewer than the {} actions)",
                p.test_actions,
                p.actions - 1,
                p.actions
            );
        }
        let train = p.actions - p.test_actions;
        p.scaling_sizes.sort_unstable();
        p.scaling_sizes.dedup();
        if let Some(&n) = p.scaling_sizes.iter().find(|&&n| n == 0 || n >= train) {
            bail!(
                "scaling_sizes = {:?}: each within 1..={} (fewer than the {train} train actions: the whole train split is the figure's last point already); {n} is not",
                self.scaling_sizes,
                train - 1
            );
        }
        // The stages' commands take a preset by the names `--preset` lists (not
        // `Preset::named`'s aliases), so that each command the report prints parses.
        if !PRESETS.contains(&p.preset.as_str()) {
            bail!("preset = {:?}: one of {}", p.preset, PRESETS.join(", "));
        }

        // Pretraining: each variant's configuration by learn's own check (the width is the
        // evaluations' too, where learn's check has the same range), every field checked even
        // where no variant pretrains; then its batch against the clips its pool holds.
        let mut variants = vec![Variant::Aurl];
        variants.extend(p.variants.iter().filter(|&&v| v != Variant::Aurl));
        for &variant in &variants {
            let datasets: Vec<PathBuf> = if variant.pools_tasks() {
                p.tasks.iter().map(PathBuf::from).collect()
            } else {
                vec![PathBuf::from(&p.tasks[0])]
            };
            let config = pretrain_config(&p, datasets, SslMethod::Byol, variant, p.seeds[0]);
            config
                .check()
                .map_err(|why| p.pretrain_refusal(variant, &why))?;
            let pool = p.pretrain_clips(variant);
            if p.pretrain_batch > pool {
                bail!(
                    "pretrain_batch = {}: must be within {MIN_BATCH}..={pool} (a BYOL epoch is whole batches of the {pool} clips variant {} pretrains on)",
                    p.pretrain_batch,
                    variant_name(variant)
                );
            }
        }
        within("pretrain_epochs", p.pretrain_epochs, 1, MAX_EPOCHS)?;

        // Evaluations: learn's `EvalConfig` check (private there) for the probe's and Sup's
        // settings; Sup and Sup+Aug also take no batch larger than the train split (learn's
        // `SupervisedError::BatchTooLarge`; the data-scaling points' batches are cut to their
        // clips already).
        within("probe_epochs", p.probe_epochs, 1, MAX_EPOCHS)?;
        at_least("probe_batch", p.probe_batch, MIN_BATCH)?;
        rate("probe_lr", p.probe_lr)?;
        within("supervised_epochs", p.supervised_epochs, 1, MAX_EPOCHS)?;
        let train_clips = train * p.repeats;
        if !(MIN_BATCH..=train_clips).contains(&p.supervised_batch) {
            bail!(
                "supervised_batch = {}: must be within {MIN_BATCH}..={train_clips} (at most the train split's {train_clips} clips, which Sup trains on)",
                p.supervised_batch
            );
        }
        rate("supervised_lr", p.supervised_lr)?;

        // The search: learn's `SearchConfig` check, under the protocol's field.
        p.search.check().map_err(|why| anyhow!("search.{why}"))?;

        // The pretrained baselines' weights: there, named by an absolute path (every stage
        // reads them from its own directory).
        if let Some(weights) = &p.video_weights
            && !(weights.is_absolute() && weights.is_file())
        {
            bail!(
                "video_weights = {:?}: no such file, or not an absolute path (torchvision's ResNet-18 ImageNet weights; \"Evaluation\" in the README)",
                weights
            );
        }
        if let Some(weights) = &p.audio_weights
            && !(weights.is_absolute() && weights.exists())
        {
            bail!(
                "audio_weights = {:?}: no such file or directory, or not an absolute path (data2vec-audio-base's snapshot or weights; \"Evaluation\" in the README)",
                weights
            );
        }
        Ok(p)
    }

    /// Learn's refusal of a pretraining configuration, which names the configuration's field,
    /// under the protocol field that set it and with its value.
    fn pretrain_refusal(&self, variant: Variant, why: &str) -> anyhow::Error {
        let (field, range) = why.split_once(": ").unwrap_or(("", why));
        let (name, value) = match field {
            "model.width" => ("width", self.width.to_string()),
            "optim.epochs" => ("pretrain_epochs", self.pretrain_epochs.to_string()),
            "optim.batch" => ("pretrain_batch", self.pretrain_batch.to_string()),
            "optim.warmup_epochs" => (
                "warmup_epochs",
                format!(
                    "{} with pretrain_epochs {}",
                    self.warmup_epochs, self.pretrain_epochs
                ),
            ),
            "data.datasets" => (
                "variants",
                format!(
                    "{:?} with tasks {:?}",
                    self.variants
                        .iter()
                        .map(|&v| variant_name(v))
                        .collect::<Vec<_>>(),
                    self.tasks
                ),
            ),
            _ => {
                return anyhow!(
                    "the pretraining of variant {}: {why}",
                    variant_name(variant)
                );
            }
        };
        anyhow!("{name} = {value}: {range} (the pretraining's {field})")
    }
}
