//! The audio baseline's network against transformers: a small `Data2VecAudioModel` (seeded
//! weights, LayerNorms off their defaults, convolution biases and an even position kernel,
//! the paths data2vec-audio-base does not take), loaded by aurl from its Hugging Face snapshot
//! (its `config.json` with `model.safetensors`, or with `pytorch_model.bin` alone), computes
//! transformers' last hidden state and its mean for two clips, in eval mode. Its input
//! normalisation is transformers' feature extractor's, and the full-size model has exactly
//! data2vec-audio-base's tensors by name and shape. The references come from
//! `fixtures/make_data2vec_reference.py` (committed, so no Python is needed here).

use aurl_learn::train::checkpoint::CheckpointError;
use aurl_learn::train::data2vec::{load_data2vec, transformers_name};
use aurl_models::Data2VecAudioConfig;
use aurl_models::data2vec::normalise_waveform;
use aurl_models::params::named_tensors;
use burn::tensor::{Device, Tensor, TensorData};
use safetensors::SafeTensors;
use std::path::{Path, PathBuf};

mod reference;
use reference::{flat, floats, relative_error};

const FIXTURES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures");

fn fixture(name: &str) -> PathBuf {
    Path::new(FIXTURES).join(name)
}

fn reference() -> Vec<u8> {
    std::fs::read(fixture("data2vec_reference.safetensors")).unwrap()
}

#[test]
fn the_snapshot_computes_what_transformers_computed() {
    let bytes = reference();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let (shape, raw) = floats(&st, "input.raw");
    let (_, normalised) = floats(&st, "input.normalised");
    // transformers' feature extractor's normalisation, clip by clip.
    let ours: Vec<f32> = raw.chunks(shape[1]).flat_map(normalise_waveform).collect();
    let e = relative_error(&ours, &normalised);
    assert!(e < 1e-6, "normalisation: {e}");
    let device = Device::flex();
    let x = Tensor::<2>::from_data(TensorData::new(normalised, [shape[0], shape[1]]), &device);
    let (_, want_hidden) = floats(&st, "output.last_hidden_state");
    let (_, want_pooled) = floats(&st, "output.pooled");
    // The snapshot as it is, and with its PyTorch weights alone.
    let snapshot = fixture("data2vec_tiny");
    let bin_only = std::env::temp_dir().join(format!("aurl-d2v-{}", std::process::id()));
    std::fs::create_dir_all(&bin_only).unwrap();
    for name in ["config.json", "pytorch_model.bin"] {
        std::fs::copy(snapshot.join(name), bin_only.join(name)).unwrap();
    }
    for dir in [&snapshot, &bin_only] {
        let (model, config) = load_data2vec(dir, &device).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((config.hidden_size, config.num_hidden_layers), (32, 2));
        let hidden = flat(model.forward(x.clone()));
        let pooled = flat(model.pooled(x.clone()));
        let (eh, ep) = (
            relative_error(&hidden, &want_hidden),
            relative_error(&pooled, &want_pooled),
        );
        println!(
            "{}: last hidden state {eh:.2e}, pooled {ep:.2e} relative to transformers'",
            dir.display()
        );
        assert!(eh < 1e-5 && ep < 1e-5, "{}: {eh} {ep}", dir.display());
    }
    let _ = std::fs::remove_dir_all(&bin_only);
}

#[test]
fn at_full_size_the_tensors_are_data2vec_audio_base_s_by_name_and_shape() {
    let bytes = reference();
    let (_, header) = SafeTensors::read_metadata(&bytes).unwrap();
    let listed = &header.metadata().as_ref().unwrap()["data2vec-audio-base"];
    let mut want: Vec<(String, Vec<usize>)> = serde_json::from_str(listed).unwrap();
    // The masking vector is pretraining's, unused by a feature extractor.
    want.retain(|(name, _)| name != "masked_spec_embed");
    let model = Data2VecAudioConfig::default().init(&Device::flex());
    let mut got: Vec<(String, Vec<usize>)> = named_tensors(&model)
        .into_iter()
        .map(|t| {
            let mut shape = t.shape;
            // burn holds a linear weight (in, out); transformers (out, in).
            if shape.len() == 2 {
                shape.reverse();
            }
            (transformers_name(&t.path), shape)
        })
        .collect();
    got.sort();
    want.sort();
    assert_eq!(got, want);
    let parameters: usize = got.iter().map(|(_, s)| s.iter().product::<usize>()).sum();
    println!("data2vec-audio-base without its masking vector: {parameters} parameters");
}

#[test]
fn a_snapshot_without_weights_or_with_another_network_is_refused_by_name() {
    let device = Device::flex();
    let dir = std::env::temp_dir().join(format!("aurl-d2v-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(
        fixture("data2vec_tiny/config.json"),
        dir.join("config.json"),
    )
    .unwrap();
    let err = load_data2vec(&dir, &device).unwrap_err();
    assert!(
        matches!(&err, CheckpointError::Missing { name, .. } if name.contains("model.safetensors")),
        "{err}"
    );
    // The tiny model's weights under the base configuration: the first convolution differs.
    let err = load_data2vec(&fixture("data2vec_tiny/model.safetensors"), &device).unwrap_err();
    assert!(
        matches!(&err, CheckpointError::Shape { name, .. } if name == "feature_extractor.conv_layers.0.conv.weight"),
        "{err}"
    );
    // A configuration this implementation does not build, named by its field.
    std::fs::write(
        dir.join("config.json"),
        r#"{"hidden_size": 32, "num_attention_heads": 5}"#,
    )
    .unwrap();
    let err = load_data2vec(&dir, &device).unwrap_err();
    assert!(err.to_string().contains("num_attention_heads 5"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
