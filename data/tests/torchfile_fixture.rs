//! The params.pt reader against files PyTorch wrote (`tests/fixtures/make_aurl_fixture.py`,
//! committed): every action comes back bit for bit, from the ZIP and the legacy containers,
//! float32 and float64, with a storage offset; damaged files are errors naming the file.

use aurl_data::torchfile::{DType, read_tensor};
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/aurl")
}

#[test]
fn every_fixture_action_is_read_exactly() {
    let expected: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixtures().join("expected.json")).unwrap())
            .unwrap();
    let mut dtypes = std::collections::BTreeSet::new();
    let mut count = 0;
    for (tree, rows) in expected["trees"].as_object().unwrap() {
        for row in rows.as_array().unwrap() {
            let path = fixtures()
                .join(tree)
                .join(row["folder"].as_str().unwrap())
                .join("params.pt");
            let t = read_tensor(&path).unwrap();
            let bits: Vec<u64> = row["action_bits"]
                .as_array()
                .unwrap()
                .iter()
                .map(|b| b.as_u64().unwrap())
                .collect();
            assert_eq!(t.shape, vec![bits.len()], "{}", path.display());
            let got: Vec<u64> = t.values.iter().map(|v| v.to_bits()).collect();
            assert_eq!(got, bits, "{}", path.display());
            let dtype = match row["dtype"].as_str().unwrap() {
                "float64" => DType::Float64,
                "float32" => DType::Float32,
                other => panic!("fixture dtype {other}"),
            };
            assert_eq!(t.dtype, dtype);
            dtypes.insert(format!("{dtype:?}"));
            count += 1;
        }
    }
    assert_eq!(count, 14);
    assert_eq!(dtypes.len(), 2);
}

#[test]
fn the_fixtures_hold_both_containers() {
    let dir = fixtures().join("striking-horizontal");
    let mut zip = 0;
    let mut legacy = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let bytes = std::fs::read(entry.unwrap().path().join("params.pt")).unwrap();
        if bytes.starts_with(b"PK") {
            zip += 1;
        } else {
            legacy += 1;
        }
    }
    assert_eq!((zip, legacy), (8, 1));
}

#[test]
fn damaged_files_are_errors_that_name_them() {
    let scratch = std::env::temp_dir().join(format!("aurl-torchfile-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).unwrap();
    let source = fixtures().join("rattling/2022-02-10_09-00-00_1d2e3f4/params.pt");
    let bytes = std::fs::read(&source).unwrap();
    let cases: [(&str, Vec<u8>, &str); 4] = [
        ("truncated.pt", bytes[..bytes.len() / 2].to_vec(), "ZIP"),
        ("empty.pt", Vec::new(), "empty"),
        ("text.pt", b"0.5, 4.25, 3".to_vec(), "not a torch.save file"),
        (
            "flipped.pt",
            {
                // Damage the pickle inside the archive: the ZIP's CRC check catches it.
                let mut b = bytes.clone();
                let at = b.windows(6).position(|w| w == b"torch.").unwrap_or(100) + 2;
                b[at] ^= 0x55;
                b
            },
            "checksum",
        ),
    ];
    for (name, content, needle) in cases {
        let path = scratch.join(name);
        std::fs::write(&path, content).unwrap();
        let e = read_tensor(&path).unwrap_err().to_string();
        assert!(e.contains(name), "{e}");
        assert!(e.contains(needle), "{name}: {e}");
    }
    let e = read_tensor(&scratch.join("absent.pt"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("absent.pt"), "{e}");
    std::fs::remove_dir_all(&scratch).unwrap();
}

/// The hostile files of `tests/fixtures/make_hostile_params.py` (each a way to make a naive
/// reader allocate terabytes, overflow its stack, loop through memory or read the wrong
/// elements) are refused, each for its own reason; the good ones beside them read.
#[test]
fn hostile_files_are_refused_for_what_they_are() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/hostile");
    for (folder, why) in [
        ("2022-02-01-huge-shape", "too many elements"),
        ("2022-02-01-memo-bomb", "builds more than"),
        ("2022-02-01-deep-lists", "builds more than"),
        ("2022-02-01-deep-tuples", "nested more than"),
        ("2022-02-01-many-marks", "open MARKs"),
        ("2022-02-01-offset-wrap", "reaches outside its storage"),
        ("2022-02-01-long-string", "truncated"),
    ] {
        let path = root.join(folder).join("params.pt");
        let e = read_tensor(&path).unwrap_err().to_string();
        assert!(e.contains(folder) && e.contains(why), "{folder}: {e}");
    }
    let t = read_tensor(&root.join("2022-01-01-10-00-00-good/params.pt")).unwrap();
    assert_eq!((t.dtype, t.values), (DType::Float32, vec![0.5, 6.0, 3.0]));
}
