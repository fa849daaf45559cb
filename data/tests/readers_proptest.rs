//! Property tests of the readers of everything a dataset directory holds: arbitrary mutations
//! of a good `dataset.json`, manifest row, `split.json` and `params.pt` (bytes flipped, cut,
//! inserted; JSON fields replaced by values of any type and size) never panic, and whatever
//! parses is safe to plan from.

use aurl_data::dataset::{
    FORMAT, FORMAT_VERSION, Metadata, Record, Shard, Split, episode_ids, limits, parse_manifest,
};
use proptest::prelude::*;
use serde_json::{Value, json};
use std::path::Path;

fn good_metadata() -> Metadata {
    let spec = aurl_gym::TaskId::Swatting.spec();
    Metadata {
        format: FORMAT.into(),
        version: FORMAT_VERSION,
        task: spec.name.into(),
        action_names: spec.action_space.names.clone(),
        backend: "mujoco".into(),
        backend_settings: json!({"mujoco": "3.17.0", "timestep_s": 0.0005}),
        sample_rate: 44_100,
        microphones: vec!["mic_board_left".into(), "mic_board_right".into()],
        clip_samples: 176_400,
        actions: 1000,
        repeats: 5,
        seed: Some(42),
        shard: Shard::new(1, 4).unwrap(),
        software: "aurl 0.1.0".into(),
        command: "aurl collect --task swatting".into(),
        variation: None,
        frames: None,
    }
}

fn good_record() -> Value {
    json!({
        "episode": 7, "action_id": 1, "repeat": 2, "action": [0.1, 1.4, 3.0], "seed": 99,
        "audio": "episodes/000007.wav",
        "sha256": "0f".repeat(32), "duration_s": 4.0, "program_start_s": 0.05,
        "program_end_s": 1.2, "fault": null, "peak_dbfs": [-12.5, -14.0],
        "contacts": {"impacts": 3, "sustained": 1, "first_strike": 0.4, "strikes": 2,
                     "strike_impulse": 0.01, "max_approach_speed": 1.1,
                     "strike_centroid": [0.1, 0.2, 0.3]},
    })
}

fn good_split() -> Value {
    json!({"seed": 42, "test_actions": [1], "train_actions": [5, 9],
           "test_episodes": [5, 6, 7, 8, 9], "train_episodes": [25, 26, 27, 28, 29]})
}

fn params_pt() -> Vec<Vec<u8>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/aurl");
    let mut files = Vec::new();
    for tree in ["rattling", "striking-horizontal"] {
        let mut folders: Vec<_> = std::fs::read_dir(root.join(tree))
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .collect();
        folders.sort();
        files.extend(
            folders
                .iter()
                .take(3)
                .map(|f| std::fs::read(f.join("params.pt")).unwrap()),
        );
    }
    files
}

/// A ZIP `params.pt` with its `data.pkl` replaced by `edit(data.pkl)`, archived again (so
/// that the mutation reaches the unpickler instead of failing the archive's CRC).
fn with_pickle(zip_bytes: &[u8], edit: impl Fn(&[u8]) -> Vec<u8>) -> Vec<u8> {
    use std::io::{Read, Write};
    let mut archive = zip::ZipArchive::new(std::io::Cursor::new(zip_bytes)).unwrap();
    let mut out = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let stored =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for i in 0..archive.len() {
        let mut entry = archive.by_index(i).unwrap();
        let name = entry.name().unwrap().to_string();
        let mut bytes = Vec::new();
        entry.read_to_end(&mut bytes).unwrap();
        if name.ends_with("data.pkl") {
            bytes = edit(&bytes);
        }
        out.start_file(name, stored).unwrap();
        out.write_all(&bytes).unwrap();
    }
    out.finish().unwrap().into_inner()
}

/// A byte-level edit of a file.
#[derive(Clone, Debug)]
enum Edit {
    Flip(usize, u8),
    Cut(usize),
    Insert(usize, Vec<u8>),
    Delete(usize, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), 1u8..=255).prop_map(|(i, b)| Edit::Flip(i, b)),
        any::<usize>().prop_map(Edit::Cut),
        (
            any::<usize>(),
            proptest::collection::vec(any::<u8>(), 1..16)
        )
            .prop_map(|(i, b)| Edit::Insert(i, b)),
        (any::<usize>(), 1usize..64).prop_map(|(i, n)| Edit::Delete(i, n)),
    ]
}

fn apply(bytes: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for e in edits {
        let at = |i: usize, len: usize| if len == 0 { 0 } else { i % len };
        match e {
            Edit::Flip(i, x) if !b.is_empty() => {
                let k = at(*i, b.len());
                b[k] ^= x;
            }
            Edit::Cut(i) => b.truncate(at(*i, b.len() + 1)),
            Edit::Insert(i, x) => {
                let k = at(*i, b.len() + 1);
                b.splice(k..k, x.iter().copied());
            }
            Edit::Delete(i, n) if !b.is_empty() => {
                let k = at(*i, b.len());
                let end = (k + n).min(b.len());
                b.drain(k..end);
            }
            _ => {}
        }
    }
    b
}

