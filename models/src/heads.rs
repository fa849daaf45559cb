//! BYOL's heads and the probe's: the projector (the representation -> 4096 -> BatchNorm ->
//! ReLU -> 256) and the predictor (256 -> 4096 -> BatchNorm -> ReLU -> 256) of BYOL's paper,
//! and the linear map from the latent to the action. The hidden width scales with the
//! encoder's `width` in width-reduced models.

use burn::module::Module;
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig, Relu};
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

/// BYOL's hidden and output sizes.
pub const HIDDEN: usize = 4096;
pub const PROJECTION: usize = 256;

/// A two-layer MLP with BatchNorm between: BYOL's projector and predictor.
#[derive(Module, Debug)]
pub struct Mlp {
    pub fc1: Linear,
    pub bn: BatchNorm,
    relu: Relu,
    pub fc2: Linear,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MlpConfig {
    pub input: usize,
    pub hidden: usize,
    pub output: usize,
}

impl MlpConfig {
    pub fn init(&self, device: &Device) -> Mlp {
        Mlp {
            fc1: LinearConfig::new(self.input, self.hidden).init(device),
            bn: BatchNormConfig::new(self.hidden).init(device),
            relu: Relu::new(),
            fc2: LinearConfig::new(self.hidden, self.output).init(device),
        }
    }
}

impl Mlp {
    /// `x`: (batch, input).
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        self.fc2
            .forward(self.relu.forward(self.bn.forward(self.fc1.forward(x))))
    }
}
