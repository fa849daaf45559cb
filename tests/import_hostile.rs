//! Hostile `params.pt` files (written by `data/tests/fixtures/make_hostile_params.py` with
//! plain `pickle` opcodes and `zipfile`, committed): each is refused as a damaged sample of its
//! folder, within a memory and CPU limit the test sets, and `--skip-damaged` imports the rest.

mod cli;

use cli::{assert_fails_naming, assert_no_panic, scratch, text};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn hostile_tree() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/tests/fixtures/hostile")
}

fn expected() -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/tests/fixtures/hostile.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `aurl dataset import-aurl` under `ulimit -v` (2 GiB of address space: a naive reader of
/// these files asks for terabytes) and `ulimit -t` (60 s of CPU: a naive one loops for hours).
fn import_limited(dir: &Path, extra: &[&str]) -> Output {
    let script = format!(
        "ulimit -v 2097152 && ulimit -t 60 && exec \"$0\" dataset import-aurl \"$1\" \"$2\" --task rattling --jobs 1 {}",
        extra.join(" ")
    );
    Command::new("sh")
        .arg("-c")
        .arg(script)
        .arg(cli::AURL)
        .arg(hostile_tree())
        .arg(dir)
        .env("RUST_LOG", "error")
        .output()
        .unwrap()
}

#[test]
fn hostile_params_are_refused_per_folder_within_bounded_memory() {
    let expected = expected();
    let hostile: Vec<&str> = expected["hostile"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let dir = scratch("hostile", "refused");
    let out = import_limited(&dir, &[]);
    let mut needles = vec![format!("{} damaged samples", hostile.len())];
    needles.extend(hostile.iter().map(|h| format!("{h}: params.pt")));
    let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
    assert_fails_naming(&out, "import", &needles);
    assert!(!dir.join("dataset.json").exists(), "something was written");
    // What each is refused for.
    let all = text(&out);
    for (folder, why) in [
        ("huge-shape", "too many elements"),
        ("memo-bomb", "builds more than"),
        ("deep-lists", "builds more than"),
        ("deep-tuples", "nested more than"),
        ("many-marks", "open MARKs"),
        ("offset-wrap", "reaches outside its storage"),
        ("long-string", "truncated"),
    ] {
        let line = all
            .lines()
            .find(|l| l.contains(folder))
            .unwrap_or_else(|| panic!("{folder} not named:\n{all}"));
        assert!(line.contains(why), "{folder}: {line}");
    }
    let out = import_limited(&dir, &["--skip-damaged"]);
    assert_no_panic(&out, "import --skip-damaged");
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("2 unique actions x 2 repeats = 4 episodes"),
        "{}",
        text(&out)
    );
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("dataset.json")).unwrap()).unwrap();
    let skipped = meta["backend_settings"]["skipped"].as_array().unwrap();
    assert_eq!(skipped.len(), hostile.len());
    let verify = cli::aurl(["dataset", "verify", dir.to_str().unwrap()]);
    assert!(verify.status.success(), "{}", text(&verify));
    let _ = std::fs::remove_dir_all(dir);
}
