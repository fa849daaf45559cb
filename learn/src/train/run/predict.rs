//! `aurl predict`: the action a trained model (an evaluation directory's `model.safetensors`
//! and `model.json`) hears in a recording: the recording's features by the model's preset,
//! normalised by its train split's statistics, through the encoder and head, made executable
//! in the task's units.

use super::evaluate::ModelCard;
use super::{RunError, io};
use crate::features::{Extractor, Preset};
use crate::recording::{RecordingFormat, check_full_scale};
use crate::train::actions::ActionScaler;
use crate::train::checkpoint;
use crate::train::pretrain::MODEL_FILE;
use crate::train::views::{normalised, widen};
use aurl_gym::{Audio, TaskSpec};
use aurl_models::Regressor;
use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use serde::Serialize;
use std::path::Path;

pub struct Predictor {
    card: ModelCard,
    spec: TaskSpec,
    preset: Preset,
    model: Regressor,
    device: Device,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Prediction {
    pub task: String,
    /// Name and value, in the task's units, as the robot would execute it.
    pub action: Vec<(String, f64)>,
    /// The head's raw output, in the train split's normalised units: before clamping and
    /// rounding, so it may lie outside [0, 1] (the run's `predicted_normalised` column is the
    /// executable action's, normalised again).
    pub normalised: Vec<f64>,
}

impl Predictor {
    /// The model in `dir`, on `device` (inference only).
    pub fn open(dir: &Path, device: &Device) -> Result<Self, RunError> {
        if !dir.join(MODEL_FILE).exists() {
            return Err(RunError::Format {
                path: dir.to_path_buf(),
                detail: format!(
                    "no {MODEL_FILE}: a method that learns nothing (Random, Oracle) has no model to predict with"
                ),
            });
        }
        crate::train::digest::verify(dir, &[MODEL_FILE, "model.json"])?;
        let path = dir.join("model.json");
        let text = std::fs::read_to_string(&path).map_err(io(&path))?;
        let card: ModelCard = serde_json::from_str(&text).map_err(|e| RunError::Format {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        let spec = card
            .task
            .parse::<aurl_gym::TaskId>()
            .map_err(|e| RunError::Format {
                path: path.to_path_buf(),
                detail: e.to_string(),
            })?
            .spec();
        if let Some(r) = &card.recording {
            let rates = crate::features::resample::RATES;
            if !rates.contains(&r.sample_rate)
                || r.channels != spec.channels()
                || r.frames == 0
                || r.frames > crate::dataset::limits::MAX_CLIP_SAMPLES
            {
                return Err(RunError::Format {
                    path: path.to_path_buf(),
                    detail: format!(
                        "recording {r:?}: not a {} recording ({}-{} Hz, {} microphones, 1 to {} samples)",
                        spec.name,
                        rates.start(),
                        rates.end(),
                        spec.channels(),
                        crate::dataset::limits::MAX_CLIP_SAMPLES
                    ),
                });
            }
        }
        let preset = Preset::named(&card.preset)?;
        let fresh = Regressor::init(&card.encoder, card.scaler.dim(), device);
        let (model, _) = checkpoint::load_regressor(&dir.join(MODEL_FILE), fresh)?;
        Ok(Predictor {
            card,
            spec,
            preset,
            model: model.valid(),
            device: device.clone(),
        })
    }

    pub fn scaler(&self) -> &ActionScaler {
        &self.card.scaler
    }

    /// The task whose actions it hears.
    pub fn task(&self) -> &'static str {
        self.spec.name
    }

    /// The recordings the model was trained on: what [`Predictor::predict`] takes.
    pub fn recording(&self) -> RecordingFormat {
        self.card.recording.unwrap_or(RecordingFormat {
            sample_rate: aurl_gym::SAMPLE_RATE,
            channels: self.spec.channels(),
            frames: (self.spec.clip_seconds * f64::from(aurl_gym::SAMPLE_RATE)).round() as usize,
        })
    }

    /// The action heard in `audio`, which must be of the model's [`Predictor::recording`]
    /// format (read it with [`crate::recording::read_for_model`]).
    pub fn predict(&self, audio: &Audio) -> Result<Prediction, RunError> {
        let format = self.recording();
        if audio.sample_rate != format.sample_rate
            || audio.channels.len() != format.channels
            || audio.len() != format.frames
        {
            return Err(RunError::Config(format!(
                "a recording of {} Hz, {} channels, {} samples; the model takes {} Hz, {} channels, {} samples",
                audio.sample_rate,
                audio.channels.len(),
                audio.len(),
                format.sample_rate,
                format.channels,
                format.frames
            )));
        }
        check_full_scale(&audio.channels).map_err(RunError::Config)?;
        let extractor = Extractor::new(&self.preset, &self.spec, audio.sample_rate);
        let features = extractor.extract(audio)?;
        let [channels, bands, frames] = extractor.shape();
        let inputs = self.card.encoder.in_channels;
        let clip = widen(&features, channels, inputs)?;
        let x = normalised(&clip, inputs, &self.card.stats);
        let x =
            Tensor::<4>::from_data(TensorData::new(x, [1, inputs, bands, frames]), &self.device);
        let y: Vec<f64> = self
            .model
            .forward(x)
            .into_data()
            .convert::<f32>()
            .try_to_vec::<f32>()
            .unwrap_or_default()
            .into_iter()
            .map(f64::from)
            .collect();
        if y.len() != self.card.scaler.dim() || y.iter().any(|v| !v.is_finite()) {
            return Err(RunError::Config(format!(
                "the model's output {y:?} is not {} finite values: its weights are damaged",
                self.card.scaler.dim()
            )));
        }
        let action = self.card.scaler.executable(&self.spec.action_space, &y);
        Ok(Prediction {
            task: self.spec.name.to_string(),
            action: self
                .spec
                .action_space
                .names
                .iter()
                .cloned()
                .zip(action)
                .collect(),
            normalised: y,
        })
    }
}
