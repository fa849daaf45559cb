//! SimSiam (Chen and He, 2021): BYOL without a target network. One network (encoder,
//! projector, predictor) predicts, from each view, its own projection of the other view,
//! detached; the stop-gradient alone keeps it from collapsing, which is the paper's finding.
//!
//! Its loss is SimSiam's, `-(cos(p1, z2) + cos(p2, z1)) / 2`, in [-1, 1] (BYOL's form,
//! `2 - 2 cos` per direction summed, is 4 times it plus 4). It takes BYOL's networks
//! unchanged (the same encoder and heads, drawn from the same seed as BYOL's online network)
//! and the run's optimiser and schedule (LARS at BYOL's rates; SimSiam's paper used SGD at
//! batch 512 and LARS at 4 096). So the two methods differ in the target alone, which is the
//! comparison a table row of each makes.

use super::byol::symmetric_loss;
use super::{MethodError, Objective, descend};
use crate::train::checkpoint;
use aurl_models::{ByolConfig, Online, ResNetish18, seeded};
use burn::optim::ModuleOptimizer;
use burn::tensor::{Device, Tensor};
use std::collections::HashMap;
use std::path::Path;

/// SimSiam's one network.
pub struct SimSiam {
    pub online: Online,
}

impl SimSiam {
    /// A fresh network drawn from `seed` the same on every device (BYOL's online network at
    /// that seed).
    pub fn new(networks: &ByolConfig, device: &Device, seed: u64) -> Self {
        SimSiam {
            online: seeded(device, seed, |host| networks.init_online(host)),
        }
    }

    /// The network as [`Objective::save`] wrote it to `path`.
    pub fn load(networks: &ByolConfig, device: &Device, path: &Path) -> Result<Self, MethodError> {
        let (online, _) = checkpoint::load_online(path, networks.init_online(device))?;
        Ok(SimSiam { online })
    }

    /// The prediction from `view`, and the projection of `view` detached as the other view's
    /// regression target.
    fn predict_and_project(&self, view: Tensor<4>) -> (Tensor<2>, Tensor<2>) {
        let projection = self.online.project(view);
        let prediction = self.online.predictor.forward(projection.clone());
        (prediction, projection.detach())
    }
}

impl Objective for SimSiam {
    fn loss(&self, view_1: Tensor<4>, view_2: Tensor<4>) -> Tensor<1> {
        let (prediction_1, projection_1) = self.predict_and_project(view_1);
        let (prediction_2, projection_2) = self.predict_and_project(view_2);
        // (2 - 2 cos) per direction, summed: 4 - 2 (cos + cos).
        symmetric_loss(prediction_1, prediction_2, projection_1, projection_2)
            .div_scalar(4.0)
            .sub_scalar(1.0)
    }

    fn update(
        &mut self,
        loss: Tensor<1>,
        optim: &mut ModuleOptimizer,
        lr: f64,
        _step: usize,
    ) -> Result<Option<f64>, MethodError> {
        self.online = descend(optim, lr, self.online.clone(), loss);
        Ok(None)
    }

    fn save(&self, path: &Path, metadata: HashMap<String, String>) -> Result<(), MethodError> {
        Ok(checkpoint::save(path, &self.online, None, metadata)?)
    }

    fn encoder(&self) -> &ResNetish18 {
        &self.online.encoder
    }

    fn project(&self, x: Tensor<4>) -> Tensor<2> {
        self.online.project(x)
    }
}
