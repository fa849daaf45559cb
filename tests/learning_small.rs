//! The learning pipeline end to end on a small simulated dataset, as the README's tour runs
//! it: 200 actions of shaking, 2 repeats each, collected in the simulator; BYOL pretraining of a
//! width-0.125 encoder on the reference code's crops (60 epochs); the linear probe on its
//! frozen latent, a probe on a randomly initialised frozen encoder, Random and Oracle, all on
//! the 40 held-out actions. What must hold: the BYOL loss falls; the probe on BYOL features
//! beats Random by a wide margin and the random encoder's probe; Oracle beats Random; the
//! trained model's `aurl predict` of a test recording is the probe's prediction for it. One
//! thread throughout, so that every figure is the same on every run. The scores are printed;
//! BENCHMARKS.md gives them and the wall time.

mod cli;

use cli::{scratch, succeed as run};
use std::path::Path;
use std::time::Instant;

fn mse(dir: &Path) -> f64 {
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("result.json")).unwrap()).unwrap();
    result["mse"].as_f64().unwrap()
}

#[test]
fn byol_features_let_a_linear_probe_recover_the_action() {
    let start = Instant::now();
    let root = scratch("learning-small", "pipeline");
    std::fs::create_dir_all(&root).unwrap();
    let p = |name: &str| root.join(name).display().to_string();
    let data = p("shaking");
    run(&[
        "collect",
        "--task",
        "shaking",
        "--actions",
        "200",
        "--repeats",
        "2",
        "--seed",
        "1",
        "--jobs",
        "2",
        "--out",
        &data,
    ]);
    run(&["dataset", "split", &data, "--test-actions", "40"]);
    let collected = start.elapsed().as_secs_f64();
    let pre = p("pretrain");
    run(&[
        "pretrain",
        "--run",
        &pre,
        "--dataset",
        &data,
        "--preset",
        "reference-code",
        "--width",
        "0.125",
        "--epochs",
        "60",
        "--batch",
        "64",
        "--checkpoint-every",
        "120",
        "--threads",
        "1",
        "--jobs",
        "2",
    ]);
    let pretrained = start.elapsed().as_secs_f64();
    // The loss falls: the last epoch's mean against the first's.
    let losses = cli::losses(Path::new(&pre));
    let per_epoch = losses.len() / 60;
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    let (first, last) = (
        mean(&losses[..per_epoch]),
        mean(&losses[losses.len() - per_epoch..]),
    );
    assert!(last < 0.5 * first, "BYOL loss {first} -> {last}");

    let probe_args = [
        "--epochs",
        "300",
        "--batch",
        "64",
        "--lr",
        "1e-3",
        "--threads",
        "1",
    ];
    let (probe, random_encoder, random, oracle) =
        (p("probe"), p("random-encoder"), p("random"), p("oracle"));
    let mut args = vec!["probe", "--run", &pre, "--dataset", &data, "--out", &probe];
    args.extend(probe_args);
    run(&args);
    let mut args = vec![
        "probe",
        "--random-encoder",
        "--width",
        "0.125",
        "--preset",
        "reference-code",
        "--dataset",
        &data,
        "--out",
        &random_encoder,
    ];
    args.extend(probe_args);
    run(&args);
    for (method, out) in [("random", &random), ("oracle", &oracle)] {
        run(&[
            "baseline",
            method,
            "--dataset",
            &data,
            "--out",
            out,
            "--preset",
            "reference-code",
        ]);
    }
    let scores = [
        ("probe", mse(Path::new(&probe))),
        ("random encoder", mse(Path::new(&random_encoder))),
        ("random", mse(Path::new(&random))),
        ("oracle", mse(Path::new(&oracle))),
    ];
    println!(
        "BYOL loss {first:.4} -> {last:.4}; test MSE {scores:?}; collected in {collected:.1} s, pretrained by {pretrained:.1} s, all done in {:.1} s",
        start.elapsed().as_secs_f64()
    );
    let [probe_mse, random_encoder_mse, random_mse, oracle_mse] = scores.map(|s| s.1);
    assert!(probe_mse < 0.5 * random_mse, "{scores:?}");
    assert!(probe_mse < random_encoder_mse, "{scores:?}");
    assert!(oracle_mse < random_mse, "{scores:?}");

    // `aurl predict` on a test recording hears what the probe predicted for it.
    let csv = std::fs::read_to_string(Path::new(&probe).join("predictions.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    let episode: usize = row[0].parse().unwrap();
    let wav = Path::new(&data)
        .join("episodes")
        .join(format!("{episode:06}.wav"));
    let out = run(&["predict", &probe, &wav.display().to_string()]);
    let heard: serde_json::Value = serde_json::from_str(&out).unwrap();
    for (name, value) in header.iter().zip(&row) {
        if let Some(action) = name.strip_prefix("predicted_normalised_") {
            let k = ["elbow_vel", "acc", "n"]
                .iter()
                .position(|a| *a == action)
                .unwrap();
            let v: f64 = value.parse().unwrap();
            let raw = heard["normalised"][k].as_f64().unwrap();
            // The CSV's values are made executable (clamped, rounded); the raw output is
            // not: they are compared where neither applies.
            if action != "n" && (0.0..=1.0).contains(&raw) {
                assert!(
                    (raw - v).abs() < 1e-4,
                    "{action}: {raw} heard, {v} predicted"
                );
            }
        }
        if let Some(action) = name.strip_prefix("predicted_")
            && !action.starts_with("normalised_")
        {
            let v: f64 = value.parse().unwrap();
            let heard = heard["action"][action].as_f64().unwrap();
            assert!(
                (heard - v).abs() < 1e-4,
                "{action}: {heard} heard, {v} predicted"
            );
        }
    }
}
