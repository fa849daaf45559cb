//! aurl-learn: datasets, collection, features, training and evaluation. It speaks only
//! `aurl_gym`'s traits and never names a backend, so the same code drives the simulator and a
//! real UR10.
//!
//! Two halves: [`data`] (collection, datasets, import, features, the audio distance), which
//! needs no automatic differentiation, and the training side (BYOL, LARS, the probe and the
//! baselines), which comes with the learning issue. The data side's modules are re-exported
//! here by their own names.

pub mod data;

pub(crate) use data::workers;
pub use data::{collect, dataset, features, import, similarity, torchfile};
