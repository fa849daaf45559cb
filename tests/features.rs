//! `aurl features`: the cache beside a dataset is computed once, reused while nothing changed,
//! recomputed when the dataset changed or the file is damaged, and holds what the extractor
//! computes; its statistics are those of the features it holds.

use aurl_learn::features::{Extractor, Preset, cache};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const AURL: &str = env!("CARGO_BIN_EXE_aurl");

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aurl-features-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A small dataset: the AuRL fixture of striking horizontally, imported.
fn dataset(name: &str, extra: &[&str]) -> PathBuf {
    let dir = scratch(name);
    let src =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("data/tests/fixtures/aurl/striking-horizontal");
    let out = Command::new(AURL)
        .args(["dataset", "import-aurl"])
        .arg(src)
        .arg(&dir)
        .args(["--task", "striking-horizontal"])
        .args(extra)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    dir
}

fn features(dir: &Path, preset: &str) -> String {
    let out = Command::new(AURL)
        .arg("features")
        .arg(dir)
        .args(["--preset", preset, "--jobs", "2"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    text(&out)
}

#[test]
fn the_cache_is_reused_recomputed_when_the_data_changes_and_never_trusted_damaged() {
    let dir = dataset("cache", &[]);
    let first = features(&dir, "reference-code");
    assert!(
        first.contains("9 episodes x 2 microphones x 16 mels x 113 frames, computed"),
        "{first}"
    );
    let path = cache::cache_path(&dir, &Preset::reference_code());
    let bytes = std::fs::read(&path).unwrap();
    assert!(features(&dir, "reference-code").contains("reused"));

    // The cache holds what the extractor computes from each episode's WAV.
    let preset = Preset::reference_code();
    let print = cache::fingerprint(&dir).unwrap();
    let cached = cache::read_cache(&path, &preset, &print).unwrap();
    let spec = aurl_gym::TaskId::StrikingHorizontal.spec();
    let extractor = Extractor::new(&preset, &spec, 44_100);
    for i in [0, 4, 8] {
        let wav = dir.join(format!("episodes/{i:06}.wav"));
        let direct = extractor
            .extract(&aurl_gym::read_wav(&wav).unwrap())
            .unwrap();
        assert_eq!(cached.clip(i), direct.as_slice(), "episode {i}");
    }
    // Its statistics are the features' own, per channel, and a subset's its own.
    let per = 16 * 113;
    for (subset, ids) in [
        (None, (0..9).collect::<Vec<_>>()),
        (Some(vec![1, 2, 7]), vec![1, 2, 7]),
    ] {
        let stats = cached.stats(subset.as_deref());
        for c in 0..2 {
            let values: Vec<f64> = ids
                .iter()
                .flat_map(|&i| {
                    cached.clip(i)[c * per..(c + 1) * per]
                        .iter()
                        .map(|&v| f64::from(v))
                })
                .collect();
            let mean = values.iter().sum::<f64>() / values.len() as f64;
            let std = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>()
                / values.len() as f64)
                .sqrt();
            assert!((stats.mean[c] - mean).abs() <= 1e-9 * mean.abs());
            assert!((stats.std[c] - std).abs() <= 1e-9 * std);
        }
    }

    // A damaged file is not trusted: recomputed, to the same features. Cut short, or one value
    // changed inside the data (which leaves a well-formed file):
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let again = features(&dir, "reference-code");
    assert!(
        again.contains("recomputed (not a safetensors file"),
        "{again}"
    );
    assert!(cache::read_cache(&path, &preset, &print).unwrap() == cached);
    let mut flipped = bytes.clone();
    let at = flipped.len() - 5000;
    flipped[at] ^= 0x01;
    std::fs::write(&path, &flipped).unwrap();
    let again = features(&dir, "reference-code");
    assert!(
        again.contains("recomputed (damaged: its data does not match its checksum)"),
        "{again}"
    );
    assert!(cache::read_cache(&path, &preset, &print).unwrap() == cached);
    std::fs::write(&path, b"not a cache").unwrap();
    assert!(features(&dir, "reference-code").contains("recomputed (not a safetensors file"));

    // Another preset has its own file; the first stays valid.
    assert!(features(&dir, "paper").contains("9 episodes x 2 microphones x 16 mels x 276 frames"));
    assert!(features(&dir, "reference-code").contains("reused"));

    // A changed dataset invalidates it.
    let manifest = dir.join("manifest.jsonl");
    let text_before = std::fs::read_to_string(&manifest).unwrap();
    std::fs::write(
        &manifest,
        text_before.replacen("\"fault\":null", "\"fault\":\"edited\"", 1),
    )
    .unwrap();
    let changed = features(&dir, "reference-code");
    assert!(
        changed.contains("recomputed (made from another version of the dataset)"),
        "{changed}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn features_of_an_incomplete_dataset_are_refused_by_name() {
    let dir = dataset("incomplete", &[]);
    std::fs::remove_file(dir.join("manifest.jsonl")).unwrap();
    let out = Command::new(AURL)
        .arg("features")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(text(&out).contains("manifest.jsonl"), "{}", text(&out));
    let out = Command::new(AURL)
        .arg("features")
        .arg(&dir)
        .args(["--preset", "mfcc"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(text(&out).contains("reference-code"), "{}", text(&out));
    std::fs::remove_dir_all(&dir).unwrap();
}
