//! A dataset nobody can corrupt by accident: each damage a careless or hostile user could do,
//! made by the test from a good dataset, is named by `aurl dataset verify` (file and field),
//! makes no command panic, hang or abort, and loses nothing good; two writers never share a
//! directory.

mod cli;

use cli::{assert_fails_naming, assert_no_panic, aurl, copy_tree, scratch, text, tree};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

const ACTIONS: usize = 4;
const REPEATS: usize = 2;

fn collect_args(out: &Path, seed: u64) -> Vec<String> {
    [
        "collect",
        "--task",
        "swatting",
        "--actions",
        &ACTIONS.to_string(),
        "--repeats",
        &REPEATS.to_string(),
        "--jobs",
        "1",
        "--seed",
        &seed.to_string(),
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([out.display().to_string()])
    .collect()
}

/// The good dataset every case starts from (collected once, split, features computed), and
/// what it holds.
fn good() -> &'static (PathBuf, std::collections::BTreeMap<String, Vec<u8>>) {
    static GOOD: OnceLock<(PathBuf, std::collections::BTreeMap<String, Vec<u8>>)> = OnceLock::new();
    GOOD.get_or_init(|| {
        let dir = scratch("damage", "good");
        let out = aurl(collect_args(&dir, 5));
        assert!(out.status.success(), "{}", text(&out));
        let out = aurl([
            "dataset",
            "split",
            dir.to_str().unwrap(),
            "--test-actions",
            "1",
        ]);
        assert!(out.status.success(), "{}", text(&out));
        let files = tree(&dir);
        (dir, files)
    })
}

/// A copy of the good dataset to damage.
fn copy(name: &str) -> PathBuf {
    let dir = scratch("damage", name);
    copy_tree(&good().0, &dir);
    dir
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn write_json(path: &Path, v: &Value) {
    std::fs::write(path, serde_json::to_string(v).unwrap()).unwrap();
}

fn edit_json(path: &Path, edit: impl FnOnce(&mut Value)) {
    let mut v = read_json(path);
    edit(&mut v);
    write_json(path, &v);
}

/// Edits episode `e`'s row file and its manifest line alike (so that only the edit is wrong).
fn edit_row(dir: &Path, e: usize, edit: impl Fn(&mut Value)) {
    edit_json(&dir.join(format!("episodes/{e:06}.json")), &edit);
    let manifest = dir.join("manifest.jsonl");
    let lines: Vec<String> = std::fs::read_to_string(&manifest)
        .unwrap()
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let mut v: Value = serde_json::from_str(l).unwrap();
            if i == e {
                edit(&mut v);
            }
            serde_json::to_string(&v).unwrap()
        })
        .collect();
    std::fs::write(manifest, lines.join("\n") + "\n").unwrap();
}

fn verify(dir: &Path) -> std::process::Output {
    aurl(["dataset", "verify", dir.to_str().unwrap()])
}

fn features(dir: &Path) -> std::process::Output {
    aurl(["features", dir.to_str().unwrap(), "--jobs", "1"])
}

/// Every reading and writing command on a damaged directory: none may panic.
fn no_command_panics(dir: &Path, what: &str) {
    let d = dir.to_str().unwrap();
    let merged = scratch("damage", &format!("{what}-merged"));
    for (name, out) in [
        ("verify", verify(dir)),
        ("verify --json", aurl(["dataset", "verify", d, "--json"])),
        (
            "split",
            aurl(["dataset", "split", d, "--test-actions", "1"]),
        ),
        ("features", features(dir)),
        (
            "merge",
            aurl(["dataset", "merge", d, "--out", merged.to_str().unwrap()]),
        ),
    ] {
        assert_no_panic(&out, &format!("{what}: {name}"));
    }
    let _ = std::fs::remove_dir_all(merged);
}

