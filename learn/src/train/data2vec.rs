//! data2vec's published audio weights for the audio baseline, by transformers' names
//! (`feature_extractor.conv_layers.0.conv.weight`, `encoder.layers.11.final_layer_norm.bias`,
//! ...), as the Hugging Face Hub serves `facebook/data2vec-audio-base`. Nothing is fetched:
//! the user gives either
//!
//! - the snapshot's directory, with its `config.json` and `model.safetensors` (or, lacking it,
//!   `pytorch_model.bin`), the configuration read from it; or
//! - a weights file alone (safetensors or `torch.save`'s), of data2vec-audio-base's
//!   configuration.
//!
//! The tensors of a model with a head (`Data2VecAudioForCTC`'s, under `data2vec_audio.`) are
//! found under that prefix. Every tensor of the network is checked by name and shape
//! ([`foreign`]); the rest of a file (`masked_spec_embed`, a head) is left alone.

use super::checkpoint::{self, CheckpointError};
use super::foreign;
use aurl_models::{Data2VecAudio, Data2VecAudioConfig};
use burn::tensor::Device;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// transformers' name of the tensor at burn path `path` (a LayerNorm's `gamma` and `beta` are
/// its `weight` and `bias`; every other name is the same).
pub fn transformers_name(path: &str) -> String {
    checkpoint::leaf(path.to_string())
}

/// The prefix of a base model's tensors inside a model with a head.
const HEADED_PREFIX: &str = "data2vec_audio.";

/// The configuration and weights file `weights` names: a snapshot's directory or a file.
fn locate(weights: &Path) -> Result<(Data2VecAudioConfig, PathBuf), CheckpointError> {
    if !weights.is_dir() {
        return Ok((Data2VecAudioConfig::default(), weights.to_path_buf()));
    }
    let config_path = weights.join("config.json");
    let text = std::fs::read_to_string(&config_path).map_err(|source| CheckpointError::Io {
        path: config_path.clone(),
        source,
    })?;
    let format = |detail: String| CheckpointError::Format {
        path: config_path.clone(),
        detail,
    };
    let config: Data2VecAudioConfig = serde_json::from_str(&text)
        .map_err(|e| format(format!("not a model configuration: {e}")))?;
    config.check().map_err(format)?;
    let file = ["model.safetensors", "pytorch_model.bin"]
        .iter()
        .map(|name| weights.join(name))
        .find(|p| p.is_file())
        .ok_or_else(|| CheckpointError::Missing {
            path: weights.to_path_buf(),
            name: "model.safetensors or pytorch_model.bin".into(),
        })?;
    Ok((config, file))
}

/// The data2vec audio model `weights` holds (a snapshot's directory or a weights file), with
/// its configuration.
pub fn load_data2vec(
    weights: &Path,
    device: &Device,
) -> Result<(Data2VecAudio, Data2VecAudioConfig), CheckpointError> {
    let (config, file) = locate(weights)?;
    let bytes = foreign::safetensors_bytes(&file)?;
    let (tensors, _, _) = checkpoint::parse(&bytes, &file)?;
    let headed = tensors
        .tensor("feature_projection.projection.weight")
        .is_err()
        && tensors
            .tensor(&format!(
                "{HEADED_PREFIX}feature_projection.projection.weight"
            ))
            .is_ok();
    let name = |path: &str| {
        let name = transformers_name(path);
        if headed {
            format!("{HEADED_PREFIX}{name}")
        } else {
            name
        }
    };
    let model =
        checkpoint::load_into(config.init(device), &name, &tensors, &HashMap::new(), &file)?;
    Ok((model, config))
}
