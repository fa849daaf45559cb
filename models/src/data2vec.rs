//! data2vec's audio model (Baevski et al. 2022; `Data2VecAudioModel` of Hugging Face's
//! transformers), for the paper's "Pre. audio" baseline: a frozen feature extractor whose last
//! hidden state, mean-pooled over time, the paper's linear probe reads. The architecture is
//! transformers', so that `facebook/data2vec-audio-base`'s weights load by their names:
//!
//! - the feature encoder (`feature_extractor.conv_layers.N`): seven 1-d convolutions of the
//!   16 kHz waveform (512 channels, kernels 10, 3, 3, 3, 3, 2, 2, strides 5, 2, 2, 2, 2, 2, 2:
//!   one frame per 20 ms), each followed by a LayerNorm over channels and GELU;
//! - the projection (`feature_projection`): LayerNorm, then a linear map to 768;
//! - the encoder (`encoder`): a relative position embedding of five grouped convolutions
//!   (kernel 19, 16 groups, each with a LayerNorm without parameters and GELU) added to its
//!   input, a LayerNorm, then twelve post-norm transformer layers (12 heads, a feed-forward
//!   of 3 072 with GELU).
//!
//! Inference only: no masking, no dropout, one unpadded clip per row (no attention mask). The
//! configuration reads transformers' `config.json` (its other fields are ignored); its
//! defaults are data2vec-audio-base's.

use burn::module::Module;
use burn::nn::conv::{Conv1d, Conv1dConfig};
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig, PaddingConfig1d};
use burn::tensor::activation::{gelu, softmax};
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

/// The sample rate the model was trained on.
pub const SAMPLE_RATE: u32 = 16_000;

/// The fields of transformers' `Data2VecAudioConfig` that shape the network.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Data2VecAudioConfig {
    pub hidden_size: usize,
    pub num_hidden_layers: usize,
    pub num_attention_heads: usize,
    pub intermediate_size: usize,
    pub conv_dim: Vec<usize>,
    pub conv_kernel: Vec<usize>,
    pub conv_stride: Vec<usize>,
    pub conv_bias: bool,
    /// The position embedding's convolutions (transformers' name for their count).
    pub num_conv_pos_embeddings: usize,
    pub conv_pos_kernel_size: usize,
    pub num_conv_pos_embedding_groups: usize,
    pub layer_norm_eps: f64,
    pub hidden_act: String,
    pub feat_extract_activation: String,
}

impl Default for Data2VecAudioConfig {
    /// data2vec-audio-base's.
    fn default() -> Self {
        Data2VecAudioConfig {
            hidden_size: 768,
            num_hidden_layers: 12,
            num_attention_heads: 12,
            intermediate_size: 3072,
            conv_dim: vec![512; 7],
            conv_kernel: vec![10, 3, 3, 3, 3, 2, 2],
            conv_stride: vec![5, 2, 2, 2, 2, 2, 2],
            conv_bias: false,
            num_conv_pos_embeddings: 5,
            conv_pos_kernel_size: 19,
            num_conv_pos_embedding_groups: 16,
            layer_norm_eps: 1e-5,
            hidden_act: "gelu".into(),
            feat_extract_activation: "gelu".into(),
        }
    }
}

impl Data2VecAudioConfig {
    /// Refuses what this implementation does not build, naming the field.
    pub fn check(&self) -> Result<(), String> {
        let layers = self.conv_dim.len();
        if layers == 0 || self.conv_kernel.len() != layers || self.conv_stride.len() != layers {
            return Err(format!(
                "conv_dim, conv_kernel and conv_stride: one entry per convolution, and at least one (they have {}, {} and {})",
                layers,
                self.conv_kernel.len(),
                self.conv_stride.len()
            ));
        }
        for (field, value) in [
            ("hidden_act", &self.hidden_act),
            ("feat_extract_activation", &self.feat_extract_activation),
        ] {
            if value != "gelu" {
                return Err(format!("{field} {value:?}: only \"gelu\" is built"));
            }
        }
        let divides = |field: &str, n: usize| {
            if n == 0 || !self.hidden_size.is_multiple_of(n) {
                Err(format!(
                    "{field} {n}: must divide hidden_size {}",
                    self.hidden_size
                ))
            } else {
                Ok(())
            }
        };
        divides("num_attention_heads", self.num_attention_heads)?;
        divides(
            "num_conv_pos_embedding_groups",
            self.num_conv_pos_embedding_groups,
        )?;
        if self.conv_kernel.contains(&0) || self.conv_stride.contains(&0) {
            return Err("conv_kernel and conv_stride: every entry at least 1".into());
        }
        Ok(())
    }

    /// The frames the feature encoder makes of `samples` samples (0 if too few).
    pub fn frames(&self, samples: usize) -> usize {
        self.conv_kernel
            .iter()
            .zip(&self.conv_stride)
            .fold(
                samples,
                |n, (&k, &s)| if n < k { 0 } else { (n - k) / s + 1 },
            )
    }

