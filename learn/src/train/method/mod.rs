//! The seam where a self-supervised method plugs in. A method is an [`Objective`]: its
//! networks, the loss it takes on a batch of two views, and what follows the optimiser's step
//! (BYOL's target, a moving average of the online network). The rest of a pretraining run is
//! shared by every method: the two views of each clip (the paper's four variants,
//! [`super::views`]), LARS and its warm-up-cosine rate, checkpoints and resuming, metrics.
//!
//! A new method is one file here, implementing [`Objective`], and its registration: a variant
//! of [`SslMethod`] with its arms in [`SslMethod::init`] and [`SslMethod::load`] (the compiler
//! names each). `aurl pretrain --method` and the protocol then offer it. Methods that take more
//! than two views (multi-crop) are not served by this seam: a run draws two.

pub mod byol;
pub mod simsiam;

use super::checkpoint::CheckpointError;
use super::ema::{Decay, EmaError};
use aurl_models::{ByolConfig, ResNetish18};
use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;
use strum::{EnumCount, VariantArray};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum MethodError {
    #[error("BYOL's target update: {0}")]
    Ema(#[from] EmaError),
    #[error("checkpoint: {0}")]
    Checkpoint(#[from] CheckpointError),
}

/// A self-supervised objective over two views of each clip, holding its networks.
pub trait Objective: Send {
    /// The loss of a batch of two views, each (batch, microphones, bands, frames); its
    /// gradient reaches only the networks the optimiser trains.
    fn loss(&self, view_1: Tensor<4>, view_2: Tensor<4>) -> Tensor<1>;

    /// Moves the trained networks down `loss`'s gradient (`optim` at rate `lr`), then updates
    /// what follows them at step `step`. Returns the target's decay where there is a target.
    fn update(
        &mut self,
        loss: Tensor<1>,
        optim: &mut ModuleOptimizer,
        lr: f64,
        step: usize,
    ) -> Result<Option<f64>, MethodError>;

    /// Writes every network to the safetensors file `path`, under the reference model's names
    /// (`checkpoint`), with `metadata`.
    fn save(&self, path: &Path, metadata: HashMap<String, String>) -> Result<(), MethodError>;

    /// The encoder that the evaluation reads (the online network's).
    fn encoder(&self) -> &ResNetish18;

    /// The online projection of `x`, (batch, 256): what the loss compares, and where a
    /// collapse to one point shows first.
    fn project(&self, x: Tensor<4>) -> Tensor<2>;
}

/// `module` moved down `loss`'s gradient by `optim` at rate `lr`: the step every method's
/// trained networks take.
pub fn descend<M: Module>(optim: &mut ModuleOptimizer, lr: f64, module: M, loss: Tensor<1>) -> M {
    let grads = GradientsParams::from_grads(loss.backward(), &module);
    optim.step(lr, module, grads)
}

/// The registered methods, by their names on the command line and in a run's `config.toml`.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    EnumCount,
    VariantArray,
)]
#[serde(rename_all = "kebab-case")]
pub enum SslMethod {
    /// BYOL (Grill et al., 2020), the paper's.
    #[default]
    Byol,
    /// SimSiam (Chen and He, 2021): BYOL's networks without the target.
    #[serde(rename = "simsiam")]
    SimSiam,
}

impl SslMethod {
    /// Its name, as `--method` and `config.toml` spell it.
    pub fn name(self) -> &'static str {
        match self {
            SslMethod::Byol => "byol",
            SslMethod::SimSiam => "simsiam",
        }
    }

    /// Its label in tables and figures.
    pub fn label(self) -> &'static str {
        match self {
            SslMethod::Byol => "BYOL",
            SslMethod::SimSiam => "SimSiam",
        }
    }

    /// Whether the paper ran it.
    pub fn is_paper_s(self) -> bool {
        self == SslMethod::Byol
    }

    /// Fresh networks of shape `networks` on `device` (an autodiff device), drawn from `seed`
    /// the same on every device. `decay` is the target's, where the method has a target.
    pub fn init(
        self,
        networks: &ByolConfig,
        decay: Decay,
        device: &Device,
        seed: u64,
    ) -> Result<Box<dyn Objective>, MethodError> {
        Ok(match self {
            SslMethod::Byol => Box::new(byol::Byol::new(networks, decay, device, seed)?),
            SslMethod::SimSiam => Box::new(simsiam::SimSiam::new(networks, device, seed)),
        })
    }

    /// The networks [`Objective::save`] wrote to `path`.
    pub fn load(
        self,
        networks: &ByolConfig,
        decay: Decay,
        device: &Device,
        path: &Path,
    ) -> Result<Box<dyn Objective>, MethodError> {
        Ok(match self {
            SslMethod::Byol => Box::new(byol::Byol::load(networks, decay, device, path)?),
            SslMethod::SimSiam => Box::new(simsiam::SimSiam::load(networks, device, path)?),
        })
    }
}

impl std::fmt::Display for SslMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for SslMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        aurl_gym::parse_name(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names are serde's, both ways, and every variant has its own.
    #[test]
    fn names_are_the_configuration_s_and_parse_back() {
        let names: Vec<&str> = SslMethod::VARIANTS.iter().map(|m| m.name()).collect();
        assert_eq!(names, ["byol", "simsiam"]);
        assert_eq!(SslMethod::COUNT, names.len());
        for &m in SslMethod::VARIANTS {
            assert_eq!(
                serde_json::to_value(m).unwrap(),
                serde_json::json!(m.name())
            );
            assert_eq!(m.name().parse::<SslMethod>(), Ok(m));
        }
        let err = "vicreg".parse::<SslMethod>().unwrap_err();
        assert!(err.contains("vicreg") && err.contains("simsiam"), "{err}");
    }
}
