//! Pretraining runs as a user drives them: killed with SIGKILL and resumed by the same command,
//! they continue the run (on one thread, bit for bit); the bad inputs of a run each fail with a
//! message that names what is wrong, and leave what was written.

mod cli;

use cli::{assert_fails_naming, aurl, fixture, pretrain_args, scratch, text};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The AuRL fixture of striking horizontally (9 episodes, two microphones), imported and
/// split.
fn dataset(name: &str) -> PathBuf {
    fixture("striking-horizontal", name)
}

/// Every metrics line's loss, as written.
fn losses(run: &Path) -> Vec<(u64, String)> {
    std::fs::read_to_string(run.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (v["step"].as_u64().unwrap(), v["loss"].to_string())
        })
        .collect()
}

fn checkpoint_steps(run: &Path) -> Vec<usize> {
    let Ok(entries) = std::fs::read_dir(run.join("checkpoints")) else {
        return Vec::new();
    };
    let mut steps: Vec<usize> = entries
        .filter_map(|e| {
            e.ok()?
                .file_name()
                .to_str()?
                .strip_prefix("step-")?
                .parse()
                .ok()
        })
        .collect();
    steps.sort();
    steps
}

#[test]
fn a_run_killed_with_sigkill_resumes_and_its_losses_equal_an_uninterrupted_run_s() {
    let data = dataset("resume");
    // 9 clips at batch 4: 2 steps an epoch.
    let epochs = 60;
    let whole = scratch("learning", "whole-run");
    let out = aurl(pretrain_args(&data, &whole, epochs));
    assert!(out.status.success(), "{}", text(&out));
    let reference = losses(&whole);
    assert_eq!(reference.len(), 2 * epochs);

    let killed = scratch("learning", "killed-run");
    let mut child = Command::new(cli::AURL)
        .args(pretrain_args(&data, &killed, epochs))
        .env("RUST_LOG", "error")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Killed once a few checkpoints are down, while it trains on.
    let start = Instant::now();
    while checkpoint_steps(&killed).last().is_none_or(|&s| s < 10) {
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "no checkpoint at step 10"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    let status = child.wait().unwrap();
    let at_kill = checkpoint_steps(&killed);
    assert!(
        !status.success(),
        "the run finished before it was killed: make it longer"
    );
    assert!(*at_kill.last().unwrap() < 2 * epochs, "{at_kill:?}");

    let out = aurl(pretrain_args(&data, &killed, epochs));
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("resumed at step"), "{}", text(&out));
    assert_eq!(losses(&killed), reference);
    // Only the newest checkpoints are kept.
    assert_eq!(checkpoint_steps(&killed), vec![2 * epochs - 2, 2 * epochs]);
    // And the final networks agree, bit for bit (the metadata differs: each run's parameter
    // ids are its own).
    let last = format!("checkpoints/step-{:08}/model.safetensors", 2 * epochs);
    let (a, b) = (
        std::fs::read(killed.join(&last)).unwrap(),
        std::fs::read(whole.join(&last)).unwrap(),
    );
    let (a, b) = (
        safetensors::SafeTensors::deserialize(&a).unwrap(),
        safetensors::SafeTensors::deserialize(&b).unwrap(),
    );
    let mut names = a.names();
    names.sort();
    assert!(names.len() > 100, "{}", names.len());
    for name in names {
        assert_eq!(
            a.tensor(name).unwrap().data(),
            b.tensor(name).unwrap().data(),
            "{name}"
        );
    }
    assert!(killed.join("loss.png").exists());
}