#[test]
fn edited_metadata_is_refused_naming_the_field() {
    // (case, field edited, its new value, what the error must say)
    let cases: [(&str, &str, Value, &str); 9] = [
        (
            "shard-count-zero",
            "shard",
            json!({"index": 0, "count": 0}),
            "shard 0/0",
        ),
        (
            "shard-index-beyond",
            "shard",
            json!({"index": 5, "count": 2}),
            "shard 5/2",
        ),
        (
            "repeats-huge",
            "repeats",
            json!(9_223_372_036_854_775_808u64),
            "repeats = 9223372036854775808",
        ),
        (
            "actions-huge",
            "actions",
            json!(1_000_000_000_000_000u64),
            "actions = 1000000000000000",
        ),
        (
            "sample-rate-zero",
            "sample_rate",
            json!(0),
            "sample_rate = 0",
        ),
        ("clip-zero", "clip_samples", json!(0), "clip_samples = 0"),
        ("task-unknown", "task", json!("juggling"), "juggling"),
        (
            "microphones-none",
            "microphones",
            json!([]),
            "microphones = 0",
        ),
        ("version", "version", json!(7), "version 7"),
    ];
    for (name, field, value, needle) in cases {
        let dir = copy(name);
        edit_json(&dir.join("dataset.json"), |m| m[field] = value.clone());
        assert_fails_naming(&verify(&dir), name, &["dataset.json", needle]);
        no_command_panics(&dir, name);
        // Resuming the collection is refused the same way, and nothing is lost.
        let before = tree(&dir);
        let out = aurl(collect_args(&dir, 5));
        assert_fails_naming(&out, &format!("{name}: collect"), &["dataset.json"]);
        assert_eq!(tree(&dir), before, "{name}: the resume changed files");
        std::fs::remove_dir_all(dir).unwrap();
    }
    // Another engine's dataset verifies, whatever the engine; a backend name that no
    // backend could have is a problem verify lists.
    let dir = copy("backend");
    edit_json(&dir.join("dataset.json"), |m| {
        m["backend"] = json!("gazebo")
    });
    let out = verify(&dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    edit_json(&dir.join("dataset.json"), |m| {
        m["backend"] = json!("Gazebo 11!")
    });
    assert_fails_naming(&verify(&dir), "backend", &["dataset.json", "Gazebo 11!"]);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn rows_are_checked_against_the_plan() {
    // (case, episode edited, edit, what verify must say)
    type Edit = fn(&mut Value);
    let cases: [(&str, usize, Edit, &[&str]); 6] = [
        (
            "outside-space",
            1,
            |r| r["action"][0] = json!(9.0),
            &["000001.json: action", "base_vel", "outside"],
        ),
        (
            "repeat-differs",
            1,
            |r| r["action"][0] = json!(r["action"][0].as_f64().unwrap() * 0.5),
            &[
                "000001.json: action",
                "differs from its action's first repeat",
                "seed 5 draws",
            ],
        ),
        (
            "seed",
            2,
            |r| r["seed"] = json!(12345),
            &["000002.json: seed Some(12345)"],
        ),
        (
            "place",
            3,
            |r| r["repeat"] = json!(0),
            &["000003.json: says episode 3 (action 1, repeat 0)"],
        ),
        (
            "audio-outside",
            3,
            |r| r["audio"] = json!("/etc/passwd"),
            &["000003.json", "audio \"/etc/passwd\""],
        ),
        (
            "checksum-not-hex",
            4,
            |r| r["sha256"] = json!("../../etc/shadow"),
            &["000004.json", "sha256"],
        ),
    ];
    for (name, episode, edit, needles) in cases {
        let dir = copy(name);
        edit_row(&dir, episode, edit);
        assert_fails_naming(&verify(&dir), name, needles);
        no_command_panics(&dir, name);
        if name == "audio-outside" || name == "checksum-not-hex" {
            // Features never follow a row outside the dataset.
            assert_fails_naming(
                &features(&dir),
                name,
                &["manifest.jsonl", "not a manifest row"],
            );
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn the_manifest_and_split_are_checked() {
    let dir = copy("manifest-order");
    let manifest = dir.join("manifest.jsonl");
    let mut lines: Vec<String> = std::fs::read_to_string(&manifest)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    lines.swap(1, 2);
    std::fs::write(&manifest, lines.join("\n") + "\n").unwrap();
    assert_fails_naming(
        &verify(&dir),
        "order",
        &["manifest.jsonl line 2: episode 2 out of order"],
    );
    no_command_panics(&dir, "manifest-order");
    lines.swap(1, 2);
    lines[2] = lines[1].clone();
    std::fs::write(&manifest, lines.join("\n") + "\n").unwrap();
    assert_fails_naming(
        &verify(&dir),
        "duplicate",
        &["manifest.jsonl line 3: episode 1 again"],
    );
    std::fs::write(&manifest, "").unwrap();
    assert_fails_naming(&verify(&dir), "empty", &["manifest.jsonl: 0 rows"]);
    assert_fails_naming(&features(&dir), "empty: features", &["lists no episodes"]);
    no_command_panics(&dir, "manifest-empty");
    std::fs::remove_dir_all(dir).unwrap();

    let dir = copy("split");
    let split = dir.join("split.json");
    let good_split = read_json(&split);
    let test_action = good_split["test_actions"][0].clone();
    edit_json(&split, |s| {
        s["train_actions"].as_array_mut().unwrap().push(test_action)
    });
    assert_fails_naming(&verify(&dir), "split overlap", &["split.json", "in both"]);
    write_json(&split, &good_split);
    edit_json(&split, |s| s["test_actions"] = json!([99]));
    assert_fails_naming(
        &verify(&dir),
        "split unknown",
        &["split.json", "action 99 is not in this dataset"],
    );
    no_command_panics(&dir, "split");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn damaged_files_are_named_and_a_resume_repairs_them() {
    let dir = copy("files");
    // A row cut in half (a partial write by an older version or a full disk), a WAV too short
    // for its header, and a stray temporary of a dead writer.
    let row = dir.join("episodes/000004.json");
    let bytes = std::fs::read(&row).unwrap();
    std::fs::write(&row, &bytes[..bytes.len() / 2]).unwrap();
    std::fs::write(dir.join("episodes/000005.wav"), b"RIFF\x10\0\0\0WAVE").unwrap();
    std::fs::write(dir.join("episodes/.000006.wav.999-0.partial"), b"junk").unwrap();
    assert_fails_naming(
        &verify(&dir),
        "files",
        &[
            "000004.json: not a manifest row",
            "000005.wav: 12 bytes, where an episode's WAV of this dataset has",
        ],
    );
    no_command_panics(&dir, "files");
    // The same command resumes: it writes the two episodes again and ends with the bytes of
    // the good dataset (the split and the feature cache aside, which it does not write).
    let out = aurl(collect_args(&dir, 5));
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("recorded again, being damaged: 2 episodes"),
        "{}",
        text(&out)
    );
    assert!(verify(&dir).status.success(), "{}", text(&verify(&dir)));
    let repaired = tree(&dir);
    for (name, bytes) in &good().1 {
        if name.starts_with("episodes/") || name == "manifest.jsonl" {
            assert!(repaired.get(name) == Some(bytes), "{name} differs");
        }
    }
    assert!(!repaired.keys().any(|k| k.ends_with(".partial")));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn features_trust_neither_the_wavs_nor_their_cache() {
    let dir = copy("features");
    let out = features(&dir);
    assert!(out.status.success(), "{}", text(&out));
    let cache = dir.join("features/paper.safetensors");
    let cached = std::fs::read(&cache).unwrap();
    // A WAV changed after the cache was made: neither reused nor zero-padded.
    let wav = dir.join("episodes/000003.wav");
    let good_wav = std::fs::read(&wav).unwrap();
    let mut flipped = good_wav.clone();
    let k = flipped.len() - 10;
    flipped[k] ^= 0x20;
    std::fs::write(&wav, &flipped).unwrap();
    assert_fails_naming(
        &features(&dir),
        "changed wav",
        &["000003.wav: checksum", "not the manifest's"],
    );
    std::fs::remove_file(&wav).unwrap();
    assert_fails_naming(&features(&dir), "deleted wav", &["000003.wav"]);
    std::fs::write(&wav, &good_wav).unwrap();
    // A forged cache of 0 channels, and one of fewer episodes under the right fingerprint:
    // both recomputed, to the same features.
    std::fs::write(&cache, forge_cache(&cached, Forgery::NoChannels)).unwrap();
    let out = features(&dir);
    assert!(
        out.status.success() && text(&out).contains("recomputed"),
        "{}",
        text(&out)
    );
    assert_same_tensors(&std::fs::read(&cache).unwrap(), &cached);
    std::fs::write(&cache, forge_cache(&cached, Forgery::FewerEpisodes)).unwrap();
    let out = features(&dir);
    assert!(
        out.status.success() && text(&out).contains("recomputed (its shape"),
        "{}",
        text(&out)
    );
    assert_same_tensors(&std::fs::read(&cache).unwrap(), &cached);
    std::fs::remove_dir_all(dir).unwrap();
}

/// Two feature caches hold the same tensors (their metadata's order may differ).
fn assert_same_tensors(a: &[u8], b: &[u8]) {
    let (a, b) = (
        safetensors::SafeTensors::deserialize(a).unwrap(),
        safetensors::SafeTensors::deserialize(b).unwrap(),
    );
    for name in ["features", "moments", "episodes"] {
        let (x, y) = (a.tensor(name).unwrap(), b.tensor(name).unwrap());
        assert_eq!(x.shape(), y.shape(), "{name}");
        assert!(x.data() == y.data(), "{name} differs");
    }
}

enum Forgery {
    NoChannels,
    FewerEpisodes,
}

/// A feature cache that is well formed, with a valid data checksum and the dataset's
/// fingerprint, but not the dataset's features.
fn forge_cache(bytes: &[u8], forgery: Forgery) -> Vec<u8> {
    use safetensors::{Dtype, SafeTensors, tensor::TensorView};
    use sha2::{Digest, Sha256};
    let (_, header) = SafeTensors::read_metadata(bytes).unwrap();
    let mut meta = header.metadata().clone().unwrap();
    let st = SafeTensors::deserialize(bytes).unwrap();
    let (f, m, e) = (
        st.tensor("features").unwrap(),
        st.tensor("moments").unwrap(),
        st.tensor("episodes").unwrap(),
    );
    let [n, c, mels, t]: [usize; 4] = f.shape().try_into().unwrap();
    let (features, moments, episodes, shapes) = match forgery {
        Forgery::NoChannels => (
            Vec::new(),
            Vec::new(),
            e.data().to_vec(),
            [vec![n, 0, mels, t], vec![n, 0, 3], vec![n]],
        ),
        Forgery::FewerEpisodes => {
            let per = c * mels * t * 4;
            (
                f.data()[..(n - 1) * per].to_vec(),
                m.data()[..(n - 1) * c * 3 * 8].to_vec(),
                e.data()[..(n - 1) * 8].to_vec(),
                [vec![n - 1, c, mels, t], vec![n - 1, c, 3], vec![n - 1]],
            )
        }
    };
    let mut hash = Sha256::new();
    for part in [&features, &moments, &episodes] {
        hash.update((part.len() as u64).to_le_bytes());
        hash.update(part);
    }
    meta.insert("data_sha256".into(), format!("{:x}", hash.finalize()));
    let [sf, sm, se] = shapes;
    let tensors = vec![
        (
            "features",
            TensorView::new(Dtype::F32, sf, &features).unwrap(),
        ),
        (
            "moments",
            TensorView::new(Dtype::F64, sm, &moments).unwrap(),
        ),
        (
            "episodes",
            TensorView::new(Dtype::I64, se, &episodes).unwrap(),
        ),
    ];
    safetensors::serialize(tensors, Some(meta)).unwrap()
}

#[test]
fn absurd_requests_fail_at_once_naming_the_option() {
    let dir = scratch("damage", "absurd");
    let d = dir.to_str().unwrap();
    let out = aurl([
        "collect",
        "--task",
        "rattling",
        "--actions",
        "1000000000000",
        "--out",
        d,
    ]);
    assert_fails_naming(&out, "--actions", &["--actions = 1000000000000"]);
    assert!(!dir.join("dataset.json").exists());
    let out = aurl([
        "collect",
        "--task",
        "rattling",
        "--actions",
        "10",
        "--repeats",
        "9223372036854775807",
        "--out",
        d,
    ]);
    assert_fails_naming(&out, "--repeats", &["--repeats = 9223372036854775807"]);
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/tests/fixtures/aurl/rattling");
    let out = aurl([
        "dataset",
        "import-aurl",
        src.to_str().unwrap(),
        d,
        "--task",
        "rattling",
        "--clip-samples",
        "1000000000000",
    ]);
    assert_fails_naming(&out, "--clip-samples", &["--clip-samples = 1000000000000"]);
    // An import into its own source (or inside it) is refused before anything is written.
    let copy_src = scratch("damage", "import-src");
    copy_tree(&src, &copy_src);
    let before = tree(&copy_src);
    let s = copy_src.to_str().unwrap();
    let escape = format!(
        "{}/../{}/inner",
        scratch("damage", "missing").display(),
        copy_src.file_name().unwrap().to_str().unwrap()
    );
    for target in [s.to_string(), format!("{s}/inner"), escape] {
        let out = aurl(["dataset", "import-aurl", s, &target, "--task", "rattling"]);
        assert_fails_naming(&out, "import into source", &["overlap"]);
    }
    assert_eq!(tree(&copy_src), before);
    for d in [dir, copy_src] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn an_interrupted_merge_resumes() {
    let shard = |k: usize| {
        let dir = scratch("damage", &format!("shard{k}"));
        let mut args = collect_args(&dir, 5);
        args.extend(["--shard".into(), format!("{k}/2")]);
        let out = aurl(args);
        assert!(out.status.success(), "{}", text(&out));
        dir
    };
    let (a, b) = (shard(0), shard(1));
    let merged = scratch("damage", "merged");
    let merge = || {
        aurl([
            "dataset",
            "merge",
            a.to_str().unwrap(),
            b.to_str().unwrap(),
            "--out",
            merged.to_str().unwrap(),
        ])
    };
    let out = merge();
    assert!(out.status.success(), "{}", text(&out));
    let whole = tree(&merged);
    // As a kill would leave it: no manifest, some episodes missing or half there, a temporary.
    std::fs::remove_file(merged.join("manifest.jsonl")).unwrap();
    for e in [2, 5] {
        std::fs::remove_file(merged.join(format!("episodes/{e:06}.json"))).unwrap();
    }
    std::fs::remove_file(merged.join("episodes/000006.wav")).unwrap();
    std::fs::write(merged.join("episodes/.000007.wav.1-0.partial"), b"half").unwrap();
    let out = merge();
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(tree(&merged), whole);
    // A directory holding something else is still refused.
    let other = scratch("damage", "merge-other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "mine").unwrap();
    let out = aurl([
        "dataset",
        "merge",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        other.to_str().unwrap(),
    ]);
    assert_fails_naming(&out, "merge into other", &["not empty"]);
    assert_eq!(std::fs::read(other.join("notes.txt")).unwrap(), b"mine");
    for d in [a, b, merged, other] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// Two collections started together into one directory, many times: one wins, the other is
/// refused at once (by the lock, or by the winner's metadata if it already finished), and the
/// directory ends as the winner's collection made alone, byte for byte.
#[test]
fn two_writers_never_share_a_directory() {
    let reference = |seed: u64| {
        let dir = scratch("damage", &format!("alone-{seed}"));
        let out = aurl(collect_args(&dir, seed));
        assert!(out.status.success(), "{}", text(&out));
        let files = tree(&dir);
        (dir, files)
    };
    let (alone5, five) = reference(5);
    let (alone6, six) = reference(6);
    let mut refused_by_lock = 0;
    for round in 0..6 {
        let dir = scratch("damage", &format!("race-{round}"));
        let spawn = |seed: u64| {
            Command::new(cli::AURL)
                .args(collect_args(&dir, seed))
                .env("RUST_LOG", "error")
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (first, second) = if round % 2 == 0 { (5, 6) } else { (6, 5) };
        let (p, q) = (spawn(first), spawn(second));
        let (p, q) = (p.wait_with_output().unwrap(), q.wait_with_output().unwrap());
        assert_no_panic(&p, "first writer");
        assert_no_panic(&q, "second writer");
        let winners: Vec<u64> = [(first, &p), (second, &q)]
            .iter()
            .filter(|(_, o)| o.status.success())
            .map(|(s, _)| *s)
            .collect();
        assert_eq!(
            winners.len(),
            1,
            "round {round}: {}\n{}",
            text(&p),
            text(&q)
        );
        let loser = if p.status.success() { &q } else { &p };
        let message = text(loser);
        assert!(
            message.contains("is in use") || message.contains("holds a different dataset"),
            "round {round}: {message}"
        );
        refused_by_lock += usize::from(message.contains("in use"));
        let got = tree(&dir);
        let want = if winners[0] == 5 { &five } else { &six };
        // The recorded command names the directory: compare all else byte for byte.
        assert_eq!(
            got.keys().collect::<Vec<_>>(),
            want.keys().collect::<Vec<_>>()
        );
        for (name, bytes) in want {
            if name != "dataset.json" {
                assert!(got[name] == *bytes, "round {round}: {name} differs");
            }
        }
        assert!(verify(&dir).status.success(), "{}", text(&verify(&dir)));
        std::fs::remove_dir_all(dir).unwrap();
    }
    eprintln!("refused by the lock in {refused_by_lock} of 6 rounds");
    assert!(refused_by_lock > 0, "the writers never overlapped");
    for d in [alone5, alone6] {
        let _ = std::fs::remove_dir_all(d);
    }
}
