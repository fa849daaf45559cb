//! aurl-learn: datasets, collection, features, training and evaluation. It speaks only
//! `aurl_gym`'s traits and never names a backend, so the same code drives the simulator and a
//! real UR10.
//!
//! - [`collect`]: draws unique actions and records their repeats into a dataset, resumably.
//! - [`dataset`]: the dataset's files (WAV per episode, manifest, metadata), written atomically.
//! - [`similarity`]: the paper's envelope-DTW audio distance, used to compare repeats, to
//!   evaluate rollouts (Table 2) and as a reward.

pub mod collect;
pub mod dataset;
pub mod similarity;