#[test]
fn bad_inputs_to_a_run_are_errors_that_name_the_problem() {
    let data = dataset("bad");
    let run = scratch("learning", "bad-run");
    // A batch larger than the data (9 clips).
    let mut args = pretrain_args(&data, &run, 1);
    let batch = args.iter().position(|a| a == "--batch").unwrap() + 1;
    args[batch] = "16".into();
    assert_fails_naming(
        &aurl(&args),
        "a batch larger than the data",
        &["batch of 16 from 9 clips"],
    );
    std::fs::remove_dir_all(&run).unwrap();

    // A finished run asked to go on with another configuration.
    let out = aurl(pretrain_args(&data, &run, 2));
    assert!(out.status.success(), "{}", text(&out));
    let before = std::fs::read(run.join("metrics.jsonl")).unwrap();
    assert_fails_naming(
        &aurl(pretrain_args(&data, &run, 3)),
        "another configuration",
        &["differs in", "optim.epochs"],
    );
    // The data changed under it: another split.
    let out = aurl([
        "dataset",
        "split",
        &data.display().to_string(),
        "--test-actions",
        "1",
        "--seed",
        "7",
    ]);
    assert!(out.status.success(), "{}", text(&out));
    assert_fails_naming(
        &aurl(pretrain_args(&data, &run, 2)),
        "a changed split",
        &["trained on other data", "split.json changed"],
    );
    assert_eq!(std::fs::read(run.join("metrics.jsonl")).unwrap(), before);

    // A probe on features of another preset than the pretraining's.
    let probe = scratch("learning", "bad-probe");
    let probe_args = |preset: &str| {
        vec![
            "probe".to_string(),
            "--run".into(),
            run.display().to_string(),
            "--dataset".into(),
            data.display().to_string(),
            "--out".into(),
            probe.display().to_string(),
            "--preset".into(),
            preset.into(),
            "--batch".into(),
            "4".into(),
            "--epochs".into(),
            "2".into(),
        ]
    };
    assert_fails_naming(
        &aurl(probe_args("paper")),
        "a probe of another preset",
        &["pretrained on features of preset reference-code"],
    );
    // A probe on a dataset without a split.
    std::fs::remove_file(data.join("split.json")).unwrap();
    assert_fails_naming(
        &aurl(probe_args("reference-code")),
        "no split",
        &["split.json", "aurl dataset split"],
    );

    // A loss that is not a number stops the run at its step and keeps the checkpoints before.
    let nan = scratch("learning", "nan-run");
    let mut args = pretrain_args(&data, &nan, 50);
    args.extend(["--base-lr".into(), "1e30".into()]);
    let out = aurl(&args);
    assert_fails_naming(&out, "a diverging run", &["the BYOL loss is", "step"]);
}

