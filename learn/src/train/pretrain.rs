//! One pretraining step of a self-supervised method ([`super::method`]), as the reference code
//! takes BYOL's: the method's loss on two views; its gradient moves the trained networks by
//! LARS at the schedule's rate; then what follows them (BYOL's target) is updated. A loss that
//! is not a finite number stops training at the step that made it, before anything is updated
//! with it.

use super::lars::LarsConfig;
use super::method::{MethodError, Objective, SslMethod};
use super::schedule::WarmupCosine;
use crate::train::ema::Decay;
use aurl_models::{ByolConfig, ResNetish18};
use burn::optim::ModuleOptimizer;
use burn::tensor::{Device, Tensor};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum PretrainError {
    #[error(
        "step {step}: the {} loss is {loss}; training stopped before applying it",
        method.label()
    )]
    NotFinite {
        method: SslMethod,
        step: usize,
        loss: f32,
    },
    #[error("step {step}: the two views' batches differ: {first:?} and {second:?}")]
    Views {
        step: usize,
        first: Vec<usize>,
        second: Vec<usize>,
    },
    #[error(transparent)]
    Method(#[from] MethodError),
    #[error("{}: the optimiser's state: {detail}", path.display())]
    Optimiser { path: PathBuf, detail: String },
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
    /// The target's decay, for a method with a target.
    pub decay: Option<f64>,
}

/// A method's networks, their optimiser and the step count.
pub struct Pretrainer {
    method: SslMethod,
    objective: Box<dyn Objective>,
    optim: ModuleOptimizer,
    schedule: WarmupCosine,
    step: usize,
}

impl Pretrainer {
    /// Fresh networks of `method` on `device` (an autodiff device), drawn from `seed` the same
    /// on every device. `decay` is the target's, for a method with a target.
    pub fn new(
        method: SslMethod,
        networks: &ByolConfig,
        lars: &LarsConfig,
        schedule: WarmupCosine,
        decay: Decay,
        device: &Device,
        seed: u64,
    ) -> Result<Self, PretrainError> {
        Ok(Pretrainer {
            method,
            objective: method.init(networks, decay, device, seed)?,
            optim: lars.init(),
            schedule,
            step: 0,
        })
    }

    /// Networks, optimiser state and step as [`Pretrainer::save`] left them in `dir`.
    #[allow(clippy::too_many_arguments)]
    pub fn restore(
        method: SslMethod,
        networks: &ByolConfig,
        lars: &LarsConfig,
        schedule: WarmupCosine,
        decay: Decay,
        device: &Device,
        dir: &Path,
        step: usize,
    ) -> Result<Self, PretrainError> {
        let objective = method.load(networks, decay, device, &dir.join(MODEL_FILE))?;
        let path = dir.join(OPTIMISER_FILE);
        let optim = lars
            .init()
            .load(&path)
            .map_err(|e| PretrainError::Optimiser {
                path: path.clone(),
                detail: format!("{e:?}"),
            })?;
        Ok(Pretrainer {
            method,
            objective,
            optim,
            schedule,
            step,
        })
    }

    /// Writes the networks (under the reference's names, with `metadata`) and the optimiser's
    /// state into `dir`, which exists.
    pub fn save(&self, dir: &Path, metadata: HashMap<String, String>) -> Result<(), PretrainError> {
        self.objective.save(&dir.join(MODEL_FILE), metadata)?;
        let path = dir.join(OPTIMISER_FILE);
        self.optim
            .save(&path)
            .map_err(|e| PretrainError::Optimiser {
                path: path.clone(),
                detail: format!("{e:?}"),
            })
    }

    pub fn steps_done(&self) -> usize {
        self.step
    }

    /// The encoder being trained.
    pub fn encoder(&self) -> &ResNetish18 {
        self.objective.encoder()
    }

    /// The online projection of `x`, (batch, 256).
    pub fn project(&self, x: Tensor<4>) -> Tensor<2> {
        self.objective.project(x)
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
        let loss = self.objective.loss(view_1, view_2);
        let value = super::scalar(&loss);
        if !value.is_finite() {
            return Err(PretrainError::NotFinite {
                method: self.method,
                step: self.step,
                loss: value,
            });
        }
        let lr = self.schedule.at(self.step);
        let decay = self
            .objective
            .update(loss, &mut self.optim, lr, self.step)?;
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
