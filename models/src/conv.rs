//! The encoder's 3x3 and 1x1 convolutions, lowered so that the batch's positions share one
//! matrix product: the padded input's kernel taps (shifted, strided views) are stacked into
//! columns of (taps x input channels) by (batch x output positions), and one product with the
//! weight, (output channels) by (taps x input channels), gives every sample's output at once.
//! The backward pass is autodiff's through that product, so the weight's and the input's
//! gradients are two more products of the same good shape.
//!
//! Why not burn's `Conv2d` throughout: burn-flex 0.22 runs one product per sample, whose
//! columns are that sample's positions, and its weight gradient is a convolution whose
//! "positions" are the nine taps. After the encoder's strides a spectrogram has few positions
//! (116 per sample in the second stage, 30 in the third, 8 in the last), so those products are
//! thin (512 x 4 608 by 8 in the last stage) and run far from the matrix kernels' peak
//! (BENCHMARKS.md: a quarter of PyTorch's throughput, most of the time in the thin-matrix
//! kernels). Stacked columns cost memory, though, which autodiff keeps for the backward pass
//! (burn's lowering rebuilds its own); so from [`BURN_FROM_POSITIONS`] positions per sample,
//! where burn's products are wide enough, burn's convolution runs instead (measured: a higher
//! threshold is no faster and takes a fifth more memory).
//!
//! On libtorch the encoder calls `conv2d` throughout, which is libtorch's own convolution
//! (oneDNN on the CPU, cuDNN on CUDA): on the CPU it beats the taps (see [`taps_pay_on`]).
//!
//! The module holds the same `weight` tensor, (out, in, k, k), as `Conv2d` does and as
//! PyTorch names it, so checkpoints are unchanged; it starts as the authors' do (Kaiming
//! normal over the fan-out). Convolutions here have no bias (BatchNorm follows each).

use burn::module::{Module, Param};
use burn::nn::Initializer;
use burn::tensor::module::conv2d;
use burn::tensor::ops::{ConvOptions, PadMode};
use burn::tensor::{Device, Tensor, s};

#[derive(Module, Debug)]
pub struct TapConv {
    /// (out channels, in channels, kernel, kernel).
    pub weight: Param<Tensor<4>>,
    #[module(skip)]
    stride: usize,
    #[module(skip)]
    padding: usize,
}

impl TapConv {
    pub fn new(
        in_channels: usize,
        out_channels: usize,
        kernel: usize,
        stride: usize,
        padding: usize,
        device: &Device,
    ) -> Self {
        let taps = kernel * kernel;
        // As the reference: Kaiming normal over the fan-out, for ReLU (std sqrt(2 / fan_out)).
        let weight = Initializer::KaimingNormal {
            gain: std::f64::consts::SQRT_2,
            fan_out_only: true,
        }
        .init_with(
            [out_channels, in_channels, kernel, kernel],
            Some(in_channels * taps),
            Some(out_channels * taps),
            device,
        );
        TapConv {
            weight,
            stride,
            padding,
        }
    }

    /// The output's (height, width) for an input of `height` x `width`.
    pub fn output_size(&self, height: usize, width: usize) -> [usize; 2] {
        let k = self.weight.dims()[2];
        let out = |n: usize| (n + 2 * self.padding - k) / self.stride + 1;
        [out(height), out(width)]
    }