/// The `all` variant: one encoder pretrained on a one-microphone and a two-microphone task
/// together; probing it on the one-microphone task feeds its clips to both inputs, and its
/// model hears a one-microphone recording.
#[test]
fn the_all_variant_shares_one_encoder_between_one_and_two_microphone_tasks() {
    let (rattling, striking) = (
        fixture("rattling", "all-rattling"),
        fixture("striking-horizontal", "all-striking"),
    );
    let run = scratch("learning", "all-run");
    let mut args = pretrain_args(&striking, &run, 2);
    args.extend([
        "--dataset".into(),
        rattling.display().to_string(),
        "--variant".into(),
        "all".into(),
    ]);
    let out = aurl(&args);
    assert!(out.status.success(), "{}", text(&out));
    let datasets: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("datasets.json")).unwrap()).unwrap();
    assert_eq!(datasets[0]["microphones"], 2);
    assert_eq!(datasets[1]["microphones"], 1);
    // 14 clips at batch 4: 3 steps an epoch.
    assert_eq!(losses(&run).len(), 6);

    let probe = scratch("learning", "all-probe");
    let r = run.display().to_string();
    let out = small_probe(&["--run", &r], &rattling, &probe, 3);
    assert!(out.status.success(), "{}", text(&out));
    let card = model_card(&probe);
    assert_eq!(card["encoder"]["in_channels"], 2);
    assert_eq!(card["task"], "rattling");
    let wav = rattling.join("episodes").join("000000.wav");
    let out = aurl([
        "predict",
        &probe.display().to_string(),
        &wav.display().to_string(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let p: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(p["task"], "rattling");
    // A two-microphone recording is not a rattling recording.
    let other = striking.join("episodes").join("000000.wav");
    assert_fails_naming(
        &aurl([
            "predict",
            &probe.display().to_string(),
            &other.display().to_string(),
        ]),
        "a recording of another task",
        &["2 channels", "1 microphones"],
    );
}

/// Every method of Table 1 writes one row of predictions per test episode and its score;
/// the ones that learn write a model that `aurl predict` reads.
#[test]
fn every_method_writes_its_test_predictions_and_score() {
    let data = dataset("methods");
    let run = scratch("learning", "methods-run");
    let out = aurl(pretrain_args(&data, &run, 2));
    assert!(out.status.success(), "{}", text(&out));
    let d = data.display().to_string();
    let r = run.display().to_string();
    let common = ["--batch", "2", "--epochs", "2", "--threads", "1"];
    let methods: [(&str, Vec<&str>); 6] = [
        ("probe", vec!["probe", "--run", &r]),
        ("finetune", vec!["probe", "--run", &r, "--finetune"]),
        (
            "random-encoder",
            vec![
                "probe",
                "--random-encoder",
                "--width",
                "0.0625",
                "--preset",
                "reference-code",
            ],
        ),
        (
            "sup-aug",
            vec![
                "supervised",
                "--augment",
                "--width",
                "0.0625",
                "--preset",
                "reference-code",
            ],
        ),
        (
            "random",
            vec!["baseline", "random", "--preset", "reference-code"],
        ),
        (
            "oracle",
            vec!["baseline", "oracle", "--preset", "reference-code"],
        ),
    ];
    for (method, args) in methods {
        let out_dir = scratch("learning", &format!("method-{method}"));
        let o = out_dir.display().to_string();
        let mut all = args.clone();
        all.extend(["--dataset", &d, "--out", &o]);
        if method != "random" && method != "oracle" {
            all.extend(common);
        }
        let out = aurl(&all);
        assert!(out.status.success(), "{method}: {}", text(&out));
        let result: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out_dir.join("result.json")).unwrap())
                .unwrap();
        assert_eq!(result["method"], method);
        assert!(result["mse"].as_f64().unwrap().is_finite());
        let csv = std::fs::read_to_string(out_dir.join("predictions.csv")).unwrap();
        // One test action of three repeats; the header names the task's seven dimensions.
        assert_eq!(csv.lines().count(), 1 + 3, "{method}");
        assert_eq!(
            csv.lines().next().unwrap().split(',').count(),
            3 + 4 * 7 + 1
        );
        let learns = !matches!(method, "random" | "oracle");
        assert_eq!(
            out_dir.join("model.safetensors").exists(),
            learns,
            "{method}"
        );
        if learns {
            let wav = data.join("episodes").join("000000.wav");
            let out = aurl(["predict", &o, &wav.display().to_string()]);
            assert!(out.status.success(), "{method}: {}", text(&out));
        }
    }
}

#[test]
fn a_train_subset_keeps_every_repeat_of_its_actions_and_a_subset_too_large_is_refused() {
    let data = dataset("subset");
    let d = data.display().to_string();
    let oracle = |n: &str, seed: &str, tag: &str| {
        let out_dir = scratch("learning", &format!("subset-{n}-{seed}-{tag}"));
        let out = aurl([
            "baseline",
            "oracle",
            "--preset",
            "reference-code",
            "--dataset",
            &d,
            "--out",
            &out_dir.display().to_string(),
            "--train-actions",
            n,
            "--seed",
            seed,
        ]);
        (out, out_dir)
    };
    // The fixture's train split: two actions of three repeats. Both sizes score in the same
    // units, the whole train split's: the test actions normalise alike.
    let mut units = Vec::new();
    for (n, episodes) in [("1", 3), ("2", 6)] {
        let (out, dir) = oracle(n, "0", "size");
        assert!(out.status.success(), "{}", text(&out));
        let result: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("result.json")).unwrap())
                .unwrap();
        assert_eq!(result["train_episodes"], episodes, "{n} actions");
        let csv = std::fs::read_to_string(dir.join("predictions.csv")).unwrap();
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        let truth: Vec<Vec<String>> = csv
            .lines()
            .skip(1)
            .map(|row| {
                row.split(',')
                    .zip(&header)
                    .filter(|(_, h)| h.starts_with("true_normalised_"))
                    .map(|(v, _)| v.to_string())
                    .collect()
            })
            .collect();
        assert!(!truth.is_empty() && !truth[0].is_empty(), "{csv}");
        units.push(truth);
    }
    assert_eq!(units[0], units[1], "a subset's actions in other units");
    // One seed, one subset: the same predictions twice.
    let (a, b) = (oracle("1", "5", "a"), oracle("1", "5", "b"));
    assert!(a.0.status.success() && b.0.status.success());
    assert_eq!(
        std::fs::read(a.1.join("predictions.csv")).unwrap(),
        std::fs::read(b.1.join("predictions.csv")).unwrap()
    );
    for n in ["0", "3"] {
        let (out, _) = oracle(n, "0", "refused");
        assert_fails_naming(
            &out,
            "a subset the split cannot give",
            &[&format!("train_actions {n}"), "2 unique actions"],
        );
    }
}

