//! torchvision's ResNet-18 (`torchvision.models.resnet18`), for the paper's video baseline: an
//! ImageNet network, frozen, whose 512-d pooled features of five frames are concatenated and
//! probed. It is torchvision's network exactly, so that its ImageNet weights load by their
//! state-dict names (`conv1.weight`, `layer2.0.downsample.1.running_var`, `fc.bias`, ...): a
//! 7x7 stem of stride 2 on RGB, max-pooling, the four stages of two BasicBlocks at
//! 64/128/256/512 channels (strides 1/2/2/2), a global average pool and the 1 000-way `fc`.
//!
//! The BasicBlocks are the AuRL encoder's ([`crate::encoder`]), which is this network with a
//! stride-1 stem on spectrogram channels and a (4, 6) pool. `width` scales the channels as it
//! does there: torchvision has no such knob, but a narrow copy built from torchvision's own
//! blocks in PyTorch (the reference fixture's script does so) makes a small committed test
//! of the same code; 1.0 is torchvision's network.

use crate::conv::TapConv;
use crate::encoder::{BasicBlock, STAGE_CHANNELS, basic_blocks};
use burn::module::Module;
use burn::nn::pool::{AdaptiveAvgPool2d, AdaptiveAvgPool2dConfig, MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig, PaddingConfig2d, Relu};
use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};

/// ImageNet's per-channel mean and standard deviation, RGB, on pixels scaled to [0, 1]: the
/// normalisation torchvision's weights were trained with.
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResNet18Config {
    /// Multiplies every stage's channels (1.0: torchvision's).
    pub width: f64,
    /// `fc`'s outputs (ImageNet's 1 000 classes).
    pub classes: usize,
}

impl Default for ResNet18Config {
    fn default() -> Self {
        ResNet18Config {
            width: 1.0,
            classes: 1000,
        }
    }
}

impl ResNet18Config {
    /// Each stage's channels at this width, at least 1.
    pub fn stage_channels(&self) -> [usize; 4] {
        STAGE_CHANNELS.map(|c| ((c as f64 * self.width).round() as usize).max(1))
    }

    /// The pooled features' size: the last stage's channels (512 at width 1).
    pub fn features(&self) -> usize {
        self.stage_channels()[3]
    }

    pub fn init(&self, device: &Device) -> ResNet18 {
        let channels = self.stage_channels();
        let blocks = basic_blocks(&channels, device);
        ResNet18 {
            conv1: TapConv::new(3, channels[0], 7, 2, 3, device),
            bn1: BatchNormConfig::new(channels[0]).init(device),
            relu: Relu::new(),
            maxpool: MaxPool2dConfig::new([3, 3])
                .with_strides([2, 2])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(),
            blocks,
            avgpool: AdaptiveAvgPool2dConfig::new([1, 1]).init(),
            fc: LinearConfig::new(channels[3], self.classes).init(device),
        }
    }
}

#[derive(Module, Debug)]
pub struct ResNet18 {
    pub conv1: TapConv,
    pub bn1: BatchNorm,
    pub relu: Relu,
    pub maxpool: MaxPool2d,
    /// The eight BasicBlocks, stage by stage (torchvision's `layer1.0` ... `layer4.1`).
    pub blocks: Vec<BasicBlock>,
    pub avgpool: AdaptiveAvgPool2d,
    pub fc: Linear,
}

impl ResNet18 {
    /// The globally pooled features, (batch, 512 at width 1), of `x`: (batch, 3, height,
    /// width), ImageNet-normalised ([`normalised_images`]). What the video baseline probes.
    pub fn features(&self, x: Tensor<4>) -> Tensor<2> {
        let mut y = self
            .maxpool
            .forward(self.relu.forward(self.bn1.forward(self.conv1.forward(x))));
        for block in &self.blocks {
            y = block.forward(y);
        }
        self.avgpool.forward(y).flatten(1, 3)
    }

    /// The class scores, (batch, classes), as torchvision's `forward` gives them.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<2> {
        self.fc.forward(self.features(x))
    }
}

/// RGB frames (each `height * width * 3` bytes, rows from the top) as the network's input,
/// (frames, 3, height, width): scaled to [0, 1] and normalised by ImageNet's statistics, as
/// torchvision's `ToTensor` and `Normalize` do. `None` if a frame is not that size.
pub fn normalised_images(
    frames: &[&[u8]],
    width: usize,
    height: usize,
    device: &Device,
) -> Option<Tensor<4>> {
    let plane = width * height;
    if frames.iter().any(|f| f.len() != plane * 3) {
        return None;
    }
    let mut data = Vec::with_capacity(frames.len() * plane * 3);
    for frame in frames {
        for c in 0..3 {
            data.extend(
                frame[c..]
                    .iter()
                    .step_by(3)
                    .map(|&v| (f32::from(v) / 255.0 - IMAGENET_MEAN[c]) / IMAGENET_STD[c]),
            );
        }
    }
    Some(Tensor::from_data(
        TensorData::new(data, [frames.len(), 3, height, width]),
        device,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::named_tensors;

    #[test]
    fn torchvision_s_shapes_at_width_one() {
        let device = Device::flex();
        let net = ResNet18Config::default().init(&device);
        // torchvision's resnet18: 11 689 512 parameters.
        assert_eq!(crate::trainable_params(&net), 11_689_512);
        let x = Tensor::<4>::zeros([1, 3, 64, 64], &device);
        assert_eq!(net.features(x.clone()).dims(), [1, 512]);
        assert_eq!(net.forward(x).dims(), [1, 1000]);
        let tensors = named_tensors(&net);
        assert_eq!(tensors.len(), 122 - 20, "weights and running statistics");
    }

    #[test]
    fn frames_are_normalised_channel_by_channel() {
        let device = Device::flex();
        // One 2x1 frame: a white pixel and a black one.
        let frame = [255u8, 255, 255, 0, 0, 0];
        let x = normalised_images(&[&frame], 2, 1, &device).unwrap();
        assert_eq!(x.dims(), [1, 3, 1, 2]);
        let v = x.into_data().convert::<f32>().try_to_vec::<f32>().unwrap();
        for c in 0..3 {
            let white = (1.0 - IMAGENET_MEAN[c]) / IMAGENET_STD[c];
            let black = -IMAGENET_MEAN[c] / IMAGENET_STD[c];
            assert!((v[2 * c] - white).abs() < 1e-6 && (v[2 * c + 1] - black).abs() < 1e-6);
        }
        assert!(normalised_images(&[&frame[..5]], 2, 1, &device).is_none());
    }
}
