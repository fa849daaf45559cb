//! The supervised baselines' and the fine-tuned probe's network: the encoder and a linear map
//! from its 512-d latent to the normalised action, trained together. (The frozen probe trains
//! the linear map alone, on latents computed once.)

use crate::encoder::{EncoderConfig, LATENT, ResNetish18};
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Tensor};

#[derive(Module, Debug)]
pub struct Regressor {
    pub encoder: ResNetish18,
    pub head: Linear,
}

impl Regressor {
    /// A fresh encoder of `encoder` and a head to `actions` outputs.
    pub fn init(encoder: &EncoderConfig, actions: usize, device: &Device) -> Self {
        Regressor {
            encoder: encoder.init(device),
            head: LinearConfig::new(LATENT, actions).init(device),
        }
    }

    /// `x`: (batch, microphones, bands, frames) to (batch, actions).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<2> {
        self.head.forward(self.encoder.forward(x).latent)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::trainable_params;

    #[test]
    fn the_head_maps_the_latent_to_the_action() {
        let device = Device::flex();
        let config = EncoderConfig {
            in_channels: 2,
            width: 0.0625,
        };
        let r = Regressor::init(&config, 3, &device);
        let y = r.forward(Tensor::zeros([2, 2, 16, 40], &device));
        assert_eq!(y.dims(), [2, 3]);
        assert_eq!(
            trainable_params(&r),
            trainable_params(&r.encoder) + LATENT * 3 + 3
        );
    }
}
