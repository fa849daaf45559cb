//! The learner's view of a gap: a model trained on one dataset (`aurl probe`, `aurl
//! supervised`) scored on another's test split, as Table 1 scores it on its own: the mean
//! squared error of the action it hears, in its train split's normalised units. Beside its
//! in-domain score it says how much of what it learnt carries over (from the simulator to the
//! robot, say). Another dataset's recordings may be of another rate or length; they are
//! resampled and cut or padded to the model's, as `aurl predict --resample --fit` does.

use super::EvalError;
use crate::dataset::{DatasetLock, Layout, read_manifest, read_metadata, read_split};
use crate::recording::{Allowed, read_for_model};
use crate::train::actions::mse;
use crate::train::run::predict::Predictor;
use burn::tensor::Device;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One model's score on one dataset's test split.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Transfer {
    pub model: String,
    pub dataset: PathBuf,
    pub test_episodes: usize,
    /// Table 1's unit: the train split's normalised action space.
    pub mse: f64,
}

/// The model in `model_dir` (named `name`) scored on the test split of each dataset of
/// `datasets`, in their order.
pub fn score_on(
    name: &str,
    model_dir: &Path,
    datasets: &[&Path],
) -> Result<Vec<Transfer>, EvalError> {
    let predictor = Predictor::open(model_dir, &Device::flex())?;
    datasets
        .iter()
        .map(|d| score_one(name, &predictor, d))
        .collect()
}

fn score_one(name: &str, predictor: &Predictor, dataset: &Path) -> Result<Transfer, EvalError> {
    let _reader = DatasetLock::shared(dataset)?;
    let layout = Layout::new(dataset);
    let metadata = read_metadata(&layout)?;
    if metadata.task != predictor.task() {
        return Err(EvalError::Config(format!(
            "{} holds {} recordings; the model {name} hears {}",
            dataset.display(),
            metadata.task,
            predictor.task()
        )));
    }
    let split = read_split(&layout)?;
    let actions: BTreeMap<usize, Vec<f64>> = read_manifest(&layout, &metadata)?
        .into_iter()
        .map(|r| (r.episode, r.action))
        .collect();
    let allowed = Allowed {
        resample: true,
        fit_length: true,
    };
    let scaler = predictor.scaler();
    let (mut truth, mut predicted) = (Vec::new(), Vec::new());
    for &episode in &split.test_episodes {
        let (audio, _) = read_for_model(&layout.audio(episode), &predictor.recording(), allowed)?;
        let heard: Vec<f64> = predictor
            .predict(&audio)?
            .action
            .iter()
            .map(|a| a.1)
            .collect();
        truth.push(scaler.normalise(&actions[&episode]));
        predicted.push(scaler.normalise(&heard));
    }
    if truth.is_empty() {
        return Err(EvalError::Config(format!(
            "{}: the split has no test episodes",
            dataset.display()
        )));
    }
    Ok(Transfer {
        model: name.to_string(),
        dataset: dataset.to_path_buf(),
        test_episodes: truth.len(),
        mse: mse(&truth, &predicted).map_err(|e| EvalError::Config(e.to_string()))?,
    })
}
