//! `aurl dataset import-aurl` on trees in the public AuRL layout that PyTorch wrote
//! (`data/tests/fixtures/make_aurl_fixture.py`, committed): actions exactly, repeats grouped,
//! the recording's first channels sample for sample, damage refused by folder before anything
//! is written, and a resumed import ending with the same bytes.

mod python;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const AURL: &str = env!("CARGO_BIN_EXE_aurl");

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/tests/fixtures/aurl")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aurl-import-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn import(src: &Path, dir: &Path, task: &str, extra: &[&str]) -> Output {
    Command::new(AURL)
        .args(["dataset", "import-aurl"])
        .arg(src)
        .arg(dir)
        .args(["--task", task, "--jobs", "2"])
        .args(extra)
        .output()
        .unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn manifest(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("manifest.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn expected(tree: &str) -> Vec<serde_json::Value> {
    json(&fixtures().join("expected.json"))["trees"][tree]
        .as_array()
        .unwrap()
        .clone()
}

fn bits(v: &serde_json::Value) -> Vec<u64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap().to_bits())
        .collect()
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.path().is_dir() {
            copy_tree(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

#[test]
fn the_fixture_imports_with_exact_actions_grouped_repeats_and_the_first_channels() {
    let dir = scratch("horizontal");
    let src = fixtures().join("striking-horizontal");
    let out = import(&src, &dir, "striking-horizontal", &[]);
    assert!(out.status.success(), "{}", text(&out));
    let verify = Command::new(AURL)
        .args(["dataset", "verify"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(verify.status.success(), "{}", text(&verify));

    let meta = json(&dir.join("dataset.json"));
    assert_eq!(meta["task"], "striking-horizontal");
    assert_eq!(meta["actions"], 3);
    assert_eq!(meta["repeats"], 3);
    assert_eq!(meta["seed"], serde_json::Value::Null);
    assert_eq!(meta["microphones"].as_array().unwrap().len(), 2);
    let rows = manifest(&dir);
    let source = expected("striking-horizontal");
    assert_eq!(rows.len(), 9);
    let longest = source
        .iter()
        .map(|s| s["frames"].as_u64().unwrap())
        .max()
        .unwrap();
    assert_eq!(meta["clip_samples"].as_u64().unwrap(), longest);
    for (row, sample) in rows.iter().zip(&source) {
        // Sorted folders, three repeats of each action in a row: episode k is sample k.
        assert_eq!(row["source"]["folder"], sample["folder"]);
        let want: Vec<u64> = sample["action_bits"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b.as_u64().unwrap())
            .collect();
        assert_eq!(bits(&row["action"]), want, "{}", sample["folder"]);
        let episode = row["episode"].as_u64().unwrap();
        assert_eq!(row["action_id"].as_u64().unwrap(), episode / 3);
        assert_eq!(row["repeat"].as_u64().unwrap(), episode % 3);
        assert_eq!(row["seed"], serde_json::Value::Null);

        // The episode's WAV is the recording's first two channels, sample for sample, then
        // zeros to the clip length.
        let original = aurl_gym::read_wav(
            &src.join(sample["folder"].as_str().unwrap())
                .join("audio-clip.wav"),
        )
        .unwrap();
        let imported = aurl_gym::read_wav(&dir.join(row["audio"].as_str().unwrap())).unwrap();
        assert_eq!(original.channels.len(), 3);
        assert_eq!(imported.channels.len(), 2);
        let frames = sample["frames"].as_u64().unwrap() as usize;
        assert_eq!(row["source"]["samples"].as_u64().unwrap() as usize, frames);
        for c in 0..2 {
            assert_eq!(imported.channels[c][..frames], original.channels[c][..]);
            assert!(imported.channels[c][frames..].iter().all(|&x| x == 0.0));
            assert_eq!(imported.channels[c].len() as u64, longest);
        }
    }
    // The same trees the reference code builds: three unique actions, each with three
    // sample folders.
    let groups: BTreeMap<u64, usize> = rows.iter().fold(BTreeMap::new(), |mut m, r| {
        *m.entry(r["action_id"].as_u64().unwrap()).or_default() += 1;
        m
    });
    assert_eq!(groups.values().copied().collect::<Vec<_>>(), vec![3, 3, 3]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn uneven_repeats_keep_the_common_count_and_list_the_rest() {
    let dir = scratch("rattling");
    let src = fixtures().join("rattling");
    let out = import(&src, &dir, "rattle", &[]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("1 samples of actions recorded fewer times"),
        "{}",
        text(&out)
    );
    let meta = json(&dir.join("dataset.json"));
    assert_eq!(
        (meta["actions"].as_u64(), meta["repeats"].as_u64()),
        (Some(2), Some(2))
    );
    let incomplete = &meta["backend_settings"]["incomplete_actions"];
    assert_eq!(incomplete.as_array().unwrap().len(), 1);
    assert_eq!(meta["backend_settings"]["params_dtypes"][0], "float32");
    // float32 values come back as the f64 that holds them exactly, not a decimal rounding.
    let rows = manifest(&dir);
    assert_eq!(rows[2]["action"][0].as_f64().unwrap(), f64::from(1.0999f32));

    // One repeat per action takes all three actions.
    let one = scratch("rattling-one");
    let out = import(&src, &one, "rattling", &["--repeats", "1"]);
    assert!(out.status.success(), "{}", text(&out));
    let meta = json(&one.join("dataset.json"));
    assert_eq!(
        (meta["actions"].as_u64(), meta["repeats"].as_u64()),
        (Some(3), Some(1))
    );
    assert_eq!(
        meta["backend_settings"]["surplus_repeats"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    // The wrong task is refused by folder, naming the action's length.
    let wrong = scratch("rattling-wrong");
    let out = import(&src, &wrong, "swatting", &[]);
    assert!(!out.status.success());
    let message = text(&out);
    assert!(message.contains("2022-02-10_09-00-00_1d2e3f4"), "{message}");
    assert!(message.contains("right --task"), "{message}");
    assert!(!wrong.exists(), "nothing is written for a refused import");
    for d in [dir, one] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn damaged_samples_are_refused_by_folder_or_skipped_and_listed() {
    let src = scratch("damaged-src");
    copy_tree(&fixtures().join("striking-horizontal"), &src);
    let folder = |k: usize| {
        expected("striking-horizontal")[k]["folder"]
            .as_str()
            .unwrap()
            .to_string()
    };
    // A truncated params.pt, a missing WAV, a WAV cut short and a stray file.
    let params = src.join(folder(0)).join("params.pt");
    let bytes = std::fs::read(&params).unwrap();
    std::fs::write(&params, &bytes[..bytes.len() / 3]).unwrap();
    std::fs::remove_file(src.join(folder(4)).join("audio-clip.wav")).unwrap();
    let wav = src.join(folder(7)).join("audio-clip.wav");
    let bytes = std::fs::read(&wav).unwrap();
    std::fs::write(&wav, &bytes[..bytes.len() - 100]).unwrap();
    std::fs::write(src.join("notes.txt"), "collected by hand").unwrap();

    let dir = scratch("damaged");
    let out = import(&src, &dir, "striking-horizontal", &[]);
    assert!(!out.status.success());
    let message = text(&out);
    for (k, what) in [
        (0, "params.pt"),
        (4, "audio-clip.wav is missing"),
        (7, "truncated"),
    ] {
        let line = message
            .lines()
            .find(|l| l.contains(&folder(k)))
            .unwrap_or_else(|| panic!("{} not named in {message}", folder(k)));
        assert!(line.contains(what), "{line}");
    }
    assert!(message.contains("3 damaged samples"), "{message}");
    assert!(!dir.exists(), "nothing is written for a refused import");

    let out = import(&src, &dir, "striking-horizontal", &["--skip-damaged"]);
    assert!(out.status.success(), "{}", text(&out));
    let meta = json(&dir.join("dataset.json"));
    let skipped: Vec<String> = meta["backend_settings"]["skipped"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["folder"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(
        skipped,
        vec!["notes.txt".to_string(), folder(0), folder(4), folder(7)]
    );
    // Each action lost one sample: two repeats of each remain.
    assert_eq!(
        (meta["actions"].as_u64(), meta["repeats"].as_u64()),
        (Some(3), Some(2))
    );
    for d in [src, dir] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// Every file under `dir/episodes`, by path, with its bytes.
fn episode_files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir.join("episodes"))
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            (p.display().to_string(), std::fs::read(&p).unwrap())
        })
        .collect()
}

#[test]
fn an_interrupted_import_resumes_to_the_same_bytes() {
    let src = fixtures().join("striking-horizontal");
    let dir = scratch("resume");
    assert!(
        import(&src, &dir, "striking-horizontal", &[])
            .status
            .success()
    );
    let whole = episode_files(&dir);
    let manifest_bytes = std::fs::read(dir.join("manifest.jsonl")).unwrap();
    // What a kill mid-import leaves: some episodes without their row, a half-written
    // temporary, no manifest.
    for e in [2, 5, 8] {
        std::fs::remove_file(dir.join(format!("episodes/{e:06}.json"))).unwrap();
    }
    std::fs::write(dir.join("episodes/.000005.wav.partial"), b"RIFF").unwrap();
    std::fs::remove_file(dir.join("manifest.jsonl")).unwrap();
    let out = import(&src, &dir, "striking-horizontal", &[]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("6 already there, 3 imported"),
        "{}",
        text(&out)
    );
    let again = episode_files(&dir);
    assert_eq!(again, whole);
    assert_eq!(
        std::fs::read(dir.join("manifest.jsonl")).unwrap(),
        manifest_bytes
    );
    // Other options in the same directory are refused, naming what differs.
    let out = import(
        &src,
        &dir,
        "striking-horizontal",
        &["--clip-samples", "500"],
    );
    assert!(!out.status.success());
    assert!(text(&out).contains("clip_samples"), "{}", text(&out));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// An imported dataset loads in Python like a collected one (null seeds and program times
/// included), where Python has numpy and soundfile; skipped, saying so, otherwise.
#[test]
fn an_imported_dataset_loads_in_python() {
    let Some(python) = python::python_with_numpy_and_soundfile() else {
        return;
    };
    let dir = scratch("python");
    let out = import(
        &fixtures().join("striking-horizontal"),
        &dir,
        "striking-horizontal",
        &[],
    );
    assert!(out.status.success(), "{}", text(&out));
    let summary = python::load_dataset(&python, &dir);
    assert_eq!(summary["episodes"], 9);
    assert_eq!(summary["unique_actions"], 3);
    assert_eq!(summary["actions_shape"], serde_json::json!([9, 7]));
    std::fs::remove_dir_all(&dir).unwrap();
}