    pub fn init(&self, device: &Device) -> Data2VecAudio {
        let mut conv_layers = Vec::new();
        let mut channels = 1;
        for ((&dim, &kernel), &stride) in self
            .conv_dim
            .iter()
            .zip(&self.conv_kernel)
            .zip(&self.conv_stride)
        {
            conv_layers.push(ConvLayer {
                conv: Conv1dConfig::new(channels, dim, kernel)
                    .with_stride(stride)
                    .with_bias(self.conv_bias)
                    .init(device),
                // transformers' default epsilon here, not the configuration's.
                layer_norm: LayerNormConfig::new(dim).init(device),
            });
            channels = dim;
        }
        let hidden = self.hidden_size;
        let linear = |i, o| LinearConfig::new(i, o).init(device);
        let norm = || {
            LayerNormConfig::new(hidden)
                .with_epsilon(self.layer_norm_eps)
                .init(device)
        };
        let k = self.conv_pos_kernel_size;
        Data2VecAudio {
            feature_extractor: FeatureEncoder { conv_layers },
            feature_projection: FeatureProjection {
                layer_norm: LayerNormConfig::new(channels)
                    .with_epsilon(self.layer_norm_eps)
                    .init(device),
                projection: linear(channels, hidden),
            },
            encoder: Encoder {
                pos_conv_embed: PositionalConvEmbedding {
                    layers: (0..self.num_conv_pos_embeddings)
                        .map(|_| PositionalConvLayer {
                            conv: Conv1dConfig::new(hidden, hidden, k)
                                .with_padding(PaddingConfig1d::Explicit(k / 2, k / 2))
                                .with_groups(self.num_conv_pos_embedding_groups)
                                .init(device),
                        })
                        .collect(),
                    // An even kernel's padding makes one frame too many, which is cut.
                    cut_last: k.is_multiple_of(2),
                },
                layer_norm: norm(),
                layers: (0..self.num_hidden_layers)
                    .map(|_| EncoderLayer {
                        attention: Attention {
                            q_proj: linear(hidden, hidden),
                            k_proj: linear(hidden, hidden),
                            v_proj: linear(hidden, hidden),
                            out_proj: linear(hidden, hidden),
                            heads: self.num_attention_heads,
                        },
                        layer_norm: norm(),
                        feed_forward: FeedForward {
                            intermediate_dense: linear(hidden, self.intermediate_size),
                            output_dense: linear(self.intermediate_size, hidden),
                        },
                        final_layer_norm: norm(),
                    })
                    .collect(),
            },
        }
    }
}

#[derive(Module, Debug)]
pub struct ConvLayer {
    pub conv: Conv1d,
    pub layer_norm: LayerNorm,
}

#[derive(Module, Debug)]
pub struct FeatureEncoder {
    pub conv_layers: Vec<ConvLayer>,
}

#[derive(Module, Debug)]
pub struct FeatureProjection {
    pub layer_norm: LayerNorm,
    pub projection: Linear,
}

#[derive(Module, Debug)]
pub struct PositionalConvLayer {
    pub conv: Conv1d,
}

#[derive(Module, Debug)]
pub struct PositionalConvEmbedding {
    pub layers: Vec<PositionalConvLayer>,
    #[module(skip)]
    cut_last: bool,
}

#[derive(Module, Debug)]
pub struct Attention {
    pub q_proj: Linear,
    pub k_proj: Linear,
    pub v_proj: Linear,
    pub out_proj: Linear,
    #[module(skip)]
    heads: usize,
}

#[derive(Module, Debug)]
pub struct FeedForward {
    pub intermediate_dense: Linear,
    pub output_dense: Linear,
}

#[derive(Module, Debug)]
pub struct EncoderLayer {
    pub attention: Attention,
    pub layer_norm: LayerNorm,
    pub feed_forward: FeedForward,
    pub final_layer_norm: LayerNorm,
}

#[derive(Module, Debug)]
pub struct Encoder {
    pub pos_conv_embed: PositionalConvEmbedding,
    pub layer_norm: LayerNorm,
    pub layers: Vec<EncoderLayer>,
}

#[derive(Module, Debug)]
pub struct Data2VecAudio {
    pub feature_extractor: FeatureEncoder,
    pub feature_projection: FeatureProjection,
    pub encoder: Encoder,
}

/// A LayerNorm over the channels of (batch, channels, frames).
fn norm_channels(norm: &LayerNorm, x: Tensor<3>) -> Tensor<3> {
    norm.forward(x.swap_dims(1, 2)).swap_dims(1, 2)
}

/// LayerNorm over the last dimension without a scale or shift (transformers'
/// `elementwise_affine=False`, epsilon 1e-5).
fn plain_layer_norm(x: Tensor<3>) -> Tensor<3> {
    let mean = x.clone().mean_dim(2);
    let centred = x - mean;
    let variance = centred.clone().square().mean_dim(2);
    centred / (variance + 1e-5).sqrt()
}

