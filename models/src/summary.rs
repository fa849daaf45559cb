//! What a model is made of, layer by layer, as `aurl model summary` prints it: each layer by
//! the name PyTorch gives it in the reference model (`conv1`, `layer2.0.downsample.0`, ...),
//! the shape of its output for a given input, and its parameters, so that a user can hold it
//! against the reference's `torchinfo` or `state_dict`.

use crate::encoder::ResNetish18;
use crate::heads::Mlp;
use crate::params::trainable_params;
use burn::tensor::{Device, Tensor};

#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub name: String,
    /// The output's shape, batch first.
    pub output: Vec<usize>,
    pub params: usize,
}

/// The encoder's layers for an input of shape (batch, microphones, mel bands, frames).
pub fn encoder(model: &ResNetish18, input: [usize; 4], device: &Device) -> Vec<Row> {
    let mut rows = Vec::new();
    let mut row = |name: &str, y: &Tensor<4>, params: usize| {
        rows.push(Row {
            name: name.into(),
            output: y.dims().to_vec(),
            params,
        })
    };
    let x = Tensor::<4>::zeros(input, device);
    let y = model.conv1.forward(x);
    row("conv1", &y, trainable_params(&model.conv1));
    let y = model.bn1.forward(y);
    row("bn1", &y, trainable_params(&model.bn1));
    let y = model.maxpool.forward(model.relu.forward(y));
    row("maxpool", &y, 0);
    let mut y = y;
    let mut index = 0;
    for (stage, blocks) in crate::encoder::STAGE_BLOCKS.iter().enumerate() {
        for b in 0..*blocks {
            let block = &model.blocks[index];
            y = block.forward(y);
            row(
                &format!("layer{}.{b}", stage + 1),
                &y,
                trainable_params(block),
            );
            index += 1;
        }
    }
    let pooled = model.avgpool.forward(y).flatten::<2>(1, 3);
    rows.push(Row {
        name: "avgpool (flattened)".into(),
        output: pooled.dims().to_vec(),
        params: 0,
    });
    let latent = model.fc.forward(pooled);
    rows.push(Row {
        name: "fc".into(),
        output: latent.dims().to_vec(),
        params: trainable_params(&model.fc),
    });
    rows
}

/// An MLP head's layers, named under `prefix` as the reference's `Sequential` indexes them
/// (`0`, `1`, `3`: linear, BatchNorm, ReLU, linear).
pub fn mlp(prefix: &str, model: &Mlp, batch: usize, input: usize, device: &Device) -> Vec<Row> {
    let x = Tensor::<2>::zeros([batch, input], device);
    let h = model.fc1.forward(x);
    let hidden = h.dims().to_vec();
    let h = model.bn.forward(h);
    let y = model.fc2.forward(burn::tensor::activation::relu(h));
    vec![
        Row {
            name: format!("{prefix}.0"),
            output: hidden.clone(),
            params: trainable_params(&model.fc1),
        },
        Row {
            name: format!("{prefix}.1"),
            output: hidden,
            params: trainable_params(&model.bn),
        },
        Row {
            name: format!("{prefix}.3"),
            output: y.dims().to_vec(),
            params: trainable_params(&model.fc2),
        },
    ]
}
