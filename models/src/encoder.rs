//! The AuRL encoder, "resnetish-18": a ResNet-18 of BasicBlocks [2, 2, 2, 2] whose stem keeps
//! the spectrogram's resolution (a 7x7 convolution of stride 1, not 2: a 16-band mel
//! spectrogram is small), with one input channel per microphone, then max-pooling, the four
//! stages at 64/128/256/512 channels (strides 1/2/2/2), an adaptive average pool to (4, 6) and
//! a linear map of the pooled 12 288 values to the 512-d latent. Convolutions carry no bias
//! (BatchNorm follows each), as torchvision's ResNet, which the authors' model builds on, and
//! start as the authors' do: Kaiming-normal over the fan-out, BatchNorm at scale 1, shift 0.
//! Every convolution is a [`TapConv`], lowered batch-wide where a sample has few positions.
//!
//! `width` scales every stage's channels (0.25: 16/32/64/128), so that tests and CPU demos
//! train the same architecture in minutes; 1.0 is the paper's.

use crate::conv::TapConv;
use burn::module::Module;
use burn::nn::pool::{AdaptiveAvgPool2d, AdaptiveAvgPool2dConfig, MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig, PaddingConfig2d, Relu};
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

/// The paper's stage widths at `width` 1.
pub const STAGE_CHANNELS: [usize; 4] = [64, 128, 256, 512];
/// The stages' strides.
pub const STAGE_STRIDES: [usize; 4] = [1, 2, 2, 2];
/// BasicBlocks per stage.
pub const STAGE_BLOCKS: [usize; 4] = [2, 2, 2, 2];
/// The adaptive pool's output, (mel, time).
pub const POOLED: [usize; 2] = [4, 6];
/// The latent's size.
pub const LATENT: usize = 512;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EncoderConfig {
    /// Microphones: the spectrogram's channels.
    pub in_channels: usize,
    /// Multiplies every stage's channels (1.0: the paper's).
    pub width: f64,
}

impl EncoderConfig {
    pub fn new(in_channels: usize) -> Self {
        EncoderConfig {
            in_channels,
            width: 1.0,
        }
    }

    /// Each stage's channels at this width, at least 1.
    pub fn stage_channels(&self) -> [usize; 4] {
        STAGE_CHANNELS.map(|c| ((c as f64 * self.width).round() as usize).max(1))
    }

    /// The pooled features' size: the last stage's channels times the pool's cells (12 288
    /// at width 1).
    pub fn pooled_features(&self) -> usize {
        self.stage_channels()[3] * POOLED[0] * POOLED[1]
    }

    pub fn init(&self, device: &Device) -> ResNetish18 {
        let channels = self.stage_channels();
        let stem = channels[0];
        let blocks = basic_blocks(&channels, device);
        ResNetish18 {
            conv1: TapConv::new(self.in_channels, stem, 7, 1, 3, device),
            bn1: BatchNormConfig::new(stem).init(device),
            relu: Relu::new(),
            maxpool: MaxPool2dConfig::new([3, 3])
                .with_strides([2, 2])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(),
            blocks,
            avgpool: AdaptiveAvgPool2dConfig::new(POOLED).init(),
            fc: LinearConfig::new(self.pooled_features(), LATENT).init(device),
        }
    }
}

/// The four stages of a ResNet-18's basic blocks ([`STAGE_BLOCKS`] each, the first of a stage
/// striding by [`STAGE_STRIDES`]), from the stem's width `channels[0]` on.
pub(crate) fn basic_blocks(channels: &[usize; 4], device: &Device) -> Vec<BasicBlock> {
    let mut blocks = Vec::new();
    let mut in_channels = channels[0];
    for stage in 0..4 {
        for block in 0..STAGE_BLOCKS[stage] {
            let stride = if block == 0 { STAGE_STRIDES[stage] } else { 1 };
            blocks.push(BasicBlock::new(
                in_channels,
                channels[stage],
                stride,
                device,
            ));
            in_channels = channels[stage];
        }
    }
    blocks
}

/// Two 3x3 convolutions with a shortcut; a 1x1 convolution on the shortcut where the block
/// changes the resolution or the channels.
#[derive(Module, Debug)]
pub struct BasicBlock {
    pub conv1: TapConv,
    pub bn1: BatchNorm,
    pub conv2: TapConv,
    pub bn2: BatchNorm,
    pub downsample: Option<Downsample>,
    relu: Relu,
}

#[derive(Module, Debug)]
pub struct Downsample {
    pub conv: TapConv,
    pub bn: BatchNorm,
}

impl BasicBlock {
    fn new(in_channels: usize, out_channels: usize, stride: usize, device: &Device) -> Self {
        let downsample = (stride != 1 || in_channels != out_channels).then(|| Downsample {
            conv: TapConv::new(in_channels, out_channels, 1, stride, 0, device),
            bn: BatchNormConfig::new(out_channels).init(device),
        });
        BasicBlock {
            conv1: TapConv::new(in_channels, out_channels, 3, stride, 1, device),
            bn1: BatchNormConfig::new(out_channels).init(device),
            conv2: TapConv::new(out_channels, out_channels, 3, 1, 1, device),
            bn2: BatchNormConfig::new(out_channels).init(device),
            downsample,
            relu: Relu::new(),
        }
    }

    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let shortcut = match &self.downsample {
            Some(d) => d.bn.forward(d.conv.forward(x.clone())),
            None => x.clone(),
        };
        let y = self.relu.forward(self.bn1.forward(self.conv1.forward(x)));
        let y = self.bn2.forward(self.conv2.forward(y));
        self.relu.forward(y + shortcut)
    }
}

#[derive(Module, Debug)]
pub struct ResNetish18 {
    pub conv1: TapConv,
    pub bn1: BatchNorm,
    pub relu: Relu,
    pub maxpool: MaxPool2d,
    /// The eight BasicBlocks, stage by stage.
    pub blocks: Vec<BasicBlock>,
    pub avgpool: AdaptiveAvgPool2d,
    pub fc: Linear,
}

/// What the encoder gives: the pooled features (what the reference code's BYOL learns from)
/// and the latent (what the probe reads).
pub struct Encoded {
    /// (batch, last stage's channels x 4 x 6), flattened channel-major as PyTorch's `flatten`.
    pub pooled: Tensor<2>,
    /// (batch, 512).
    pub latent: Tensor<2>,
}

impl ResNetish18 {
    /// `x`: (batch, microphones, mel bands, frames).
    pub fn forward(&self, x: Tensor<4>) -> Encoded {
        let pooled = self.features(x);
        let latent = self.fc.forward(pooled.clone());
        Encoded { pooled, latent }
    }

    /// Every BatchNorm of the encoder, stem first, block by block.
    pub fn batch_norms_mut(&mut self) -> Vec<&mut BatchNorm> {
        let mut out = vec![&mut self.bn1];
        for block in &mut self.blocks {
            out.push(&mut block.bn1);
            out.push(&mut block.bn2);
            if let Some(d) = &mut block.downsample {
                out.push(&mut d.bn);
            }
        }
        out
    }

    /// The pooled 12 288-d features alone (the final linear layer unused).
    pub fn features(&self, x: Tensor<4>) -> Tensor<2> {
        let mut y = self
            .maxpool
            .forward(self.relu.forward(self.bn1.forward(self.conv1.forward(x))));
        for block in &self.blocks {
            y = block.forward(y);
        }
        self.avgpool.forward(y).flatten(1, 3)
    }
}
