//! A pretraining run's whole configuration, as `config.toml` spells it out: every default
//! written, so that the file alone says what ran, and a resumed run can tell whether it is
//! asked to go on with the same one. [`PretrainConfig::paper`] is the paper's schedule
//! (1 000 epochs, batch 1 024); smaller schedules are the same struct with other numbers.

use super::super::crop::CropConfig;
use super::super::ema::{Decay, DecaySchedule};
use super::super::lars::LarsConfig;
use super::super::method::SslMethod;
use super::super::schedule::WarmupCosine;
use super::super::views::{Boxes, Variant};
use aurl_models::{ByolConfig, EncoderConfig, Representation};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The crop's output size.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CropSize {
    /// (bands / 4, frames / 8), as the reference code crops.
    #[default]
    Reference,
    /// Back to the input's size, as torchvision's `RandomResizedCrop` defaults.
    SameSize,
}

/// By serde's names (`reference`, `same-size`), as `config.toml` spells them.
impl std::str::FromStr for CropSize {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        aurl_gym::parse_name(s)
    }
}

impl CropSize {
    pub fn config(self, bands: usize, frames: usize) -> CropConfig {
        match self {
            CropSize::Reference => CropConfig::reference(bands, frames),
            CropSize::SameSize => CropConfig::same_size(bands, frames),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataConfig {
    /// Dataset directories: one task, or (variant `all`) several.
    pub datasets: Vec<PathBuf>,
    /// The feature preset (`aurl features --preset`).
    pub preset: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// The encoder's width multiplier (1: the paper's).
    pub width: f64,
    /// Where BYOL's projector reads the encoder.
    pub representation: Representation,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimConfig {
    pub epochs: usize,
    pub batch: usize,
    /// The learning rate is `base_lr x batch / 256` at the warm-up's end.
    pub base_lr: f64,
    pub warmup_epochs: usize,
    pub momentum: f64,
    pub eta: f64,
    pub weight_decay: f64,
    pub ema_decay: f64,
    pub ema_schedule: DecaySchedule,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AugmentConfig {
    pub variant: Variant,
    pub crop_size: CropSize,
    pub crop_boxes: Boxes,
    pub scale: (f64, f64),
    pub ratio: (f64, f64),
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PretrainConfig {
    /// Seeds the initial networks, the data order, the same-action pairs and every crop.
    pub seed: u64,
    /// A checkpoint every this many steps (and at the end).
    pub checkpoint_every: usize,
    /// The self-supervised method (`byol`, the paper's, where a file written before methods
    /// were named has none).
    #[serde(default)]
    pub method: SslMethod,
    pub data: DataConfig,
    pub model: ModelConfig,
    pub optim: OptimConfig,
    pub augment: AugmentConfig,
}

/// The paper's warm-up, epochs.
pub const PAPER_WARMUP_EPOCHS: usize = 10;

/// The warm-up a run of `epochs` epochs gets when none is asked for: the paper's 10 epochs
/// where they are at most a tenth of the run, a tenth of the run (rounded down) otherwise, so
/// that a short run still reaches its peak rate early and spends the rest decaying; under 10
/// epochs that is none, and the rate starts at its peak.
pub fn default_warmup_epochs(epochs: usize) -> usize {
    PAPER_WARMUP_EPOCHS.min(epochs / 10)
}

impl PretrainConfig {
    /// The paper's: 1 000 epochs at batch 1 024, LARS at base rate 0.2 with 10 warm-up epochs,
    /// the target at decay 0.99 every step, the reference code's crops, the full-width encoder
    /// with BYOL on the pooled features.
    pub fn paper(datasets: Vec<PathBuf>, variant: Variant) -> Self {
        let lars = LarsConfig::new();
        PretrainConfig {
            seed: 0,
            checkpoint_every: 100,
            method: SslMethod::Byol,
            data: DataConfig {
                datasets,
                preset: "paper".into(),
            },
            model: ModelConfig {
                width: 1.0,
                representation: Representation::Pooled,
            },
            optim: OptimConfig {
                epochs: 1000,
                batch: 1024,
                base_lr: 0.2,
                warmup_epochs: PAPER_WARMUP_EPOCHS,
                momentum: lars.momentum,
                eta: lars.eta,
                weight_decay: lars.weight_decay,
                ema_decay: 0.99,
                ema_schedule: DecaySchedule::Constant,
            },
            augment: AugmentConfig {
                variant,
                crop_size: CropSize::Reference,
                crop_boxes: Boxes::PerSample,
                scale: (0.08, 1.0),
                ratio: (0.75, 4.0 / 3.0),
            },
        }
    }

    /// What makes no run, each naming its field.
    pub fn check(&self) -> Result<(), String> {
        let o = &self.optim;
        let a = &self.augment;
        let paper = Self::paper(Vec::new(), a.variant).optim;
        let problems = [
            (
                self.method == SslMethod::SimSiam
                    && (o.ema_decay != paper.ema_decay || o.ema_schedule != paper.ema_schedule),
                "optim.ema_decay, optim.ema_schedule: SimSiam has no target network to average; leave them at BYOL's defaults",
            ),
            (self.data.datasets.is_empty(), "data.datasets: none given"),
            (
                a.variant.pools_tasks() != (self.data.datasets.len() > 1),
                "data.datasets: variant all pretrains on several tasks' datasets, the others on one",
            ),
            (o.epochs == 0, "optim.epochs: at least 1"),
            (
                o.warmup_epochs > 0 && o.warmup_epochs >= o.epochs,
                "optim.warmup_epochs: fewer than optim.epochs (else the rate never reaches its peak and never decays; 0 starts at the peak)",
            ),
            (
                a.variant.pools_tasks() && a.crop_boxes == Boxes::PerBatch,
                "augment.crop_boxes: per-batch needs clips of one length, and variant all mixes tasks of several",
            ),
            (
                o.batch < 2,
                "optim.batch: at least 2 (BatchNorm needs two samples)",
            ),
            (
                !(o.base_lr.is_finite() && o.base_lr > 0.0),
                "optim.base_lr: a positive number",
            ),
            (
                !(0.0..=1.0).contains(&o.ema_decay),
                "optim.ema_decay: in [0, 1]",
            ),
            (
                !(o.momentum.is_finite() && (0.0..1.0).contains(&o.momentum)),
                "optim.momentum: in [0, 1)",
            ),
            (
                !(o.eta.is_finite() && o.eta > 0.0),
                "optim.eta: a positive number",
            ),
            (
                !(o.weight_decay.is_finite() && o.weight_decay >= 0.0),
                "optim.weight_decay: zero or more",
            ),
            (
                !(self.model.width.is_finite()
                    && self.model.width > 0.0
                    && self.model.width <= 4.0),
                "model.width: in (0, 4]",
            ),
            (self.checkpoint_every == 0, "checkpoint_every: at least 1"),
            (
                !(0.0 < a.scale.0 && a.scale.0 <= a.scale.1 && a.scale.1 <= 1.0),
                "augment.scale: 0 < low <= high <= 1",
            ),
            (
                !(0.0 < a.ratio.0 && a.ratio.0 <= a.ratio.1 && a.ratio.1.is_finite()),
                "augment.ratio: 0 < low <= high",
            ),
        ];
        match problems.iter().find(|(bad, _)| *bad) {
            Some((_, why)) => Err(why.to_string()),
            None => Ok(()),
        }
    }

    pub fn lars(&self) -> LarsConfig {
        LarsConfig::new()
            .with_momentum(self.optim.momentum)
            .with_eta(self.optim.eta)
            .with_weight_decay(self.optim.weight_decay)
    }

    pub fn schedule(&self, steps_per_epoch: usize) -> WarmupCosine {
        WarmupCosine {
            peak: self.optim.base_lr * self.optim.batch as f64 / 256.0,
            warmup_steps: self.optim.warmup_epochs * steps_per_epoch,
            total_steps: self.optim.epochs * steps_per_epoch,
        }
    }

    pub fn decay(&self, steps_per_epoch: usize) -> Decay {
        Decay {
            base: self.optim.ema_decay,
            schedule: self.optim.ema_schedule,
            total_steps: self.optim.epochs * steps_per_epoch,
        }
    }

    pub fn byol(&self, microphones: usize) -> ByolConfig {
        ByolConfig {
            encoder: EncoderConfig {
                in_channels: microphones,
                width: self.model.width,
            },
            representation: self.model.representation,
        }
    }

    /// The crop for clips of `bands` x `frames` (the pool's shortest), if the variant crops.
    pub fn crop(&self, bands: usize, frames: usize) -> Option<CropConfig> {
        self.augment.variant.crops().then(|| CropConfig {
            scale: self.augment.scale,
            ratio: self.augment.ratio,
            ..self.augment.crop_size.config(bands, frames)
        })
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a configuration serialises")
    }

    pub fn from_toml(text: &str) -> Result<Self, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    /// `text` with every default spelled out, as today's code writes it (a file written before
    /// a field existed gains it), or as it is where it does not parse.
    pub fn canonical(text: &str) -> String {
        Self::from_toml(text).map_or_else(|_| text.to_string(), |c| c.to_toml())
    }
}

/// The dotted keys where two configurations differ, as their TOML spells them.
pub fn differences(a: &str, b: &str) -> Vec<String> {
    fn walk(prefix: &str, a: &toml::Value, b: &toml::Value, out: &mut Vec<String>) {
        match (a, b) {
            (toml::Value::Table(x), toml::Value::Table(y)) => {
                let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
                for k in keys {
                    let p = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    match (x.get(k), y.get(k)) {
                        (Some(u), Some(v)) => walk(&p, u, v, out),
                        _ => out.push(p),
                    }
                }
            }
            _ if a != b => out.push(format!("{prefix} ({a} against {b})")),
            _ => {}
        }
    }
    let (Ok(a), Ok(b)) = (a.parse::<toml::Table>(), b.parse::<toml::Table>()) else {
        return vec!["(the file does not parse)".into()];
    };
    let mut out = Vec::new();
    walk("", &toml::Value::Table(a), &toml::Value::Table(b), &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Row by row: the warm-up of a run of so many epochs, when none is asked for.
    #[test]
    fn a_short_run_warms_up_for_a_tenth_of_it_and_a_long_one_for_the_papers_ten() {
        for (epochs, warmup) in [
            (1, 0),
            (3, 0),
            (9, 0),
            (10, 1),
            (55, 5),
            (99, 9),
            (100, 10),
            (1000, 10),
        ] {
            assert_eq!(default_warmup_epochs(epochs), warmup, "{epochs} epochs");
            let mut c = PretrainConfig::paper(vec!["d".into()], Variant::Aurl);
            c.optim.epochs = epochs;
            c.optim.warmup_epochs = warmup;
            assert!(c.check().is_ok(), "{epochs} epochs: {:?}", c.check());
        }
    }

    #[test]
    fn the_paper_s_configuration_round_trips_through_toml_with_every_default_spelled_out() {
        let c = PretrainConfig::paper(vec!["data/hitting".into()], Variant::Aurl);
        c.check().unwrap();
        let text = c.to_toml();
        for key in [
            "epochs = 1000",
            "batch = 1024",
            "ema_decay = 0.99",
            "variant = \"aurl\"",
            "method = \"byol\"",
        ] {
            assert!(text.contains(key), "{key} in\n{text}");
        }
        assert_eq!(PretrainConfig::from_toml(&text).unwrap(), c);
        let mut other = c.clone();
        other.optim.epochs = 5;
        other.model.width = 0.25;
        let d = differences(&text, &other.to_toml());
        assert_eq!(d.len(), 2, "{d:?}");
        assert!(d[0].starts_with("model.width (1.0 against 0.25)"), "{d:?}");
        assert!(d[1].starts_with("optim.epochs"), "{d:?}");
    }

    /// A file written before methods were named is BYOL's, and spelled out it is the
    /// configuration of today's BYOL run.
    #[test]
    fn a_configuration_without_a_method_is_byol_s() {
        let c = PretrainConfig::paper(vec!["d".into()], Variant::Aurl);
        let text = c.to_toml();
        let old: String = text
            .lines()
            .filter(|l| !l.starts_with("method = "))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_ne!(old, text);
        assert_eq!(PretrainConfig::from_toml(&old).unwrap(), c);
        assert_eq!(PretrainConfig::canonical(&old), text);
        let mut simsiam = c.clone();
        simsiam.method = SslMethod::SimSiam;
        let d = differences(&PretrainConfig::canonical(&old), &simsiam.to_toml());
        assert_eq!(d, ["method (\"byol\" against \"simsiam\")"], "{d:?}");
    }

    #[test]
    fn configurations_that_make_no_run_name_their_field() {
        let base = PretrainConfig::paper(vec!["d".into()], Variant::Aurl);
        type Change = fn(&mut PretrainConfig);
        let rows: [(Change, &str); 7] = [
            (
                |c| {
                    c.method = SslMethod::SimSiam;
                    c.optim.ema_decay = 0.996;
                },
                "optim.ema_decay",
            ),
            (|c| c.optim.batch = 1, "optim.batch"),
            (|c| c.optim.base_lr = f64::NAN, "optim.base_lr"),
            (|c| c.augment.variant = Variant::All, "data.datasets"),
            (|c| c.model.width = 0.0, "model.width"),
            (|c| c.augment.scale = (0.5, 0.1), "augment.scale"),
            (|c| c.optim.epochs = 5, "optim.warmup_epochs"),
        ];
        for (change, field) in rows {
            let mut c = base.clone();
            change(&mut c);
            assert!(c.check().unwrap_err().starts_with(field), "{field}");
        }
    }
}
