//! A self-supervised method's networks (BYOL's online and target, SimSiam's online alone) as a
//! safetensors file under the names the authors' PyTorch model gives its
//! tensors (`online_encoder.net.layer2.0.downsample.0.weight`, `online_predictor.3.bias`,
//! `target_encoder.projector.1.running_var`, ...), so that a Python user loads a checkpoint
//! into the reference architecture with `load_state_dict`. Linear weights are stored as
//! PyTorch holds them, (out, in); burn holds them (in, out). BatchNorm's scale and shift are
//! `weight` and `bias`, its running statistics included; `num_batches_tracked`, which burn does
//! not count, is not stored (load with `strict=False`, or accept those keys as missing).
//! The running statistics are brought up to date first (burn applies a forward pass's update
//! lazily).
//!
//! Reading goes the other way and checks every tensor by name and shape: a checkpoint of
//! another architecture, width or microphone count is an error that names the tensor.
//!
//! The metadata also keeps each tensor's burn parameter id (under [`PARAM_IDS`]), and reading
//! gives the tensors those ids again: burn's optimisers key their state (LARS's momentum) by
//! id, so that a resumed run finds its optimiser state only if its parameters keep their ids.

use aurl_models::params::named_tensors;
use aurl_models::{Online, Regressor, Target};
use burn::module::{Module, ModuleMapper, Param, ParamId};
use burn::tensor::{Tensor, TensorData};
use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum CheckpointError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not a checkpoint: {detail}", path.display())]
    Format { path: PathBuf, detail: String },
    #[error("{}: no tensor {name}: a checkpoint of another architecture", path.display())]
    Missing { path: PathBuf, name: String },
    /// Both shapes in the file's layout (PyTorch's: a linear weight is (out, in)).
    #[error(
        "{}: tensor {name} has shape {found:?} in the file, the model's is {expected:?}: {}",
        path.display(),
        shape_hint(.found, .expected)
    )]
    Shape {
        path: PathBuf,
        name: String,
        found: Vec<usize>,
        expected: Vec<usize>,
    },
    #[error("{}: {name} holds {found}, not f32: a checkpoint saved at another precision", path.display())]
    Dtype {
        path: PathBuf,
        name: String,
        found: String,
    },
}

/// What a shape mismatch most likely is.
fn shape_hint(found: &[usize], expected: &[usize]) -> &'static str {
    let mut reversed = found.to_vec();
    reversed.reverse();
    if found.len() == 2 && reversed == expected {
        "transposed (a linear weight is stored as PyTorch holds it, (out, in))"
    } else {
        "a checkpoint of another width or microphone count"
    }
}

/// The reference's name of the encoder's tensor at burn path `path` (inside the encoder).
pub(crate) fn encoder_name(path: &str) -> String {
    let mut parts: Vec<String> = path.split('.').map(str::to_string).collect();
    if parts.first().map(String::as_str) == Some("blocks")
        && let Some(k) = parts.get(1).and_then(|k| k.parse::<usize>().ok())
    {
        let layer = format!("layer{}", k / 2 + 1);
        let block = (k % 2).to_string();
        parts.splice(0..2, [layer, block]);
    }
    let joined = parts.join(".");
    joined
        .replace("downsample.conv.", "downsample.0.")
        .replace("downsample.bn.", "downsample.1.")
}

/// An MLP head's tensor (`fc1`, `bn`, `fc2`) as the reference's `Sequential` indexes it.
fn head_name(path: &str) -> String {
    let (layer, rest) = path.split_once('.').unwrap_or((path, ""));
    let index = match layer {
        "fc1" => "0",
        "bn" => "1",
        "fc2" => "3",
        other => other,
    };
    format!("{index}.{rest}")
}

/// BatchNorm's scale and shift by PyTorch's names.
pub(crate) fn leaf(name: String) -> String {
    if let Some(stem) = name.strip_suffix(".gamma") {
        format!("{stem}.weight")
    } else if let Some(stem) = name.strip_suffix(".beta") {
        format!("{stem}.bias")
    } else {
        name
    }
}

/// The reference's name of a tensor of the online (`target` false) or target network.
pub fn reference_name(path: &str, target: bool) -> String {
    let (part, rest) = path.split_once('.').unwrap_or((path, ""));
    let side = if target { "target" } else { "online" };
    leaf(match part {
        "encoder" => format!("{side}_encoder.net.{}", encoder_name(rest)),
        "projector" => format!("{side}_encoder.projector.{}", head_name(rest)),
        "predictor" => format!("online_predictor.{}", head_name(rest)),
        other => format!("{side}.{other}.{rest}"),
    })
}

/// (out, in) from burn's (in, out), row-major.
fn transpose(data: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut out = vec![0.0; data.len()];
    for r in 0..rows {
        for c in 0..cols {
            out[c * rows + r] = data[r * cols + c];
        }
    }
    out
}

/// Whether the tensor at burn `path` of shape `shape` is a linear layer's weight.
fn is_linear_weight(path: &str, shape: &[usize]) -> bool {
    shape.len() == 2 && path.ends_with(".weight")
}

