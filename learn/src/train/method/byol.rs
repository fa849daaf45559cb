//! BYOL, the paper's method, as the reference code trains it: the online network (encoder,
//! projector, predictor) predicts, from each view, the target's projection of the other; the
//! target (encoder, projector) is a moving average of the online network that no gradient
//! reaches, updated after every step (decay 0.99 in the reference code).
//!
//! The loss: for a prediction `p` of the target's projection `z` of the other view,
//! `2 - 2 cos(p, z)` (the squared distance of the two normalised vectors), averaged over the
//! batch, and symmetrised: each view predicts the other's target projection, and the two
//! losses add, as in BYOL's paper.

use super::{MethodError, Objective, descend};
use crate::train::checkpoint;
use crate::train::ema::{self, Decay};
use aurl_models::{ByolConfig, Online, ResNetish18, Target, seeded};
use burn::optim::ModuleOptimizer;
use burn::tensor::{Device, Tensor};
use std::collections::HashMap;
use std::path::Path;

/// The per-direction loss, batch mean: (batch, d) predictions and (detached) targets.
pub fn regression_loss(prediction: Tensor<2>, target: Tensor<2>) -> Tensor<1> {
    let eps = 1e-12;
    let p = prediction.clone() / prediction.square().sum_dim(1).sqrt().clamp_min(eps);
    let z = target.clone() / target.square().sum_dim(1).sqrt().clamp_min(eps);
    let cos = (p * z).sum_dim(1);
    (cos.mul_scalar(-2.0).add_scalar(2.0)).mean()
}

/// Both directions: view 1's prediction of view 2's target projection, and the reverse.
pub fn symmetric_loss(
    prediction_1: Tensor<2>,
    prediction_2: Tensor<2>,
    target_1: Tensor<2>,
    target_2: Tensor<2>,
) -> Tensor<1> {
    regression_loss(prediction_1, target_2) + regression_loss(prediction_2, target_1)
}

/// BYOL's two networks and the target's decay.
pub struct Byol {
    pub online: Online,
    pub target: Target,
    decay: Decay,
}

impl Byol {
    /// Fresh networks drawn from `seed` the same on every device; the target a copy of the
    /// online network.
    pub fn new(
        networks: &ByolConfig,
        decay: Decay,
        device: &Device,
        seed: u64,
    ) -> Result<Self, MethodError> {
        let online = seeded(device, seed, |host| networks.init_online(host));
        let target = ema::update(networks.init_target(device), &online, 0.0)?;
        Ok(Byol {
            online,
            target,
            decay,
        })
    }

    /// Both networks as [`Objective::save`] wrote them to `path`.
    pub fn load(
        networks: &ByolConfig,
        decay: Decay,
        device: &Device,
        path: &Path,
    ) -> Result<Self, MethodError> {
        let (online, target, _) = checkpoint::load(
            path,
            networks.init_online(device),
            networks.init_target(device),
        )?;
        Ok(Byol {
            online,
            target,
            decay,
        })
    }
}

impl Objective for Byol {
    fn loss(&self, view_1: Tensor<4>, view_2: Tensor<4>) -> Tensor<1> {
        symmetric_loss(
            self.online.forward(view_1.clone()),
            self.online.forward(view_2.clone()),
            self.target.forward(view_1),
            self.target.forward(view_2),
        )
    }

    fn update(
        &mut self,
        loss: Tensor<1>,
        optim: &mut ModuleOptimizer,
        lr: f64,
        step: usize,
    ) -> Result<Option<f64>, MethodError> {
        self.online = descend(optim, lr, self.online.clone(), loss);
        let decay = self.decay.at(step);
        self.target = ema::update(self.target.clone(), &self.online, decay)?;
        Ok(Some(decay))
    }

    fn save(&self, path: &Path, metadata: HashMap<String, String>) -> Result<(), MethodError> {
        Ok(checkpoint::save(
            path,
            &self.online,
            Some(&self.target),
            metadata,
        )?)
    }

    fn encoder(&self) -> &ResNetish18 {
        &self.online.encoder
    }

    fn project(&self, x: Tensor<4>) -> Tensor<2> {
        self.online.project(x)
    }
}
