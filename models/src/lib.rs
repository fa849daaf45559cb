//! aurl-models: the burn modules of AuRL: the resnetish-18 encoder ([`encoder`]), BYOL's
//! projector and predictor ([`heads`]), the encoder with a linear action head ([`regressor`]),
//! a summary of their layers, shapes and parameters ([`summary`]) to compare with the PyTorch
//! reference, torchvision's ResNet-18 for the video baseline ([`resnet18`]), data2vec's audio model
//! for the audio baseline ([`data2vec`]), and initial weights that a seed fixes on every device ([`init`]). Training lives
//! in `aurl-learn`; this crate only defines the networks.

pub mod byol;
pub mod conv;
pub mod data2vec;
pub mod encoder;
pub mod heads;
pub mod init;
pub mod params;
pub mod regressor;
pub mod resnet18;
pub mod summary;

pub use byol::{ByolConfig, Online, Representation, Target};
pub use data2vec::{Data2VecAudio, Data2VecAudioConfig};
pub use encoder::{EncoderConfig, ResNetish18};
pub use heads::{Mlp, MlpConfig};
pub use init::seeded;
pub use params::trainable_params;
pub use regressor::Regressor;
pub use resnet18::{ResNet18, ResNet18Config};