/// `aurl predict` on what a user may hand it: each hostile recording refused by name, before
/// the model computes anything; another rate or length used only when allowed, and reported;
/// a model whose weights were damaged after it was written refused, naming the file.
#[test]
fn predict_refuses_hostile_recordings_and_damaged_models_and_reports_what_it_adapted() {
    use aurl_gym::{Audio, WavFormat, write_wav};
    let data = fixture("rattling", "predict-hostile");
    let model = scratch("learning", "predict-hostile-probe");
    let encoder = [
        "--random-encoder",
        "--width",
        "0.0625",
        "--preset",
        "reference-code",
    ];
    let out = small_probe(&encoder, &data, &model, 1);
    assert!(out.status.success(), "{}", text(&out));
    let card = model_card(&model);
    let (rate, frames) = (
        card["recording"]["sample_rate"].as_u64().unwrap() as u32,
        card["recording"]["frames"].as_u64().unwrap() as usize,
    );
    let dir = scratch("learning", "predict-hostile-wavs");
    std::fs::create_dir_all(&dir).unwrap();
    let clip = |name: &str, rate: u32, frames: usize, value: f32| {
        let path = dir.join(name);
        let audio = Audio {
            sample_rate: rate,
            channel_names: vec!["ch0".into()],
            channels: vec![
                (0..frames)
                    .map(|i| value * (i as f32 * 0.01).sin())
                    .collect(),
            ],
        };
        write_wav(&path, &audio, WavFormat::F32).unwrap();
        path.display().to_string()
    };
    let m = model.display().to_string();
    let predict = |wav: &str, flags: &[&str]| {
        let mut args = vec!["predict", m.as_str(), wav];
        args.extend(flags);
        aurl(&args)
    };
    // Finite but far beyond full scale: refused before the resampler or the model sees it.
    for (k, value) in [1e38f32, 1e30, 1.5].into_iter().enumerate() {
        let wav = clip(&format!("loud-{k}.wav"), rate, frames, value);
        assert_fails_naming(
            &predict(&wav, &["--resample", "--fit"]),
            "samples beyond full scale",
            &["within full scale", "loud-"],
        );
    }
    // Ten samples, and 8 kHz: refused unless allowed, then reported in the output.
    let short = clip("short.wav", rate, 10, 0.5);
    assert_fails_naming(
        &predict(&short, &[]),
        "a 10-sample clip",
        &["--fit", "short.wav"],
    );
    let out = predict(&short, &["--fit"]);
    assert!(out.status.success(), "{}", text(&out));
    let p: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(p["input"]["padded_frames"], frames - 10);
    assert!(
        p["normalised"]
            .as_array()
            .unwrap()
            .iter()
            .all(|v| v.is_f64())
    );
    let slow = clip("8k.wav", 8_000, frames * 8_000 / rate as usize, 0.5);
    assert_fails_naming(
        &predict(&slow, &[]),
        "an 8 kHz clip",
        &["--resample", "8000 Hz"],
    );
    let out = predict(&slow, &["--resample", "--fit"]);
    assert!(out.status.success(), "{}", text(&out));
    let p: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(p["input"]["resampled_from"], 8_000);
    // An hour of two channels: the header's channel count refuses it before a sample is read
    // (the file is sparse: its samples take no disk and are never read).
    let hour = dir.join("hour.wav");
    let header = aurl_gym::encode_wav(
        &Audio {
            sample_rate: rate,
            channel_names: vec![String::new(); 2],
            channels: vec![vec![0.0; 0]; 2],
        },
        WavFormat::Pcm16,
    )
    .unwrap();
    let samples = 3600 * rate as u64 * 2;
    let mut bytes = header.clone();
    bytes[4..8].copy_from_slice(&((header.len() as u64 - 8 + samples * 2) as u32).to_le_bytes());
    let data_size = header.len() - 4;
    bytes[data_size..].copy_from_slice(&((samples * 2) as u32).to_le_bytes());
    std::fs::write(&hour, &bytes).unwrap();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&hour)
        .unwrap()
        .set_len(header.len() as u64 + samples * 2)
        .unwrap();
    assert_fails_naming(
        &predict(&hour.display().to_string(), &["--fit"]),
        "an hour of the wrong microphones",
        &["2 channels", "1 microphones"],
    );

    // 200 bytes flipped in the weights: the digests recorded with the model refuse it.
    let good = clip("good.wav", rate, frames, 0.5);
    assert!(predict(&good, &[]).status.success());
    flip_200_bytes(&model.join("model.safetensors"));
    assert_fails_naming(
        &predict(&good, &[]),
        "damaged weights",
        &["model.safetensors is damaged"],
    );
}

