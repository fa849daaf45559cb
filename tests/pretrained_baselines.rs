//! The paper's pretrained baselines. `aurl baseline pre-video`: a linear probe on a frozen
//! ImageNet ResNet-18's features of each episode's stored frames; `aurl baseline pre-audio`:
//! one on data2vec's mean-pooled representation of each clip. Each scores a dataset the same
//! way every time and from either kind of weights file; a dataset without frames, a damaged
//! frame or clip and missing weights are refused by name.

mod cli;

use cli::{arg, aurl, renders_here, scratch, succeed, text};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("learn/tests/fixtures")
        .join(name)
}

/// A split swatting dataset of 12 actions x 2, filmed with five 64x48 frames where `frames`.
fn dataset(dir: &Path, frames: bool) {
    let mut words = vec![
        "collect",
        "--task",
        "swatting",
        "--actions",
        "12",
        "--repeats",
        "2",
        "--out",
        arg(dir),
    ];
    if frames {
        words.extend(["--frames", "5", "--frame-size", "64x48"]);
    }
    succeed(&words);
    succeed(&["dataset", "split", arg(dir), "--test-actions", "4"]);
}

fn pre_video(data: &Path, weights: &Path, out: &Path) -> std::process::Output {
    baseline("pre-video", data, weights, out)
}

/// `aurl baseline METHOD` with the weights `weights`, 30 epochs of batches of 8.
fn baseline(method: &str, data: &Path, weights: &Path, out: &Path) -> std::process::Output {
    aurl([
        "baseline",
        method,
        "--weights",
        arg(weights),
        "--dataset",
        arg(data),
        "--out",
        arg(out),
        "--epochs",
        "30",
        "--batch",
        "8",
        "--lr",
        "0.001",
    ])
}

#[test]
fn pre_video_probes_the_stored_frames_alike_from_either_weights_file() {
    if !renders_here() {
        return;
    }
    let root = scratch("video-baseline", "scores");
    let data = root.join("data");
    dataset(&data, true);
    let pth = fixture("resnet18_reference.pth");
    let o = pre_video(&data, &pth, &root.join("a"));
    assert!(o.status.success(), "{}", text(&o));
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("a/result.json")).unwrap())
            .unwrap();
    assert_eq!(result["method"], "pre-video");
    assert_eq!(result["test_episodes"], 8);
    assert!(result["mse"].as_f64().unwrap().is_finite());
    let predictions = std::fs::read(root.join("a/predictions.csv")).unwrap();
    assert_eq!(predictions.iter().filter(|&&b| b == b'\n').count(), 1 + 8);
    // No model on the sound: nothing for `aurl predict`.
    assert!(!root.join("a/model.safetensors").exists());
    // The same again, and from the same weights as safetensors.
    for (out, weights) in [
        ("b", pth.clone()),
        ("c", fixture("resnet18_reference.safetensors")),
    ] {
        let o = pre_video(&data, &weights, &root.join(out));
        assert!(o.status.success(), "{}", text(&o));
        assert_eq!(
            std::fs::read(root.join(out).join("predictions.csv")).unwrap(),
            predictions,
            "{out}"
        );
    }
    // A damaged frame is named, not read.
    let frame = data.join("episodes/000003.frame-2.png");
    std::fs::write(&frame, b"not a picture").unwrap();
    let o = pre_video(&data, &pth, &root.join("d"));
    assert!(!o.status.success());
    assert!(
        text(&o).contains(&format!("{}: checksum", frame.display())),
        "{}",
        text(&o)
    );
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn pre_video_refuses_a_dataset_without_frames_and_a_missing_weights_file() {
    let root = scratch("video-baseline", "refusals");
    let data = root.join("data");
    dataset(&data, false);
    let o = pre_video(&data, &fixture("resnet18_reference.pth"), &root.join("a"));
    assert!(!o.status.success());
    assert!(
        text(&o).contains(
            "stores no frames, which Pre. video reads: collect the dataset with --frames 5"
        ),
        "{}",
        text(&o)
    );
    let o = pre_video(&data, Path::new("/nonexistent/r18.pth"), &root.join("b"));
    assert!(!o.status.success());
    assert!(
        text(&o).contains("--weights /nonexistent/r18.pth: no such file"),
        "{}",
        text(&o)
    );
    let o = aurl([
        "baseline",
        "pre-video",
        "--dataset",
        arg(&data),
        "--out",
        arg(&root.join("c")),
    ]);
    assert!(!o.status.success());
    assert!(text(&o).contains("--weights"), "{}", text(&o));
    // Nothing was claimed for a refused evaluation.
    assert!(!root.join("a/config.toml").exists());
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn pre_audio_probes_data2vec_s_representation_alike_from_either_weights_file() {
    let root = scratch("audio-baseline", "scores");
    let data = root.join("data");
    dataset(&data, false);
    let snapshot = fixture("data2vec_tiny");
    let o = baseline("pre-audio", &data, &snapshot, &root.join("a"));
    assert!(o.status.success(), "{}", text(&o));
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("a/result.json")).unwrap())
            .unwrap();
    assert_eq!(result["method"], "pre-audio");
    assert_eq!(result["test_episodes"], 8);
    assert!(result["mse"].as_f64().unwrap().is_finite());
    let config = std::fs::read_to_string(root.join("a/config.toml")).unwrap();
    assert!(config.contains("data2vec_tiny"), "{config}");
    let predictions = std::fs::read(root.join("a/predictions.csv")).unwrap();
    // The snapshot's PyTorch weights alone give the same.
    let bin = root.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    for name in ["config.json", "pytorch_model.bin"] {
        std::fs::copy(snapshot.join(name), bin.join(name)).unwrap();
    }
    let o = baseline("pre-audio", &data, &bin, &root.join("b"));
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        std::fs::read(root.join("b/predictions.csv")).unwrap(),
        predictions
    );
    // A snapshot without weights, and a changed clip, are named.
    std::fs::remove_file(bin.join("pytorch_model.bin")).unwrap();
    let o = baseline("pre-audio", &data, &bin, &root.join("c"));
    assert!(!o.status.success());
    assert!(
        text(&o).contains("model.safetensors or pytorch_model.bin"),
        "{}",
        text(&o)
    );
    let wav = data.join("episodes/000005.wav");
    let mut bytes = std::fs::read(&wav).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&wav, bytes).unwrap();
    let o = baseline("pre-audio", &data, &snapshot, &root.join("d"));
    assert!(!o.status.success());
    assert!(
        text(&o).contains(&format!("{}: checksum", wav.display())),
        "{}",
        text(&o)
    );
    let _ = std::fs::remove_dir_all(&root);
}
