//! The collector and the dataset on disk, through the `aurl` command: a collection killed
//! mid-way (SIGKILL) and resumed ends with the same bytes as an uninterrupted one, and
//! `aurl dataset verify` finds each kind of damage and names the file.

mod cli;
mod python;

use cli::tree;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const AURL: &str = env!("CARGO_BIN_EXE_aurl");

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aurl-collect-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn collect_command(out: &Path) -> Command {
    let mut c = Command::new(AURL);
    c.args([
        "collect",
        "--task",
        "swatting",
        "--actions",
        "8",
        "--repeats",
        "3",
    ])
    .args(["--seed", "5", "--jobs", "2", "--out"])
    .arg(out)
    .env("RUST_LOG", "error");
    c
}

/// Runs `aurl dataset COMMAND DIR EXTRA...`.
fn dataset(command: &str, dir: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(AURL)
        .args(["dataset", command])
        .arg(dir)
        .args(extra)
        .output()
        .unwrap()
}

/// Runs `aurl ARGS...` with only its errors logged; fails the test with its stderr if it fails.
fn aurl_ok(args: &[&str]) -> std::process::Output {
    let out = Command::new(AURL)
        .args(args)
        .env("RUST_LOG", "error")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "aurl {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn rows(dir: &Path) -> usize {
    std::fs::read_dir(dir.join("episodes")).map_or(0, |d| {
        d.flatten()
            .filter(|e| {
                let n = e.file_name().to_string_lossy().to_string();
                n.ends_with(".json") && !n.starts_with('.')
            })
            .count()
    })
}

