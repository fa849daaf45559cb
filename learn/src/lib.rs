//! aurl-learn: datasets, collection, features, training and evaluation. It speaks only
//! `aurl_gym`'s traits and never names a backend, so the same code drives the simulator and a
//! real UR10.
//!
//! Two halves: [`data`] (collection, datasets, import, features, the audio distance), which
//! needs no automatic differentiation, and [`train`] (so far LARS and its schedule; BYOL, the
//! probe and the baselines come next). The data side's modules are re-exported here by their
//! own names.

pub mod data;
pub mod train;

pub(crate) use data::workers;
pub use data::{collect, dataset, features, import, similarity, torchfile};
