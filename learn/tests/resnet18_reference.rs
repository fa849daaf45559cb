//! The video baseline's network against torchvision: a narrow ResNet-18 built in PyTorch from
//! torchvision's own `ResNet` and `BasicBlock` (seeded weights, BatchNorm statistics off their
//! defaults), loaded by aurl from each kind of file a user may bring (safetensors, `torch.save`
//! and its pre-1.6 stream), computes what torchvision computed for two RGB frames, through
//! ImageNet's normalisation, in eval mode; and the full-width network has exactly the tensors,
//! by name and shape, of `torchvision.models.resnet18()`. The references come from
//! `fixtures/make_resnet18_reference.py` (committed, so no Python is needed here).

use aurl_learn::train::checkpoint::CheckpointError;
use aurl_learn::train::imagenet::{load_resnet18, torchvision_name};
use aurl_models::params::named_tensors;
use aurl_models::resnet18::normalised_images;
use aurl_models::{ResNet18, ResNet18Config};
use burn::tensor::Device;
use safetensors::SafeTensors;
use std::path::{Path, PathBuf};

mod reference;
use reference::{flat, floats, relative_error};

const FIXTURES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures");

fn fixture(name: &str) -> PathBuf {
    Path::new(FIXTURES).join(name)
}

fn narrow() -> ResNet18Config {
    ResNet18Config {
        width: 1.0 / 16.0,
        classes: 10,
    }
}

fn loaded(file: &str, device: &Device) -> ResNet18 {
    load_resnet18(&fixture(file), narrow().init(device)).unwrap_or_else(|e| panic!("{file}: {e}"))
}

#[test]
fn every_kind_of_weights_file_computes_what_torchvision_computed() {
    let device = Device::flex();
    let bytes = std::fs::read(fixture("resnet18_reference.safetensors")).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let frames = st.tensor("input.frames").unwrap();
    assert_eq!(frames.shape(), [2, 48, 64, 3]);
    let frame_bytes = 48 * 64 * 3;
    let pictures: Vec<&[u8]> = frames.data().chunks(frame_bytes).collect();
    let x = normalised_images(&pictures, 64, 48, &device).unwrap();
    let (want_features, want_logits) = (
        floats(&st, "output.features").1,
        floats(&st, "output.logits").1,
    );
    for file in [
        "resnet18_reference.safetensors",
        "resnet18_reference.pth",
        "resnet18_reference_legacy.pth",
    ] {
        let net = loaded(file, &device);
        let features = flat(net.features(x.clone()));
        let logits = flat(net.forward(x.clone()));
        let (ef, el) = (
            relative_error(&features, &want_features),
            relative_error(&logits, &want_logits),
        );
        println!("{file}: features {ef:.2e}, logits {el:.2e} relative to torchvision's");
        assert!(ef < 1e-5 && el < 1e-5, "{file}: {ef} {el}");
    }
}

#[test]
fn at_full_width_the_tensors_are_torchvision_s_by_name_and_shape() {
    let bytes = std::fs::read(fixture("resnet18_reference.safetensors")).unwrap();
    let (_, header) = SafeTensors::read_metadata(&bytes).unwrap();
    let listed = &header.metadata().as_ref().unwrap()["torchvision.resnet18"];
    let listed: Vec<(String, Vec<usize>)> = serde_json::from_str(listed).unwrap();
    let want: Vec<(String, Vec<usize>)> = listed
        .into_iter()
        .filter(|(name, _)| !name.ends_with("num_batches_tracked"))
        .collect();
    let net = ResNet18Config::default().init(&Device::flex());
    let mut got: Vec<(String, Vec<usize>)> = named_tensors(&net)
        .into_iter()
        .map(|t| {
            let mut shape = t.shape;
            // burn holds a linear weight (in, out); torchvision (out, in).
            if shape.len() == 2 {
                shape.reverse();
            }
            (torchvision_name(&t.path), shape)
        })
        .collect();
    let mut want = want;
    got.sort();
    want.sort();
    assert_eq!(got.len(), 102);
    assert_eq!(got, want);
}

#[test]
fn a_file_of_another_network_is_refused_by_the_tensor_that_differs() {
    let device = Device::flex();
    // The narrow weights into the full-width network: the stem's shape differs.
    let err = load_resnet18(
        &fixture("resnet18_reference.pth"),
        ResNet18Config::default().init(&device),
    )
    .unwrap_err();
    assert!(
        matches!(&err, CheckpointError::Shape { name, .. } if name == "conv1.weight"),
        "{err}"
    );
    // A file that holds no ResNet at all: the first tensor it lacks is named.
    let other = std::env::temp_dir().join(format!("aurl-r18-{}.safetensors", std::process::id()));
    let crop = std::fs::read(fixture("crop_reference.safetensors")).unwrap();
    std::fs::write(&other, crop).unwrap();
    let err = load_resnet18(&other, narrow().init(&device)).unwrap_err();
    assert!(matches!(err, CheckpointError::Missing { .. }), "{err}");
    // Bytes that are neither kind of file.
    std::fs::write(&other, b"\x80\x02not really a pickle").unwrap();
    let err = load_resnet18(&other, narrow().init(&device)).unwrap_err();
    assert!(
        err.to_string().contains(&other.display().to_string()),
        "{err}"
    );
    let _ = std::fs::remove_file(&other);
    let err = load_resnet18(Path::new("/nonexistent/r18.pth"), narrow().init(&device)).unwrap_err();
    assert!(matches!(err, CheckpointError::Io { .. }), "{err}");
}
