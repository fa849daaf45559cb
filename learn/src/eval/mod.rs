//! The evaluation: what the paper's tables and figure are made of, computed from the run
//! directories the training side writes and, for the rollouts, from the robot again.
//!
//! - [`rollout`]: Table 2's stage: each method's predicted action for each test recording
//!   executed through a [`aurl_gym::RobotBackend`] and recorded, the produced sound's distance
//!   to the desired one on the scale of the distances between repeats.
//! - [`search`]: beyond the paper, an upper bound only a simulator allows: the cross-entropy
//!   method's closest-sounding action for each desired sound, scored as a method's prediction.
//! - [`tables`]: Tables 1 and 2, recomputed from the predictions and rollouts over seeds, with
//!   the paper's real-robot figures beside them.

pub mod rollout;
pub mod search;
pub mod tables;

use crate::dataset::DatasetError;
use crate::record::EpisodeError;
use crate::similarity::SimilarityError;
use crate::train::run::RunError;
use std::path::Path;
use thiserror::Error;

/// What can go wrong in an evaluation stage; each keeps its source.
#[derive(Debug, Error)]
pub enum EvalError {
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error(transparent)]
    Run(#[from] RunError),
    #[error(transparent)]
    Similarity(#[from] SimilarityError),
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{0}")]
    Wav(#[from] aurl_gym::WavError),
    #[error("{method}'s predictions: {detail}")]
    Predictions { method: String, detail: String },
    #[error("{method}, episode {episode}: {source}")]
    Episode {
        method: String,
        episode: usize,
        #[source]
        source: EpisodeError,
    },
    #[error("backend: {source}")]
    Backend {
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("{0}")]
    Config(String),
}

pub(crate) fn io(path: &Path) -> impl Fn(std::io::Error) -> EvalError + '_ {
    move |source| EvalError::Io {
        path: path.display().to_string(),
        source,
    }
}
