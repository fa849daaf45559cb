//! ImageNet weights a user brings for the video baseline: torchvision's ResNet-18 state dict,
//! as torchvision publishes it (`resnet18-f37072fd.pth`, by `torch.save`) or as safetensors
//! (the same names, e.g. `model.safetensors` of the Hugging Face Hub's `timm/resnet18.tv_in1k`).
//! Nothing is fetched: the file is read from where the user puts it.
//!
//! Either kind of file is read as [`foreign`] reads it, then checked: every tensor of the
//! network by torchvision's name and shape, in f32, an error naming the first that is missing
//! or different. Tensors the network has no use for (`num_batches_tracked`, anything else a
//! file holds) are left alone.

use super::checkpoint::{self, CheckpointError};
use super::foreign;
use aurl_models::encoder::STAGE_CHANNELS;
use aurl_models::{ResNet18, ResNet18Config};
use burn::tensor::Device;
use std::collections::HashMap;
use std::path::Path;

/// torchvision's name of the tensor at burn path `path` of a [`ResNet18`]
/// (`blocks.3.downsample.bn.gamma` is `layer2.1.downsample.1.weight`).
pub fn torchvision_name(path: &str) -> String {
    checkpoint::leaf(checkpoint::encoder_name(path))
}

/// `model` with every tensor replaced by the file's of its torchvision name.
pub fn load_resnet18(path: &Path, model: ResNet18) -> Result<ResNet18, CheckpointError> {
    let bytes = foreign::safetensors_bytes(path)?;
    let (file, _, _) = checkpoint::parse(&bytes, path)?;
    checkpoint::load_into(model, &torchvision_name, &file, &HashMap::new(), path)
}

/// The ResNet-18 a weights file holds, of the width and classes its stem and `fc` say
/// (torchvision's own: width 1, 1 000 classes), with its weights.
pub fn load_resnet18_file(
    path: &Path,
    device: &Device,
) -> Result<(ResNet18, ResNet18Config), CheckpointError> {
    let bytes = foreign::safetensors_bytes(path)?;
    let (file, _, _) = checkpoint::parse(&bytes, path)?;
    let shape = |name: &str| {
        file.tensor(name)
            .map(|t| t.shape().to_vec())
            .map_err(|_| CheckpointError::Missing {
                path: path.to_path_buf(),
                name: name.into(),
            })
    };
    let (stem, fc) = (shape("conv1.weight")?, shape("fc.weight")?);
    let config = ResNet18Config {
        width: stem[0] as f64 / STAGE_CHANNELS[0] as f64,
        classes: fc[0],
    };
    let model = checkpoint::load_into(
        config.init(device),
        &torchvision_name,
        &file,
        &HashMap::new(),
        path,
    )?;
    Ok((model, config))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Row by row: burn's paths and torchvision's names.
    #[test]
    fn names_are_torchvision_s() {
        for (path, name) in [
            ("conv1.weight", "conv1.weight"),
            ("bn1.gamma", "bn1.weight"),
            ("bn1.beta", "bn1.bias"),
            ("bn1.running_var", "bn1.running_var"),
            ("blocks.0.conv1.weight", "layer1.0.conv1.weight"),
            ("blocks.3.bn2.running_mean", "layer2.1.bn2.running_mean"),
            (
                "blocks.6.downsample.conv.weight",
                "layer4.0.downsample.0.weight",
            ),
            ("blocks.6.downsample.bn.beta", "layer4.0.downsample.1.bias"),
            ("fc.weight", "fc.weight"),
            ("fc.bias", "fc.bias"),
        ] {
            assert_eq!(torchvision_name(path), name, "{path}");
        }
    }
}