/// A checkpoint damaged after it was written is passed over for the one before it, which the
/// run resumes from and says so; with every checkpoint damaged the run stops, naming the file.
#[test]
fn a_damaged_checkpoint_is_passed_over_for_the_one_before_it_and_said_so() {
    let data = dataset("damaged-checkpoint");
    let run = scratch("learning", "damaged-checkpoint-run");
    let out = aurl(pretrain_args(&data, &run, 2));
    assert!(out.status.success(), "{}", text(&out));
    let mut kept: Vec<PathBuf> = std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    kept.sort();
    assert_eq!(kept.len(), 2, "{kept:?}");
    flip_200_bytes(&kept[1].join("model.safetensors"));
    // An evaluation does not fall back: it would score an older encoder as the run's.
    let probe = scratch("learning", "damaged-checkpoint-probe");
    assert_fails_naming(
        &aurl([
            "probe",
            "--run",
            &run.display().to_string(),
            "--dataset",
            &data.display().to_string(),
            "--out",
            &probe.display().to_string(),
        ]),
        "a probe of a run whose newest checkpoint is damaged",
        &["newest checkpoint is damaged", "aurl pretrain --run"],
    );
    let out = aurl(["pretrain", "--run", &run.display().to_string()]);
    assert!(out.status.success(), "{}", text(&out));
    let said = text(&out);
    assert!(
        said.contains("model.safetensors is damaged")
            && said.contains("resuming from the checkpoint before it"),
        "{said}"
    );
    // Trained again from the older one: the newest is whole once more.
    let out = aurl(["pretrain", "--run", &run.display().to_string()]);
    assert!(
        out.status.success() && !text(&out).contains("is damaged"),
        "{}",
        text(&out)
    );
    for dir in &kept {
        flip_200_bytes(&dir.join("model.safetensors"));
    }
    assert_fails_naming(
        &aurl(["pretrain", "--run", &run.display().to_string()]),
        "every checkpoint damaged",
        &[
            &format!("{}", kept[1].join("model.safetensors").display()),
            "is damaged",
        ],
    );
}

/// An evaluation directory's `model.json`.
fn model_card(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("model.json")).unwrap()).unwrap()
}