/// The metadata key of the tensors' parameter ids (JSON: reference name to id).
pub const PARAM_IDS: &str = "aurl.param_ids";

/// Each tensor of `module` by reference name: shape, values and parameter id.
fn tensors_of<M: Module>(
    module: &M,
    name_of: &dyn Fn(&str) -> String,
) -> Vec<(String, Vec<usize>, Vec<f32>, u64)> {
    named_tensors(module)
        .into_iter()
        .map(|t| {
            let data = t
                .value
                .into_data()
                .convert::<f32>()
                .try_to_vec::<f32>()
                .unwrap_or_default();
            let name = name_of(&t.path);
            let id = t.id.val();
            if is_linear_weight(&t.path, &t.shape) {
                let (i, o) = (t.shape[0], t.shape[1]);
                (name, vec![o, i], transpose(&data, i, o), id)
            } else {
                (name, t.shape, data, id)
            }
        })
        .collect()
}

/// A regressor's tensor (`encoder.*` as the reference's `net.*`, `head.*` as it is).
pub fn regressor_name(path: &str) -> String {
    let (part, rest) = path.split_once('.').unwrap_or((path, ""));
    leaf(match part {
        "encoder" => format!("encoder.{}", encoder_name(rest)),
        other => format!("{other}.{rest}"),
    })
}

/// Writes the online network, and BYOL's target where the method has one, to `path`
/// (atomically), with `metadata` (the run's configuration).
pub fn save(
    path: &Path,
    online: &Online,
    target: Option<&Target>,
    metadata: HashMap<String, String>,
) -> Result<(), CheckpointError> {
    // burn applies a BatchNorm's latest running-statistics update lazily, at the next update
    // or when the module changes mode; `valid` applies it, so that the file holds the
    // statistics as they are now.
    let mut tensors = tensors_of(&online.valid(), &|p| reference_name(p, false));
    if let Some(target) = target {
        tensors.extend(tensors_of(&target.valid(), &|p| reference_name(p, true)));
    }
    write(path, tensors, metadata)
}

/// Writes a regressor (encoder and action head) to `path`, atomically.
pub fn save_regressor(
    path: &Path,
    model: &Regressor,
    metadata: HashMap<String, String>,
) -> Result<(), CheckpointError> {
    write(path, tensors_of(&model.valid(), &regressor_name), metadata)
}

/// Reads a regressor [`save_regressor`] wrote into `model` (of the same architecture).
pub fn load_regressor(
    path: &Path,
    model: Regressor,
) -> Result<(Regressor, HashMap<String, String>), CheckpointError> {
    let bytes = read(path)?;
    let (file, metadata, ids) = parse(&bytes, path)?;
    let model = load_into(model, &regressor_name, &file, &ids, path)?;
    Ok((model, metadata))
}

fn write(
    path: &Path,
    tensors: Vec<(String, Vec<usize>, Vec<f32>, u64)>,
    metadata: HashMap<String, String>,
) -> Result<(), CheckpointError> {
    let io = |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    };
    let ids: serde_json::Map<String, serde_json::Value> = tensors
        .iter()
        .map(|(n, _, _, id)| (n.clone(), (*id).into()))
        .collect();
    let mut metadata = metadata;
    metadata.insert(
        PARAM_IDS.to_string(),
        serde_json::Value::Object(ids).to_string(),
    );
    let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .into_iter()
        .map(|(n, s, d, _)| (n, s, d.iter().flat_map(|x| x.to_le_bytes()).collect()))
        .collect();
    let views: Vec<(String, TensorView)> = bytes
        .iter()
        .map(|(n, s, b)| {
            (
                n.clone(),
                TensorView::new(Dtype::F32, s.clone(), b).expect("sizes agree"),
            )
        })
        .collect();
    let serialized =
        safetensors::serialize(views, Some(metadata)).map_err(|e| CheckpointError::Format {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
    aurl_gym::wav::write_atomic(path, &serialized).map_err(io)
}

struct Load<'a> {
    /// Parameter ids by reference name, as saved.
    ids: &'a HashMap<String, u64>,
    /// The file's name of a tensor at a burn path.
    name_of: &'a dyn Fn(&str) -> String,
    path: Vec<String>,
    file: &'a SafeTensors<'a>,
    where_: &'a Path,
    error: Option<CheckpointError>,
}

