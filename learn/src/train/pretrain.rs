//! One BYOL optimisation step, as the reference code takes it: the online network predicts,
//! from each view, the target's projection of the other; the symmetric loss's gradient moves
//! the online network by LARS at the schedule's rate; then the target takes its moving
//! average of the online network (decay 0.99, every step). A loss that is not a finite number
//! stops training at the step that made it, before anything is updated with it.

use super::byol::symmetric_loss;
use super::checkpoint::{self, CheckpointError};
use super::ema::{self, Decay};
use super::lars::LarsConfig;
use super::schedule::WarmupCosine;
use aurl_models::{ByolConfig, Online, Target, seeded};
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use std::collections::HashMap;
use std::path::Path;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum PretrainError {
    #[error("step {step}: the BYOL loss is {loss}; training stopped before applying it")]
    NotFinite { step: usize, loss: f32 },
    #[error("step {step}: the two views' batches differ: {first:?} and {second:?}")]
    Views {
        step: usize,
        first: Vec<usize>,
        second: Vec<usize>,
    },
    #[error("BYOL's target update: {0}")]
    Ema(#[from] ema::EmaError),
    #[error("checkpoint: {0}")]
    Checkpoint(#[from] CheckpointError),
    #[error("{path}: the optimiser's state: {detail}")]
    Optimiser { path: String, detail: String },
}

/// A checkpoint directory's files.
pub const MODEL_FILE: &str = "model.safetensors";
pub const OPTIMISER_FILE: &str = "optimiser.bpk";

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    pub step: usize,
    pub loss: f32,
    pub lr: f64,
    pub decay: f64,
}

/// The online and target networks, their optimiser and the step count.
pub struct Pretrainer {
    pub online: Online,
    pub target: Target,
    optim: ModuleOptimizer,
    schedule: WarmupCosine,
    /// The target's decay (0.99 in the reference code, every step).
    decay: Decay,
    step: usize,
}

impl Pretrainer {
    /// Fresh networks on `device` (an autodiff device), drawn from `seed` the same on every
    /// device; the target a copy of the online one.
    pub fn new(
        config: &ByolConfig,
        lars: &LarsConfig,
        schedule: WarmupCosine,
        decay: Decay,
        device: &Device,
        seed: u64,
    ) -> Result<Self, PretrainError> {
        let online = seeded(device, seed, |host| config.init_online(host));
        let target = ema::update(config.init_target(device), &online, 0.0)?;
        Ok(Pretrainer {
            online,
            target,
            optim: lars.init(),
            schedule,
            decay,
            step: 0,
        })
    }

    /// Networks, optimiser state and step as [`Pretrainer::save`] left them in `dir`.
    pub fn restore(
        config: &ByolConfig,
        lars: &LarsConfig,
        schedule: WarmupCosine,
        decay: Decay,
        device: &Device,
        dir: &Path,
        step: usize,
    ) -> Result<Self, PretrainError> {
        let (online, target, _) = checkpoint::load(
            &dir.join(MODEL_FILE),
            config.init_online(device),
            config.init_target(device),
        )?;
        let path = dir.join(OPTIMISER_FILE);
        let optim = lars
            .init()
            .load(&path)
            .map_err(|e| PretrainError::Optimiser {
                path: path.display().to_string(),
                detail: format!("{e:?}"),
            })?;
        Ok(Pretrainer {
            online,
            target,
            optim,
            schedule,
            decay,
            step,
        })
    }

    /// Writes the networks (under the reference's names, with `metadata`) and the optimiser's
    /// state into `dir`, which exists.
    pub fn save(&self, dir: &Path, metadata: HashMap<String, String>) -> Result<(), PretrainError> {
        checkpoint::save(&dir.join(MODEL_FILE), &self.online, &self.target, metadata)?;
        let path = dir.join(OPTIMISER_FILE);
        self.optim
            .save(&path)
            .map_err(|e| PretrainError::Optimiser {
                path: path.display().to_string(),
                detail: format!("{e:?}"),
            })
    }

    pub fn steps_done(&self) -> usize {
        self.step
    }

    /// One step on a batch of two views, each (batch, microphones, bands, frames).
    pub fn step(
        &mut self,
        view_1: Tensor<4>,
        view_2: Tensor<4>,
    ) -> Result<StepReport, PretrainError> {
        let (a, b) = (view_1.dims(), view_2.dims());
        if a[0] != b[0] || a[1] != b[1] {
            return Err(PretrainError::Views {
                step: self.step,
                first: a.to_vec(),
                second: b.to_vec(),
            });
        }
        let loss = symmetric_loss(
            self.online.forward(view_1.clone()),
            self.online.forward(view_2.clone()),
            self.target.forward(view_1),
            self.target.forward(view_2),
        );
        let value = super::scalar(&loss);
        if !value.is_finite() {
            return Err(PretrainError::NotFinite {
                step: self.step,
                loss: value,
            });
        }
        let grads = GradientsParams::from_grads(loss.backward(), &self.online);
        let lr = self.schedule.at(self.step);
        self.online = self.optim.step(lr, self.online.clone(), grads);
        let decay = self.decay.at(self.step);
        self.target = ema::update(self.target.clone(), &self.online, decay)?;
        let report = StepReport {
            step: self.step,
            loss: value,
            lr,
            decay,
        };
        self.step += 1;
        Ok(report)
    }
}