/// Damage a file as a failing disk or a careless edit would: 200 bytes in its middle flipped.
fn flip_200_bytes(path: &Path) {
    let mut bytes = std::fs::read(path).unwrap();
    let start = bytes.len() / 2;
    for b in &mut bytes[start..start + 200] {
        *b ^= 0x5a;
    }
    std::fs::write(path, &bytes).unwrap();
}

/// A short run needs no warm-up flag: three epochs warm up for none (a tenth of the run), said
/// on the way, and the run's configuration records what was chosen.
#[test]
fn a_short_run_fits_its_warm_up_to_its_length_and_says_so() {
    let data = dataset("short-warmup");
    let run = scratch("learning", "short-warmup-run");
    let mut args = pretrain_args(&data, &run, 3);
    let flag = args.iter().position(|a| a == "--warmup-epochs").unwrap();
    args.drain(flag..flag + 2);
    let out = aurl(&args);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("warm-up: 0 epochs, a tenth of the 3-epoch run"),
        "{}",
        text(&out)
    );
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(config.contains("warmup_epochs = 0"), "{config}");
}

/// `aurl probe` of the encoder `encoder` names, on `data` into `out`: `epochs` epochs at batch
/// 2 on one thread.
fn small_probe(encoder: &[&str], data: &Path, out: &Path, epochs: usize) -> std::process::Output {
    let (d, o, e) = (
        data.display().to_string(),
        out.display().to_string(),
        epochs.to_string(),
    );
    let mut args = vec!["probe"];
    args.extend(encoder);
    args.extend([
        "--dataset",
        &d,
        "--out",
        &o,
        "--batch",
        "2",
        "--epochs",
        &e,
        "--threads",
        "1",
    ]);
    aurl(&args)
}

/// `--method simsiam`: the run says so in its configuration, writes no target decay and no
/// target network, goes on under its own method (another method on the same directory is
/// refused, naming the field), and its encoder is probed like BYOL's.
#[test]
fn a_simsiam_run_keeps_its_method_and_its_encoder_is_probed() {
    let data = dataset("simsiam");
    let run = scratch("learning", "simsiam-run");
    let mut args = pretrain_args(&data, &run, 2);
    args.extend(["--method".to_string(), "simsiam".to_string()]);
    let out = aurl(&args);
    assert!(out.status.success(), "{}", text(&out));
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(config.contains("method = \"simsiam\""), "{config}");
    let metrics = std::fs::read_to_string(run.join("metrics.jsonl")).unwrap();
    for line in metrics.lines() {
        let m: serde_json::Value = serde_json::from_str(line).unwrap();
        assert!(m["ema_decay"].is_null(), "{line}");
        assert!(m["loss"].as_f64().unwrap() >= -1.0, "{line}");
    }
    let last = *checkpoint_steps(&run).last().unwrap();
    let model = run
        .join("checkpoints")
        .join(format!("step-{last:08}"))
        .join("model.safetensors");
    let bytes = std::fs::read(&model).unwrap();
    let names = safetensors::SafeTensors::deserialize(&bytes)
        .unwrap()
        .names()
        .len();
    let file = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let online = file
        .names()
        .iter()
        .filter(|n| n.starts_with("online_"))
        .count();
    assert!(
        names > 0 && online == names,
        "{names} tensors, {online} online"
    );

    let r = run.display().to_string();
    let out = aurl(["pretrain", "--run", &r]);
    assert!(out.status.success(), "{}", text(&out));
    let out = aurl(["pretrain", "--run", &r, "--method", "byol"]);
    assert_fails_naming(
        &out,
        "another method",
        &["method (\"simsiam\" against \"byol\")"],
    );

    let probe = scratch("learning", "simsiam-probe");
    let out = small_probe(&["--run", &r], &data, &probe, 2);
    assert!(out.status.success(), "{}", text(&out));
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(probe.join("result.json")).unwrap()).unwrap();
    assert!(result["mse"].as_f64().unwrap().is_finite(), "{result}");
}