    /// `x`: (batch, in channels, height, width).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let [batch, channels, height, width] = x.dims();
        let [out_channels, _, kernel, _] = self.weight.dims();
        let [oh, ow] = self.output_size(height, width);
        if oh * ow >= BURN_FROM_POSITIONS || !taps_pay_on(&x.device()) {
            // Enough positions per sample for burn's own lowering, which keeps less memory
            // (it rebuilds its columns in the backward pass instead of keeping them), or a
            // backend whose convolution is its own.
            let (s, p) = (self.stride, self.padding);
            return conv2d(
                x,
                self.weight.val(),
                None,
                ConvOptions::new([s, s], [p, p], [1, 1], 1),
            );
        }
        let p = self.padding;
        let x = if p > 0 {
            x.pad((p, p, p, p), PadMode::Constant(0.0))
        } else {
            x
        };
        // Channels first: each tap's columns are then (batch, position) in order.
        let x = x.swap_dims(0, 1);
        let step = self.stride as isize;
        let mut taps = Vec::with_capacity(kernel * kernel);
        for kh in 0..kernel {
            for kw in 0..kernel {
                let h_end = kh + self.stride * (oh - 1) + 1;
                let w_end = kw + self.stride * (ow - 1) + 1;
                taps.push(
                    x.clone()
                        .slice(s![.., .., kh..h_end;step, kw..w_end;step])
                        .reshape([channels, batch * oh * ow]),
                );
            }
        }
        // One product: (out) x (taps x in) by (taps x in) x (batch x positions).
        let columns = Tensor::cat(taps, 0);
        let weight = self
            .weight
            .val()
            .permute([0, 2, 3, 1])
            .reshape([out_channels, kernel * kernel * channels]);
        weight
            .matmul(columns)
            .reshape([out_channels, batch, oh, ow])
            .swap_dims(0, 1)
    }
}

/// From this many output positions per sample, burn's convolution's products are wide enough.
pub const BURN_FROM_POSITIONS: usize = 256;

/// Whether the stacked taps beat the backend's own convolution.
/// - `flex`: yes, for the reason the module gives.
/// - libtorch: no. On a 2-core AMD EPYC at width 1, against PyTorch in the same run, the taps
///   gave 1.11x its samples/s on crops and 0.77x on whole clips, over its peak memory; libtorch's
///   own convolution gives 1.14-1.23x and 0.91-0.97x, under it (BENCHMARKS.md, "On libtorch").
///   On CUDA (`tch-cuda`) it is cuDNN's, not measured here.
/// - CubeCL's backends (wgpu, vulkan, cuda): kept, though neither way has been timed on a
///   GPU. Built as aurl builds wgpu, without autotune, their convolution is a direct kernel
///   (burn-cubecl's `ConvStrategy::Direct`), while the taps are one matrix product; and the
///   taps are the path the lavapipe tests check.
fn taps_pay_on(device: &Device) -> bool {
    #[cfg(feature = "tch")]
    if matches!(
        device.clone().inner().as_dispatch(),
        burn_dispatch::DispatchDevice::LibTorch(_)
    ) {
        return false;
    }
    let _ = device;
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::PaddingConfig2d;
    use burn::nn::conv::Conv2dConfig;
    use burn::tensor::Distribution;

    /// Row by row (kernel, stride, padding, input): the same weights give what burn's own
    /// convolution gives, to float rounding, on both lowerings.
    #[test]
    fn the_sum_over_taps_equals_a_convolution() {
        let device = Device::flex();
        let rows = [
            (3, 1, 1, [2, 3, 5, 9]),
            (3, 2, 1, [3, 4, 8, 29]),
            (3, 2, 1, [2, 2, 1, 8]),
            (1, 2, 0, [2, 4, 4, 15]),
            (1, 1, 0, [1, 3, 2, 2]),
            // The stem on a reference crop.
            (7, 1, 3, [3, 2, 4, 14]),
            // Past BURN_FROM_POSITIONS: burn's own lowering.
            (3, 1, 1, [2, 2, 16, 20]),
        ];
        for (kernel, stride, padding, shape) in rows {
            let ours = TapConv::new(shape[1], 6, kernel, stride, padding, &device);
            let mut theirs = Conv2dConfig::new([shape[1], 6], [kernel, kernel])
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(
                    padding, padding, padding, padding,
                ))
                .with_bias(false)
                .init(&device);
            theirs.weight = Param::from_tensor(ours.weight.val());
            let x = Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), &device);
            let (a, b) = (ours.forward(x.clone()), theirs.forward(x));
            assert_eq!(a.dims(), b.dims(), "{kernel} {stride} {padding} {shape:?}");
            let worst = (a - b)
                .abs()
                .max()
                .into_data()
                .convert::<f32>()
                .try_to_vec::<f32>()
                .unwrap()[0];
            assert!(
                worst < 1e-5,
                "{kernel} {stride} {padding} {shape:?}: {worst}"
            );
        }
    }
}