impl Attention {
    fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let [batch, frames, hidden] = x.dims();
        let head = hidden / self.heads;
        let split = |t: Tensor<3>| t.reshape([batch, frames, self.heads, head]).swap_dims(1, 2);
        let q = split(self.q_proj.forward(x.clone())) * (head as f64).powf(-0.5);
        let k = split(self.k_proj.forward(x.clone()));
        let v = split(self.v_proj.forward(x));
        let weights = softmax(q.matmul(k.swap_dims(2, 3)), 3);
        let out = weights
            .matmul(v)
            .swap_dims(1, 2)
            .reshape([batch, frames, hidden]);
        self.out_proj.forward(out)
    }
}

impl EncoderLayer {
    fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let x = self
            .layer_norm
            .forward(x.clone() + self.attention.forward(x));
        let ff = self.feed_forward.output_dense.forward(gelu(
            self.feed_forward.intermediate_dense.forward(x.clone()),
        ));
        self.final_layer_norm.forward(x + ff)
    }
}

impl Data2VecAudio {
    /// The last hidden state, (batch, frames, hidden), of `waveforms`: (batch, samples) at
    /// 16 kHz, each normalised as the model's feature extractor does ([`normalise_waveform`]).
    pub fn forward(&self, waveforms: Tensor<2>) -> Tensor<3> {
        let mut x = waveforms.unsqueeze_dim::<3>(1);
        for layer in &self.feature_extractor.conv_layers {
            x = gelu(norm_channels(&layer.layer_norm, layer.conv.forward(x)));
        }
        // (batch, frames, channels) from here.
        let x = x.swap_dims(1, 2);
        let projection = &self.feature_projection;
        let x = projection
            .projection
            .forward(projection.layer_norm.forward(x));
        let embed = &self.encoder.pos_conv_embed;
        let mut p = x.clone().swap_dims(1, 2);
        for layer in &embed.layers {
            p = layer.conv.forward(p);
            if embed.cut_last {
                let [b, c, t] = p.dims();
                p = p.slice([0..b, 0..c, 0..t - 1]);
            }
            p = gelu(plain_layer_norm(p.swap_dims(1, 2)).swap_dims(1, 2));
        }
        let mut x = self.encoder.layer_norm.forward(x + p.swap_dims(1, 2));
        for layer in &self.encoder.layers {
            x = layer.forward(x);
        }
        x
    }

    /// The mean over frames of the last hidden state, (batch, hidden): what the baseline
    /// probes.
    pub fn pooled(&self, waveforms: Tensor<2>) -> Tensor<2> {
        let hidden = self.forward(waveforms);
        let [batch, _, width] = hidden.dims();
        hidden.mean_dim(1).reshape([batch, width])
    }
}

/// A clip as the model's feature extractor gives it to the model (`do_normalize`): zero mean
/// and unit variance, the variance's epsilon 1e-7, as transformers' `Wav2Vec2FeatureExtractor`.
pub fn normalise_waveform(samples: &[f32]) -> Vec<f32> {
    let n = samples.len().max(1) as f64;
    let mean = samples.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
    let variance = samples
        .iter()
        .map(|&v| (f64::from(v) - mean).powi(2))
        .sum::<f64>()
        / n;
    let scale = 1.0 / (variance + 1e-7).sqrt();
    samples
        .iter()
        .map(|&v| ((f64::from(v) - mean) * scale) as f32)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_base_configuration_makes_one_frame_per_20_ms_and_has_its_parameters() {
        let c = Data2VecAudioConfig::default();
        c.check().unwrap();
        // 4 s at 16 kHz: 199 frames, as the model's receptive field of 400 samples at a hop
        // of 320 gives.
        assert_eq!(c.frames(64_000), 199);
        assert_eq!(c.frames(399), 0);
        assert_eq!(c.frames(400), 1);
    }

    #[test]
    fn configurations_it_cannot_build_are_refused_by_field() {
        let base = Data2VecAudioConfig::default();
        for (bad, field) in [
            (
                Data2VecAudioConfig {
                    conv_stride: vec![5, 2],
                    ..base.clone()
                },
                "conv_stride",
            ),
            (
                Data2VecAudioConfig {
                    hidden_act: "relu".into(),
                    ..base.clone()
                },
                "hidden_act",
            ),
            (
                Data2VecAudioConfig {
                    num_attention_heads: 7,
                    ..base.clone()
                },
                "num_attention_heads",
            ),
        ] {
            let e = bad.check().unwrap_err();
            assert!(e.contains(field), "{e}");
        }
    }

    #[test]
    fn a_normalised_clip_has_zero_mean_and_unit_variance() {
        let clip: Vec<f32> = (0..1000)
            .map(|i| (i as f32 * 0.1).sin() * 0.3 + 0.2)
            .collect();
        let x = normalise_waveform(&clip);
        let mean = x.iter().sum::<f32>() / 1000.0;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / 1000.0;
        assert!(
            mean.abs() < 1e-5 && (var - 1.0).abs() < 1e-4,
            "{mean} {var}"
        );
    }
}
