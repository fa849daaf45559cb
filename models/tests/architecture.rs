//! The networks are the architecture the paper and its reference code describe: their parameter counts
//! equal the arithmetic of the layers, and their shapes follow the paper's inputs.

use aurl_models::encoder::{EncoderConfig, LATENT};
use aurl_models::heads::{HIDDEN, MlpConfig, PROJECTION};
use aurl_models::summary;
use aurl_models::trainable_params;
use burn::tensor::{Device, Tensor};

/// A bias-free k x k convolution, and a BatchNorm's scale and shift.
fn conv(i: usize, o: usize, k: usize) -> usize {
    i * o * k * k
}
fn bn(c: usize) -> usize {
    2 * c
}
fn linear(i: usize, o: usize) -> usize {
    i * o + o
}

/// The encoder's parameters by hand: the stem, eight BasicBlocks (a 1x1 shortcut where the
/// channels change), the linear map of the 4 x 6 pooled cells.
fn encoder_params(mics: usize, widths: [usize; 4]) -> usize {
    let mut n = conv(mics, widths[0], 7) + bn(widths[0]);
    let mut c = widths[0];
    for (stage, &w) in widths.iter().enumerate() {
        for block in 0..2 {
            let shortcut = block == 0 && (stage > 0 || c != w);
            n += conv(c, w, 3) + bn(w) + conv(w, w, 3) + bn(w);
            if shortcut {
                n += conv(c, w, 1) + bn(w);
            }
            c = w;
        }
    }
    n + linear(widths[3] * 24, LATENT)
}

#[test]
fn parameter_counts_equal_the_arithmetic_of_the_layers() {
    let device = Device::flex();
    for (mics, width, widths) in [
        (2, 1.0, [64, 128, 256, 512]),
        (1, 1.0, [64, 128, 256, 512]),
        (2, 0.25, [16, 32, 64, 128]),
    ] {
        let config = EncoderConfig {
            in_channels: mics,
            width,
        };
        assert_eq!(config.stage_channels(), widths);
        let model = config.init(&device);
        assert_eq!(
            trainable_params(&model),
            encoder_params(mics, widths),
            "{mics} mics, width {width}"
        );
    }
    // The paper's two-microphone encoder, against torchvision's published ResNet-18 count
    // (11 689 512, of which 513 000 in its fc): its convolutions and BatchNorms less the stem's
    // third input channel (64 x 7 x 7), and the linear map of the 12 288 pooled values.
    let paper = EncoderConfig::new(2).init(&device);
    assert_eq!(
        trainable_params(&paper),
        11_689_512 - 513_000 - 64 * 7 * 7 + 12_288 * 512 + 512
    );

    let projector = MlpConfig {
        input: 12_288,
        hidden: HIDDEN,
        output: PROJECTION,
    }
    .init(&device);
    assert_eq!(
        trainable_params(&projector),
        linear(12_288, HIDDEN) + bn(HIDDEN) + linear(HIDDEN, PROJECTION)
    );
    let predictor = MlpConfig {
        input: PROJECTION,
        hidden: HIDDEN,
        output: PROJECTION,
    }
    .init(&device);
    assert_eq!(
        trainable_params(&predictor),
        linear(PROJECTION, HIDDEN) + bn(HIDDEN) + linear(HIDDEN, PROJECTION)
    );
}

/// The paper's input (2 microphones, 16 mel bands, 113 frames) and the reference code's crop
/// of it (4 x 14) both pool to 4 x 6 cells: 12 288 features, and a 512-d latent.
#[test]
fn the_paper_s_inputs_and_crops_give_12288_features_and_a_512_d_latent() {
    let device = Device::flex();
    let model = EncoderConfig {
        in_channels: 2,
        width: 0.25,
    }
    .init(&device);
    for (h, w) in [(16, 113), (4, 14)] {
        let out = model.forward(Tensor::<4>::ones([3, 2, h, w], &device));
        assert_eq!(out.pooled.dims(), [3, 128 * 24]);
        assert_eq!(out.latent.dims(), [3, LATENT]);
    }
    let full = EncoderConfig::new(2);
    assert_eq!(full.pooled_features(), 12_288);
}

/// The summary names the layers as the reference model does, and its shapes follow the input:
/// the stride-1 stem keeps 16 x 113, the max-pool halves it, each later stage halves again.
#[test]
fn the_summary_traces_shapes_and_counts_every_parameter() {
    let device = Device::flex();
    let model = EncoderConfig {
        in_channels: 2,
        width: 0.25,
    }
    .init(&device);
    let rows = summary::encoder(&model, [1, 2, 16, 113], &device);
    let find = |name: &str| rows.iter().find(|r| r.name == name).unwrap().output.clone();
    assert_eq!(find("conv1"), [1, 16, 16, 113]);
    assert_eq!(find("maxpool"), [1, 16, 8, 57]);
    assert_eq!(find("layer1.1"), [1, 16, 8, 57]);
    assert_eq!(find("layer2.0"), [1, 32, 4, 29]);
    assert_eq!(find("layer4.1"), [1, 128, 1, 8]);
    assert_eq!(find("fc"), [1, LATENT]);
    assert_eq!(
        rows.iter().map(|r| r.params).sum::<usize>(),
        trainable_params(&model)
    );
}