impl ModuleMapper for Load<'_> {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.path.push(name.into());
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.path.pop();
    }
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        if self.error.is_some() {
            return param;
        }
        let burn_path = self.path.join(".");
        let name = (self.name_of)(&burn_path);
        let view = match self.file.tensor(&name) {
            Ok(v) => v,
            Err(_) => {
                self.error = Some(CheckpointError::Missing {
                    path: self.where_.to_path_buf(),
                    name,
                });
                return param;
            }
        };
        let shape = param.val().dims().to_vec();
        let linear = is_linear_weight(&burn_path, &shape);
        let expected = if linear {
            vec![shape[1], shape[0]]
        } else {
            shape.clone()
        };
        if view.dtype() != Dtype::F32 {
            self.error = Some(CheckpointError::Dtype {
                path: self.where_.to_path_buf(),
                name,
                found: format!("{:?}", view.dtype()),
            });
            return param;
        }
        if view.shape() != expected.as_slice() {
            self.error = Some(CheckpointError::Shape {
                path: self.where_.to_path_buf(),
                name,
                found: view.shape().to_vec(),
                expected,
            });
            return param;
        }
        let data: Vec<f32> = view
            .data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes")))
            .collect();
        let data = if linear {
            transpose(&data, shape[1], shape[0])
        } else {
            data
        };
        let (id, old, mapper) = param.consume();
        let id = self
            .ids
            .get(&name)
            .map_or(id, |&saved| ParamId::from(saved));
        let mut value = Tensor::from_data(TensorData::new(data, shape), &old.device());
        if old.is_require_grad() {
            value = value.require_grad();
        }
        Param::from_mapped_value(id, value, mapper)
    }
}

type Parsed<'a> = (
    SafeTensors<'a>,
    HashMap<String, String>,
    HashMap<String, u64>,
);

pub(crate) fn read(path: &Path) -> Result<Vec<u8>, CheckpointError> {
    std::fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The file's tensors, metadata and saved parameter ids.
pub(crate) fn parse<'a>(bytes: &'a [u8], where_: &Path) -> Result<Parsed<'a>, CheckpointError> {
    let format = |e: safetensors::SafeTensorError| CheckpointError::Format {
        path: where_.to_path_buf(),
        detail: e.to_string(),
    };
    let file = SafeTensors::deserialize(bytes).map_err(format)?;
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(format)?;
    let metadata = header.metadata().clone().unwrap_or_default();
    // Absent (a file another tool wrote): the fresh modules keep their own ids.
    let ids: HashMap<String, u64> = metadata
        .get(PARAM_IDS)
        .and_then(|text| serde_json::from_str(text).ok())
        .unwrap_or_default();
    Ok((file, metadata, ids))
}

/// Reads `path` into the networks (of the same architecture), replacing every tensor.
pub fn load(
    path: &Path,
    online: Online,
    target: Target,
) -> Result<(Online, Target, HashMap<String, String>), CheckpointError> {
    let bytes = read(path)?;
    let (file, metadata, ids) = parse(&bytes, path)?;
    let online = load_into(online, &|p| reference_name(p, false), &file, &ids, path)?;
    let target = load_into(target, &|p| reference_name(p, true), &file, &ids, path)?;
    Ok((online, target, metadata))
}

/// Reads the online network alone from `path`: the whole network of a method without a target
/// (SimSiam), or the encoder an evaluation reads from any method's checkpoint. The target's
/// tensors, where there are some, stay in the file.
pub fn load_online(
    path: &Path,
    online: Online,
) -> Result<(Online, HashMap<String, String>), CheckpointError> {
    let bytes = read(path)?;
    let (file, metadata, ids) = parse(&bytes, path)?;
    let online = load_into(online, &|p| reference_name(p, false), &file, &ids, path)?;
    Ok((online, metadata))
}

/// `module` with every tensor replaced by the file's of the name `name_of` gives its path.
pub(crate) fn load_into<M: Module>(
    module: M,
    name_of: &dyn Fn(&str) -> String,
    file: &SafeTensors,
    ids: &HashMap<String, u64>,
    where_: &Path,
) -> Result<M, CheckpointError> {
    let mut load = Load {
        ids,
        name_of,
        path: Vec::new(),
        file,
        where_,
        error: None,
    };
    let module = module.map(&mut load);
    load.error.map_or(Ok(module), Err)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Row by row: burn's paths and the reference model's names.
    #[test]
    fn names_are_the_reference_model_s() {
        let rows = [
            (
                "encoder.conv1.weight",
                false,
                "online_encoder.net.conv1.weight",
            ),
            ("encoder.bn1.gamma", false, "online_encoder.net.bn1.weight"),
            (
                "encoder.bn1.running_var",
                true,
                "target_encoder.net.bn1.running_var",
            ),
            (
                "encoder.blocks.0.conv1.weight",
                false,
                "online_encoder.net.layer1.0.conv1.weight",
            ),
            (
                "encoder.blocks.3.bn2.beta",
                false,
                "online_encoder.net.layer2.1.bn2.bias",
            ),
            (
                "encoder.blocks.2.downsample.conv.weight",
                false,
                "online_encoder.net.layer2.0.downsample.0.weight",
            ),
            (
                "encoder.blocks.6.downsample.bn.running_mean",
                true,
                "target_encoder.net.layer4.0.downsample.1.running_mean",
            ),
            ("encoder.fc.bias", false, "online_encoder.net.fc.bias"),
            (
                "projector.fc1.weight",
                false,
                "online_encoder.projector.0.weight",
            ),
            (
                "projector.bn.gamma",
                true,
                "target_encoder.projector.1.weight",
            ),
            ("predictor.fc2.bias", false, "online_predictor.3.bias"),
        ];
        for (path, target, want) in rows {
            assert_eq!(reference_name(path, target), want, "{path}");
        }
    }
}