#[test]
fn a_killed_collection_resumes_to_the_same_bytes() {
    let dir = scratch("kill");
    let reference = scratch("kill-reference");
    // The uninterrupted run, made in the same directory so that even the recorded command is
    // the same, then moved aside.
    assert!(collect_command(&dir).status().unwrap().success());
    std::fs::rename(&dir, &reference).unwrap();
    let expected = tree(&reference);
    assert_eq!(
        expected.keys().filter(|k| k.ends_with(".wav")).count(),
        24,
        "{:?}",
        expected.keys()
    );

    let mut child = collect_command(&dir).spawn().unwrap();
    let start = Instant::now();
    while rows(&dir) < 6 {
        assert!(start.elapsed() < Duration::from_secs(120), "no progress");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let partial = rows(&dir);
    assert!(
        partial < 24,
        "killed after {partial} episodes: too late to test a resume"
    );
    assert!(!dir.join("manifest.jsonl").exists());

    assert!(collect_command(&dir).status().unwrap().success());
    let resumed = tree(&dir);
    assert_eq!(
        resumed.keys().collect::<Vec<_>>(),
        expected.keys().collect::<Vec<_>>()
    );
    for (name, bytes) in &expected {
        assert!(resumed[name] == *bytes, "{name} differs after the resume");
    }
    let verify = dataset("verify", &dir, &[]);
    assert!(
        verify.status.success(),
        "{}",
        String::from_utf8_lossy(&verify.stdout)
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&reference);
}

#[test]
fn verify_names_each_kind_of_damage_and_resume_refuses_another_plan() {
    let dir = scratch("damage");
    assert!(collect_command(&dir).status().unwrap().success());
    let verify = |dir: &Path| {
        let out = dataset("verify", dir, &[]);
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).to_string(),
        )
    };
    assert!(verify(&dir).0);
    let ep = |n: usize, ext: &str| dir.join(format!("episodes/{n:06}.{ext}"));
    // A truncated WAV, a WAV with one flipped byte, a missing WAV, a missing row, a stray file.
    let bytes = std::fs::read(ep(1, "wav")).unwrap();
    std::fs::write(ep(1, "wav"), &bytes[..bytes.len() / 2]).unwrap();
    let mut flipped = std::fs::read(ep(2, "wav")).unwrap();
    let k = flipped.len() - 100;
    flipped[k] ^= 0x40;
    std::fs::write(ep(2, "wav"), flipped).unwrap();
    std::fs::remove_file(ep(3, "wav")).unwrap();
    std::fs::remove_file(ep(4, "json")).unwrap();
    std::fs::write(dir.join("episodes/notes.txt"), "stray").unwrap();
    let (ok, report) = verify(&dir);
    assert!(!ok);
    for needle in [
        "000001.wav", // truncated
        "000002.wav: checksum",
        "000003.wav: missing",
        "000004.json: missing",
        "notes.txt: belongs to no episode",
    ] {
        assert!(report.contains(needle), "{needle:?} not in:\n{report}");
    }
    // Rerunning with another plan in the same directory is refused, naming what differs.
    let out = Command::new(AURL)
        .args([
            "collect",
            "--task",
            "swatting",
            "--actions",
            "9",
            "--repeats",
            "3",
        ])
        .args(["--seed", "6", "--jobs", "1", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("actions") && err.contains("seed"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The dataset loads in Python with numpy and soundfile (`scripts/load_dataset.py`), where a
/// Python with both is found (`AURL_PYTHON`, else `python3`); skipped, saying so, otherwise.
#[test]
fn a_dataset_loads_in_python() {
    let Some(python) = python::python_with_numpy_and_soundfile() else {
        return;
    };
    let dir = scratch("python");
    assert!(collect_command(&dir).status().unwrap().success());
    let summary = python::load_dataset(&python, &dir);
    assert_eq!(summary["episodes"], 24);
    assert_eq!(summary["unique_actions"], 8);
    assert_eq!(summary["clips_shape"], serde_json::json!([24, 2, 176400]));
    assert_eq!(summary["actions_shape"], serde_json::json!([24, 3]));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The split keeps every repeat of an action on one side, holds out the asked number of
/// actions, and is the same from the same seed.
#[test]
fn split_keeps_repeats_together_and_is_reproducible() {
    let dir = scratch("split");
    assert!(collect_command(&dir).status().unwrap().success());
    let split = |seed: &str| {
        let out = dataset("split", &dir, &["--test-actions", "3", "--seed", seed]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = std::fs::read_to_string(dir.join("split.json")).unwrap();
        serde_json::from_str::<serde_json::Value>(&text).unwrap()
    };
    let ids = |v: &serde_json::Value| -> Vec<u64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap())
            .collect()
    };
    let a = split("42");
    let (test, train) = (ids(&a["test_actions"]), ids(&a["train_actions"]));
    assert_eq!(test.len(), 3);
    assert_eq!(train.len(), 5);
    assert!(test.iter().all(|t| !train.contains(t)));
    for e in ids(&a["test_episodes"]) {
        assert!(
            test.contains(&(e / 3)),
            "episode {e} is not of a test action"
        );
    }
    assert_eq!(
        ids(&a["test_episodes"]).len() + ids(&a["train_episodes"]).len(),
        24
    );
    assert_eq!(split("42"), a);
    assert_ne!(split("7")["test_actions"], a["test_actions"]);
    // The split file beside the data does not upset verify.
    assert!(dataset("verify", &dir, &[]).status.success());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Two shards collected apart and merged hold the same episodes, byte for byte, and the same
/// manifest as the collection made whole; a missing or repeated shard is refused.
#[test]
fn merged_shards_equal_the_whole_collection() {
    let whole = scratch("whole");
    assert!(collect_command(&whole).status().unwrap().success());
    let shard = |k: &str| {
        let dir = scratch(&format!("shard{}", &k[..1]));
        let status = collect_command(&dir).args(["--shard", k]).status().unwrap();
        assert!(status.success());
        dir
    };
    let (a, b) = (shard("0/2"), shard("1/2"));
    let merged = scratch("merged");
    let merge = |shards: &[&PathBuf], out: &Path| {
        Command::new(AURL)
            .args(["dataset", "merge"])
            .args(shards)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    let out = merge(&[&a, &b], &merged);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (w, m) = (tree(&whole), tree(&merged));
    assert_eq!(w.keys().collect::<Vec<_>>(), m.keys().collect::<Vec<_>>());
    for (name, bytes) in &w {
        if name != "dataset.json" {
            assert!(m[name] == *bytes, "{name} differs");
        }
    }
    let missing = merge(&[&a], &scratch("merged-missing"));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("shard 1/2 is missing"));
    let twice = merge(&[&a, &a], &scratch("merged-twice"));
    assert!(String::from_utf8_lossy(&twice.stderr).contains("again"));
    for d in [whole, a, b, merged] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The simulator's bytes are what the committed golden records say (`tests/fixtures/golden/`,
/// made by its `make.sh`): per task, 2 actions x 2 repeats at seed 2026, every episode's WAV
/// checksum, timing and contact summary, and the backend's settings. A refactor of the
/// simulator or its sound model that is meant to change nothing must keep them; one that is
/// meant to change them remakes them with `make.sh` and says why.
#[test]
fn the_simulator_makes_the_golden_datasets_bytes() {
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/golden");
    let read = |path: &Path| {
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    };
    for task in aurl_gym::TaskId::ALL {
        let out = scratch(&format!("golden-{task}"));
        let status = Command::new(AURL)
            .args([
                "collect",
                "--task",
                task.name(),
                "--actions",
                "2",
                "--repeats",
                "2",
            ])
            .args(["--seed", "2026", "--jobs", "2", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(status.status.success(), "{task}: {status:?}");
        let rows = |text: &str| -> Vec<serde_json::Value> {
            text.lines()
                .map(|l| serde_json::from_str(l).unwrap())
                .collect()
        };
        let made = rows(&read(&out.join("manifest.jsonl")));
        let want = rows(&read(&golden.join(format!("{task}.manifest.jsonl"))));
        assert_eq!(made.len(), want.len(), "{task}: episodes");
        for (m, w) in made.iter().zip(&want) {
            assert_eq!(
                m, w,
                "{task}, episode {}: the simulated bytes changed",
                w["episode"]
            );
        }
        let metadata: serde_json::Value =
            serde_json::from_str(&read(&out.join("dataset.json"))).unwrap();
        let settings: serde_json::Value =
            serde_json::from_str(&read(&golden.join(format!("{task}.backend.json")))).unwrap();
        assert_eq!(
            metadata["backend_settings"], settings,
            "{task}: the backend's settings"
        );
        let _ = std::fs::remove_dir_all(&out);
    }
}

/// A dataset of the rapier backend is a dataset like any other: `aurl collect --backend rapier`
/// writes it, it verifies, splits, and a model trains on it and scores its test split.
#[test]
fn a_rapier_dataset_verifies_and_trains() {
    let dir = scratch("rapier");
    let (d, model) = (dir.to_str().unwrap(), dir.join("sup"));
    aurl_ok(&[
        "collect",
        "--backend",
        "rapier",
        "--task",
        "striking-vertical",
        "--actions",
        "6",
        "--repeats",
        "2",
        "--seed",
        "4",
        "--jobs",
        "2",
        "--out",
        d,
    ]);
    assert_eq!(rows(&dir), 12);
    let metadata: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("dataset.json")).unwrap()).unwrap();
    assert_eq!(metadata["backend"], "rapier", "{metadata}");
    aurl_ok(&["dataset", "verify", d]);
    aurl_ok(&["dataset", "split", d, "--test-actions", "2"]);
    let train = cli::supervised_args(&dir, &model);
    aurl_ok(&train.iter().map(String::as_str).collect::<Vec<_>>());
    // One prediction per test episode (2 actions x 2 repeats), and a finite score.
    let predictions = std::fs::read_to_string(model.join("predictions.csv")).unwrap();
    assert_eq!(predictions.lines().count(), 1 + 4, "{predictions}");
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model.join("result.json")).unwrap()).unwrap();
    assert_eq!(result["test_episodes"], 4, "{result}");
    assert!(
        result["mse"].as_f64().is_some_and(f64::is_finite),
        "{result}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// `aurl sim --backend rapier` reports the same episode as `aurl sim` does on MuJoCo, where the
/// motion decides it: the upright board's one strike, at the same time and speed.
#[test]
fn aurl_sim_runs_either_engine() {
    let report = |backend: &str| -> serde_json::Value {
        let out = aurl_ok(&[
            "sim",
            "--backend",
            backend,
            "--task",
            "striking-vertical",
            "--action",
            "0.1,0.6,0.6,-0.3,1.5,1.5,3.7",
            "--seed",
            "3",
            "--json",
        ]);
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let (mujoco, rapier) = (report("sim"), report("rapier"));
    let figure = |r: &serde_json::Value, key: &str| r["contacts"][key].as_f64().unwrap();
    assert_eq!(figure(&rapier, "strikes"), 1.0, "{rapier}");
    assert_eq!(
        rapier["audio"].as_array().unwrap().len(),
        2,
        "two microphones"
    );
    let (tm, tr) = (
        figure(&mujoco, "first_strike"),
        figure(&rapier, "first_strike"),
    );
    assert!(
        (tm - tr).abs() < 0.02,
        "first strike {tr} s on rapier, {tm} s on MuJoCo"
    );
    let (vm, vr) = (
        figure(&mujoco, "max_approach_speed"),
        figure(&rapier, "max_approach_speed"),
    );
    assert!(
        (vm - vr).abs() < 0.15 * vm,
        "approach {vr} m/s on rapier, {vm} on MuJoCo"
    );
}
