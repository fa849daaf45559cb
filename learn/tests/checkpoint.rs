//! Checkpoints round-trip bit for bit, running statistics included, under the reference
//! model's names; one of another width, microphone count or precision, or a damaged file, is
//! refused, naming what does not fit.

use aurl_learn::train::checkpoint::{self, CheckpointError};
use aurl_learn::train::ema;
use aurl_models::{ByolConfig, EncoderConfig, Representation};
use burn::tensor::{Device, Distribution, Tensor};
use safetensors::SafeTensors;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

fn config(mics: usize, width: f64) -> ByolConfig {
    ByolConfig {
        encoder: EncoderConfig {
            in_channels: mics,
            width,
        },
        representation: Representation::Pooled,
    }
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aurl-checkpoint-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A freshly initialised checkpoint of `c`, saved as `name`.
fn saved(c: &ByolConfig, name: &str) -> PathBuf {
    let device = Device::flex().autodiff();
    let path = scratch(name);
    checkpoint::save(
        &path,
        &c.init_online(&device),
        Some(&c.init_target(&device)),
        HashMap::new(),
    )
    .unwrap();
    path
}

/// A safetensors file of `tensors` (name, shape, little-endian bytes), all of `dtype`.
fn write_tensors(
    path: &Path,
    dtype: safetensors::Dtype,
    tensors: &[(String, Vec<usize>, Vec<u8>)],
) {
    let views: Vec<(String, safetensors::tensor::TensorView)> = tensors
        .iter()
        .map(|(name, shape, data)| {
            let view = safetensors::tensor::TensorView::new(dtype, shape.clone(), data).unwrap();
            (name.clone(), view)
        })
        .collect();
    safetensors::serialize_to_file(views, None, path).unwrap();
}

#[test]
fn a_checkpoint_round_trips_bit_for_bit() {
    let device = Device::flex().autodiff();
    let c = config(2, 0.0625);
    let online = c.init_online(&device);
    let target = ema::update(c.init_target(&device), &online, 0.0).unwrap();
    // Forward passes in training mode move the running statistics off their start.
    let x = Tensor::<4>::random([4, 2, 4, 14], Distribution::Normal(1.0, 2.0), &device);
    let _ = online.forward(x.clone());
    let _ = target.forward(x);
    let first = scratch("first.safetensors");
    let meta = HashMap::from([("run".to_string(), "test".to_string())]);
    checkpoint::save(&first, &online, Some(&target), meta.clone()).unwrap();

    let (online2, target2, read_meta) =
        checkpoint::load(&first, c.init_online(&device), c.init_target(&device)).unwrap();
    assert_eq!(read_meta.get("run").map(String::as_str), Some("test"));
    let second = scratch("second.safetensors");
    checkpoint::save(&second, &online2, Some(&target2), meta).unwrap();

    let (a, b) = (
        std::fs::read(&first).unwrap(),
        std::fs::read(&second).unwrap(),
    );
    let (a, b) = (
        SafeTensors::deserialize(&a).unwrap(),
        SafeTensors::deserialize(&b).unwrap(),
    );
    let mut names = a.names();
    names.sort();
    let mut names_b = b.names();
    names_b.sort();
    assert_eq!(names, names_b);
    for name in &names {
        let (x, y) = (a.tensor(name).unwrap(), b.tensor(name).unwrap());
        assert_eq!(x.shape(), y.shape(), "{name}");
        assert_eq!(x.data(), y.data(), "{name}");
    }
    // The reference's names, its (out, in) linear weights, and the moved running means.
    assert!(names.contains(&"online_encoder.net.layer4.1.bn2.running_mean"));
    assert!(names.contains(&"target_encoder.projector.3.weight"));
    assert!(names.contains(&"online_predictor.0.weight"));
    assert_eq!(
        a.tensor("online_predictor.0.weight").unwrap().shape(),
        [256, 256]
    );
    assert_eq!(
        a.tensor("online_encoder.projector.0.weight")
            .unwrap()
            .shape(),
        [256, 32 * 24]
    );
    let mean = a.tensor("online_encoder.net.bn1.running_mean").unwrap();
    assert!(mean.data().iter().any(|&b| b != 0));
}

#[test]
fn another_width_microphone_count_or_a_damaged_file_is_refused_by_name() {
    let device = Device::flex().autodiff();
    let c = config(2, 0.0625);
    let path = saved(&c, "narrow.safetensors");
    let wide = config(2, 0.125);
    match checkpoint::load(&path, wide.init_online(&device), wide.init_target(&device)) {
        Err(CheckpointError::Shape { name, .. }) => {
            assert_eq!(name, "online_encoder.net.conv1.weight")
        }
        other => panic!("{:?}", other.err()),
    }
    let one_mic = config(1, 0.0625);
    let err = checkpoint::load(
        &path,
        one_mic.init_online(&device),
        one_mic.init_target(&device),
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("microphone count"), "{err}");
    let latent = ByolConfig {
        representation: Representation::Latent,
        ..c.clone()
    };
    let err = checkpoint::load(
        &path,
        latent.init_online(&device),
        latent.init_target(&device),
    )
    .err()
    .unwrap();
    assert!(
        err.to_string()
            .contains("online_encoder.projector.0.weight"),
        "{err}"
    );

    // The same tensors at double precision: the file is whole, its dtype is not the model's.
    let bytes = std::fs::read(&path).unwrap();
    let file = SafeTensors::deserialize(&bytes).unwrap();
    let widened: Vec<(String, Vec<usize>, Vec<u8>)> = file
        .tensors()
        .into_iter()
        .map(|(name, view)| {
            let data = view
                .data()
                .chunks_exact(4)
                .flat_map(|b| (f32::from_le_bytes(b.try_into().unwrap()) as f64).to_le_bytes())
                .collect();
            (name, view.shape().to_vec(), data)
        })
        .collect();
    let double = scratch("double.safetensors");
    write_tensors(&double, safetensors::Dtype::F64, &widened);
    match checkpoint::load(&double, c.init_online(&device), c.init_target(&device)) {
        Err(e @ CheckpointError::Dtype { .. }) => {
            assert!(e.to_string().contains("F64"), "{e}")
        }
        other => panic!("{:?}", other.err()),
    }

    let damaged = scratch("damaged.safetensors");
    let mut bytes = std::fs::read(&path).unwrap();
    bytes.truncate(bytes.len() / 2);
    std::fs::write(&damaged, &bytes).unwrap();
    assert!(matches!(
        checkpoint::load(&damaged, c.init_online(&device), c.init_target(&device)),
        Err(CheckpointError::Format { .. })
    ));
}

/// A linear weight stored as burn holds it, (in, out), instead of PyTorch's (out, in): the
/// error names the tensor and both shapes the right way round, the file's first.
#[test]
fn a_transposed_linear_weight_is_named_with_both_shapes_the_right_way_round() {
    let device = Device::flex().autodiff();
    let c = config(2, 0.0625);
    let path = saved(&c, "transposed-source.safetensors");
    let bytes = std::fs::read(&path).unwrap();
    let file = SafeTensors::deserialize(&bytes).unwrap();
    let mut tensors: Vec<(String, Vec<usize>, Vec<u8>)> = file
        .tensors()
        .into_iter()
        .map(|(name, view)| (name, view.shape().to_vec(), view.data().to_vec()))
        .collect();
    tensors.sort_by(|a, b| a.0.cmp(&b.0));
    let name = "online_encoder.projector.0.weight";
    let entry = tensors.iter_mut().find(|t| t.0 == name).unwrap();
    let (out_dim, in_dim) = (entry.1[0], entry.1[1]);
    assert_ne!(out_dim, in_dim, "a square weight would not show it");
    entry.1 = vec![in_dim, out_dim];
    let transposed = scratch("transposed.safetensors");
    write_tensors(&transposed, safetensors::Dtype::F32, &tensors);
    let err = checkpoint::load(&transposed, c.init_online(&device), c.init_target(&device))
        .err()
        .unwrap();
    assert!(matches!(err, CheckpointError::Shape { .. }), "{err}");
    let text = err.to_string();
    let want = format!(
        "tensor {name} has shape [{in_dim}, {out_dim}] in the file, the model's is [{out_dim}, {in_dim}]: transposed"
    );
    assert!(text.contains(&want), "{text}\nwant {want}");
}
