//! BYOL's target update: every target parameter becomes `decay x itself + (1 - decay) x the
//! online parameter of the same module path`, after each step. Parameters only: a BatchNorm's
//! running statistics are buffers, which BYOL does not average (and which burn visits as
//! tensors like any other; they are told apart by name). The new values are detached, so that
//! no gradient ever reaches the target.

use aurl_models::params::{is_running_statistic, named_tensors};
use burn::module::{Module, ModuleMapper, Param};
use burn::tensor::Tensor;
use std::collections::HashMap;
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum EmaError {
    #[error("the target's {0} has no online counterpart: the two networks differ")]
    Missing(String),
    #[error("the target's {path} is {target:?}, the online network's {online:?}")]
    Shape {
        path: String,
        target: Vec<usize>,
        online: Vec<usize>,
    },
    #[error("a decay of {0}: BYOL's is in [0, 1]")]
    Decay(f64),
}

/// The float parameters of a module by path, flattened, detached, with their shapes.
fn parameters<M: Module>(module: &M) -> HashMap<String, (Tensor<1>, Vec<usize>)> {
    named_tensors(module)
        .into_iter()
        .filter(|t| !t.running)
        .map(|t| (t.path, (t.value.detach(), t.shape)))
        .collect()
}

struct Average<'a> {
    path: Vec<String>,
    online: &'a HashMap<String, (Tensor<1>, Vec<usize>)>,
    decay: f64,
    error: Option<EmaError>,
}

impl ModuleMapper for Average<'_> {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.path.push(name.into());
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.path.pop();
    }
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        if self.path.last().is_some_and(|n| is_running_statistic(n)) || self.error.is_some() {
            return param;
        }
        let path = self.path.join(".");
        let Some((online, shape)) = self.online.get(&path) else {
            self.error = Some(EmaError::Missing(path));
            return param;
        };
        let target_shape = param.val().dims().to_vec();
        if &target_shape != shape {
            self.error = Some(EmaError::Shape {
                path,
                target: target_shape,
                online: shape.clone(),
            });
            return param;
        }
        let online: Tensor<D> = online.clone().reshape(param.val().shape());
        let decay = self.decay;
        param.map(|t| {
            t.mul_scalar(decay)
                .add(online.mul_scalar(1.0 - decay))
                .detach()
        })
    }
}

/// Every parameter of `module` (running statistics left out) by its module path
/// (`encoder.blocks.0.conv1.weight`), flattened, with its shape, in path order.
pub fn named_parameters<M: Module>(module: &M) -> Vec<(String, Tensor<1>, Vec<usize>)> {
    let mut out: Vec<_> = parameters(module)
        .into_iter()
        .map(|(name, (t, shape))| (name, t, shape))
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// How the decay moves over a run: constant (the reference code's 0.99 every step), or the
/// BYOL paper's cosine from the base to 1, `1 - (1 - base) (cos(pi k / K) + 1) / 2` at step
/// `k` of `K`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DecaySchedule {
    #[default]
    Constant,
    Cosine,
}

/// By serde's names (`constant`, `cosine`), as `config.toml` spells them.
impl std::str::FromStr for DecaySchedule {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        aurl_gym::parse_name(s)
    }
}

/// The decay of each step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decay {
    pub base: f64,
    pub schedule: DecaySchedule,
    pub total_steps: usize,
}

impl Decay {
    /// The reference code's: 0.99 at every step.
    pub fn constant(base: f64) -> Self {
        Decay {
            base,
            schedule: DecaySchedule::Constant,
            total_steps: 0,
        }
    }

    /// The decay after step `step` (0 the first).
    pub fn at(&self, step: usize) -> f64 {
        match self.schedule {
            DecaySchedule::Constant => self.base,
            DecaySchedule::Cosine => {
                let done = step.min(self.total_steps) as f64 / self.total_steps.max(1) as f64;
                1.0 - (1.0 - self.base) * ((std::f64::consts::PI * done).cos() + 1.0) / 2.0
            }
        }
    }
}

/// `target` moved toward `online` by `1 - decay`; with `decay` 0, a copy. Every parameter of
/// the target must have one of the same path and shape in `online` (which may have more: the
/// predictor).
pub fn update<T: Module, O: Module>(target: T, online: &O, decay: f64) -> Result<T, EmaError> {
    if !(0.0..=1.0).contains(&decay) {
        return Err(EmaError::Decay(decay));
    }
    let online = parameters(online);
    let mut average = Average {
        path: Vec::new(),
        online: &online,
        decay,
        error: None,
    };
    let target = target.map(&mut average);
    match average.error {
        Some(e) => Err(e),
        None => Ok(target),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Row by row: the constant decay, and BYOL's cosine from the base at the first step,
    /// half way at the middle, to 1 at the end and after.
    #[test]
    fn decay_schedules() {
        let cosine = Decay {
            base: 0.99,
            schedule: DecaySchedule::Cosine,
            total_steps: 100,
        };
        let rows = [
            (Decay::constant(0.99), 0, 0.99),
            (Decay::constant(0.99), 10_000, 0.99),
            (cosine, 0, 0.99),
            (cosine, 50, 0.995),
            (cosine, 100, 1.0),
            (cosine, 150, 1.0),
        ];
        for (decay, step, want) in rows {
            assert!((decay.at(step) - want).abs() < 1e-12, "{decay:?} {step}");
        }
    }
}
