//! The AuRL networks against the reference architecture in PyTorch: a checkpoint of the
//! reference model's tensors (seeded weights, BatchNorm statistics moved off their start),
//! loaded by aurl's checkpoint reader, computes what PyTorch computed for a fixed input, in
//! eval mode (running statistics) and training mode (batch statistics). This checks the
//! architecture, the tensor names, the (out, in) linear weights and BatchNorm's conventions at
//! once. The references come from `tests/fixtures/make_model_reference.py` (committed, so no
//! Python is needed here), which builds the model of `scripts/load_checkpoint.py`.

use aurl_learn::train::checkpoint;
use aurl_models::{ByolConfig, EncoderConfig, Representation};
use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use safetensors::SafeTensors;
use safetensors::tensor::TensorView;
use std::collections::HashMap;

mod reference;
use reference::{flat, floats, relative_error};

const FIXTURE: &[u8] = include_bytes!("fixtures/model_reference.safetensors");

/// The fixture as a whole checkpoint: its online tensors, and the same again as the target
/// (which the fixture leaves out: BYOL's target starts as a copy).
fn checkpoint_file(st: &SafeTensors) -> std::path::PathBuf {
    let mut tensors: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    for name in st.names() {
        let view = st.tensor(name).unwrap();
        let entry = (
            name.to_string(),
            view.shape().to_vec(),
            view.data().to_vec(),
        );
        if let Some(rest) = name.strip_prefix("online_encoder.") {
            tensors.push((
                format!("target_encoder.{rest}"),
                entry.1.clone(),
                entry.2.clone(),
            ));
        }
        tensors.push(entry);
    }
    let views: Vec<(String, TensorView)> = tensors
        .iter()
        .map(|(n, s, b)| {
            (
                n.clone(),
                TensorView::new(safetensors::Dtype::F32, s.clone(), b).unwrap(),
            )
        })
        .collect();
    let bytes = safetensors::serialize(views, None::<HashMap<String, String>>).unwrap();
    let path = std::env::temp_dir().join(format!(
        "aurl-model-reference-{}.safetensors",
        std::process::id()
    ));
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn the_networks_compute_what_the_reference_architecture_computes() {
    let st = SafeTensors::deserialize(FIXTURE).unwrap();
    let path = checkpoint_file(&st);
    let device = Device::flex().autodiff();
    let config = ByolConfig {
        encoder: EncoderConfig {
            in_channels: 2,
            width: 1.0 / 32.0,
        },
        representation: Representation::Pooled,
    };
    let (online, target, _) = checkpoint::load(
        &path,
        config.init_online(&device),
        config.init_target(&device),
    )
    .unwrap();
    let (shape, input) = floats(&st, "input");
    let x = || {
        Tensor::<4>::from_data(
            TensorData::new(input.clone(), [shape[0], shape[1], shape[2], shape[3]]),
            &device,
        )
    };
    // Eval mode: the running statistics PyTorch accumulated.
    let (eval_online, eval_target) = (online.valid(), target.valid());
    let x_eval = x().inner();
    let encoded = eval_online.encoder.forward(x_eval.clone());
    let rows = [
        ("eval.pooled", flat(encoded.pooled)),
        ("eval.latent", flat(encoded.latent)),
        ("eval.prediction", flat(eval_online.forward(x_eval.clone()))),
        ("eval.projection", flat(eval_target.forward(x_eval))),
        // Training mode, last: batch statistics.
        ("train.latent", flat(online.encoder.forward(x()).latent)),
        ("train.prediction", flat(online.forward(x()))),
    ];
    for (name, got) in rows {
        let (_, want) = floats(&st, name);
        let e = relative_error(&got, &want);
        println!("{name}: relative error {e:.2e}");
        assert!(e < 2e-5, "{name}: {e}");
    }
}
