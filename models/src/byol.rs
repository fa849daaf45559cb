//! BYOL's two networks: the online one (encoder, projector, predictor), which the optimiser
//! trains, and the target (encoder, projector), a moving average of the online one that no
//! gradient reaches. The target is initialised on its own, never cloned from the online
//! network: a burn clone shares the BatchNorm running statistics (one `Arc`) and the parameter
//! ids by which the optimiser finds gradients.
//!
//! Where the projector reads the encoder is a choice ([`Representation`]): the pooled 12 288
//! features, as the reference code does (its runs gave the paper's numbers, so it is the
//! default; the encoder's final linear layer then never trains during pretraining), or the
//! 512-d latent the probe reads.

use crate::encoder::{EncoderConfig, LATENT, ResNetish18};
use crate::heads::{HIDDEN, Mlp, MlpConfig, PROJECTION};
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Representation {
    /// The pooled features (12 288 at full width): the reference code's.
    #[default]
    Pooled,
    /// The 512-d latent.
    Latent,
}

/// By serde's names (`pooled`, `latent`), as a run's `config.toml` spells them.
impl std::str::FromStr for Representation {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        use serde::de::IntoDeserializer;
        let s: serde::de::value::StrDeserializer<'_, serde::de::value::Error> =
            s.into_deserializer();
        Representation::deserialize(s).map_err(|e| e.to_string())
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ByolConfig {
    pub encoder: EncoderConfig,
    pub representation: Representation,
}

impl ByolConfig {
    /// The heads' hidden width: BYOL's 4 096, scaled with the encoder's width.
    pub fn hidden(&self) -> usize {
        ((HIDDEN as f64 * self.encoder.width).round() as usize).max(1)
    }

    fn projector_input(&self) -> usize {
        match self.representation {
            Representation::Pooled => self.encoder.pooled_features(),
            Representation::Latent => LATENT,
        }
    }

    fn projector(&self) -> MlpConfig {
        MlpConfig {
            input: self.projector_input(),
            hidden: self.hidden(),
            output: PROJECTION,
        }
    }

    pub fn init_online(&self, device: &Device) -> Online {
        Online {
            encoder: self.encoder.init(device),
            projector: self.projector().init(device),
            predictor: MlpConfig {
                input: PROJECTION,
                hidden: self.hidden(),
                output: PROJECTION,
            }
            .init(device),
            representation: self.representation,
        }
    }

    /// A target of fresh parameters (own ids, own running statistics) that takes no gradient;
    /// [`crate`]'s users copy the online values into it before the first step.
    pub fn init_target(&self, device: &Device) -> Target {
        Target {
            encoder: self.encoder.init(device),
            projector: self.projector().init(device),
            representation: self.representation,
        }
        .no_grad()
    }
}

#[derive(Module, Debug)]
pub struct Online {
    pub encoder: ResNetish18,
    pub projector: Mlp,
    pub predictor: Mlp,
    #[module(skip)]
    representation: Representation,
}

#[derive(Module, Debug)]
pub struct Target {
    pub encoder: ResNetish18,
    pub projector: Mlp,
    #[module(skip)]
    representation: Representation,
}

fn representation(encoder: &ResNetish18, which: Representation, x: Tensor<4>) -> Tensor<2> {
    match which {
        Representation::Pooled => encoder.features(x),
        Representation::Latent => encoder.forward(x).latent,
    }
}

impl Online {
    /// The prediction of the target's projection of the other view, (batch, 256).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<2> {
        self.predictor.forward(self.project(x))
    }

    /// The online projection, before the predictor, (batch, 256): what SimSiam regresses on,
    /// detached, in place of a target network's.
    pub fn project(&self, x: Tensor<4>) -> Tensor<2> {
        self.projector
            .forward(representation(&self.encoder, self.representation, x))
    }
}

impl Target {
    /// The projection, detached: (batch, 256).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<2> {
        self.projector
            .forward(representation(&self.encoder, self.representation, x))
            .detach()
    }
}
