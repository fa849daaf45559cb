//! aurl-learn: datasets, collection, features, training and evaluation. It speaks only
//! `aurl_gym`'s traits and never names a backend, so the same code drives the simulator and a
//! real UR10.
//!
//! - [`similarity`]: the paper's envelope-DTW audio distance, used to compare repeats, to
//!   evaluate rollouts (Table 2) and as a reward.

pub mod similarity;