/// A JSON value of any type, including sizes no count may have.
fn any_json() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        prop_oneof![
            Just(0u64),
            Just(1),
            Just(u64::MAX),
            Just(1 << 63),
            Just(10u64.pow(15))
        ]
        .prop_map(Value::from),
        any::<f64>()
            .prop_filter("JSON has no NaN", |f| f.is_finite())
            .prop_map(Value::from),
        ".{0,12}".prop_map(Value::from),
        Just(json!("/etc/passwd")),
        Just(json!("../episodes/000001.wav")),
        Just(json!([])),
        Just(json!({"index": 0, "count": 0})),
        Just(json!({"index": 9, "count": 2})),
        Just(json!([1e308, -1e308, 0.0])),
    ]
}

/// Replaces the field at `path` (keys, or indices into arrays) of `v`, or adds it.
fn replace(v: &mut Value, pick: &[usize], with: Value) {
    let mut cur = v;
    for (depth, p) in pick.iter().enumerate() {
        let last = depth + 1 == pick.len();
        let next = match cur {
            Value::Object(map) if !map.is_empty() => {
                let key = map.keys().nth(p % map.len()).unwrap().clone();
                map.get_mut(&key).unwrap()
            }
            Value::Array(items) if !items.is_empty() => {
                let k = p % items.len();
                &mut items[k]
            }
            _ => break,
        };
        if last {
            *next = with;
            return;
        }
        cur = next;
    }
}

/// What a reader may do with a parsed metadata, none of which may panic or run long.
fn plan_from(m: &Metadata) {
    assert!(m.check().is_ok(), "parsed, so checked");
    assert!(m.actions <= limits::MAX_ACTIONS && m.repeats <= limits::MAX_REPEATS);
    let _ = episode_ids(m).take(1000).count();
    let _ = m.wav_bytes();
    let _ = m.spec().unwrap();
    let _ = m.differences(&good_metadata());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn metadata_bytes_never_panic(edits in proptest::collection::vec(edit(), 1..6)) {
        let text = serde_json::to_vec_pretty(&good_metadata()).unwrap();
        if let Ok(m) = serde_json::from_slice::<Metadata>(&apply(&text, &edits)) {
            plan_from(&m);
        }
    }

    #[test]
    fn metadata_fields_never_panic(
        picks in proptest::collection::vec(proptest::collection::vec(any::<usize>(), 1..3), 1..4),
        values in proptest::collection::vec(any_json(), 4),
    ) {
        let mut v = serde_json::to_value(good_metadata()).unwrap();
        for (pick, value) in picks.iter().zip(values) {
            replace(&mut v, pick, value);
        }
        if let Ok(m) = serde_json::from_value::<Metadata>(v) {
            plan_from(&m);
        }
    }

    #[test]
    fn rows_never_panic(
        edits in proptest::collection::vec(edit(), 0..4),
        picks in proptest::collection::vec(proptest::collection::vec(any::<usize>(), 1..3), 0..3),
        values in proptest::collection::vec(any_json(), 3),
    ) {
        let mut v = good_record();
        for (pick, value) in picks.iter().zip(values) {
            replace(&mut v, pick, value);
        }
        let text = apply(serde_json::to_string(&v).unwrap().as_bytes(), &edits);
        if let Ok(r) = serde_json::from_slice::<Record>(&text) {
            // A parsed row's audio is its own episode's file, inside the dataset.
            prop_assert_eq!(r.audio, format!("episodes/{:06}.wav", r.episode));
        }
        let manifest = String::from_utf8_lossy(&text).repeat(3);
        let _ = parse_manifest(&manifest);
    }

    #[test]
    fn splits_never_panic(
        picks in proptest::collection::vec(proptest::collection::vec(any::<usize>(), 1..3), 1..3),
        values in proptest::collection::vec(any_json(), 2),
    ) {
        let mut v = good_split();
        for (pick, value) in picks.iter().zip(values) {
            replace(&mut v, pick, value);
        }
        if let Ok(s) = serde_json::from_value::<Split>(v) {
            let _ = s.check(&good_metadata());
        }
    }

    #[test]
    fn params_pt_never_panics(
        file in 0usize..6,
        edits in proptest::collection::vec(edit(), 1..5),
    ) {
        let files = params_pt();
        let bytes = apply(&files[file % files.len()], &edits);
        let _ = aurl_data::torchfile::parse(&bytes);
    }

    #[test]
    fn pickles_never_panic(
        file in 0usize..6,
        edits in proptest::collection::vec(edit(), 1..5),
    ) {
        let files: Vec<Vec<u8>> = params_pt().into_iter().filter(|f| f.starts_with(b"PK")).collect();
        let bytes = with_pickle(&files[file % files.len()], |p| apply(p, &edits));
        let _ = aurl_data::torchfile::parse(&bytes);
    }
}
