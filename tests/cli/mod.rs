//! Running the `aurl` command from the end-to-end tests, as a user would, and checking that a
//! failure is a message, never a Rust panic or an abort.

#![allow(dead_code)] // each test file uses its own part of this

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub const AURL: &str = env!("CARGO_BIN_EXE_aurl");

/// A fresh scratch directory for this test process (removed if it exists).
pub fn scratch(prefix: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aurl-{prefix}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A path as a command-line word (the tests' paths are UTF-8).
pub fn arg(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// `aurl ARGS...`, with its output.
pub fn aurl<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    Command::new(AURL)
        .args(args)
        .env("RUST_LOG", "error")
        .env_remove("RUST_BACKTRACE")
        .output()
        .unwrap()
}

/// `aurl ARGS...`, which must succeed: its output, or a failure that shows it.
pub fn succeed(args: &[&str]) -> String {
    let out = aurl(args);
    assert!(
        out.status.success(),
        "aurl {}: {}",
        args.join(" "),
        text(&out)
    );
    text(&out)
}

/// Stdout then stderr, as text; and the signal, where one ended the command (an out-of-memory
/// kill says nothing of its own).
pub fn text(o: &Output) -> String {
    use std::os::unix::process::ExitStatusExt;
    format!(
        "{}{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
        o.status
            .signal()
            .map(|s| format!("[ended by signal {s}]"))
            .unwrap_or_default()
    )
}

/// The command ended by itself (no signal: no abort, no stack overflow, no out-of-memory
/// kill) and did not panic (Rust's exit code 101 and its message).
pub fn assert_no_panic(o: &Output, what: &str) {
    let all = text(o);
    assert!(
        o.status.code().is_some(),
        "{what}: killed by a signal ({:?}):\n{all}",
        o.status
    );
    assert_ne!(o.status.code(), Some(101), "{what}: panicked:\n{all}");
    assert!(!all.contains("panicked at"), "{what}: panicked:\n{all}");
}

/// The command failed cleanly, and its output names every one of `needles`.
pub fn assert_fails_naming(o: &Output, what: &str, needles: &[&str]) {
    assert_no_panic(o, what);
    let all = text(o);
    assert!(!o.status.success(), "{what}: succeeded:\n{all}");
    for n in needles {
        assert!(all.contains(n), "{what}: {n:?} not in:\n{all}");
    }
}

/// Every file under `dir`, by relative path, with its bytes.
pub fn tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut files = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let rel = path.strip_prefix(dir).unwrap().display().to_string();
                files.insert(rel, std::fs::read(&path).unwrap());
            }
        }
    }
    files
}

/// Copies the directory tree `from` to `to` (which must not exist).
pub fn copy_tree(from: &Path, to: &Path) {
    for (rel, bytes) in tree(from) {
        let path = to.join(rel);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, bytes).unwrap();
    }
}

/// An AuRL fixture (`striking-horizontal`: 9 episodes, two microphones; or `rattling`: 5
/// episodes, one microphone), imported and split into a scratch directory `name`.
pub fn fixture(task: &str, name: &str) -> PathBuf {
    let dir = scratch("fixture", name);
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data/tests/fixtures/aurl")
        .join(task);
    for args in [
        vec![
            "dataset".into(),
            "import-aurl".into(),
            src.display().to_string(),
            dir.display().to_string(),
            "--task".into(),
            task.into(),
        ],
        vec![
            "dataset".into(),
            "split".into(),
            dir.display().to_string(),
            "--test-actions".into(),
            "1".into(),
        ],
    ] {
        let out = aurl(&args);
        assert!(out.status.success(), "{}", text(&out));
    }
    dir
}

/// Each step's loss, in order, from a run's `metrics.jsonl`.
pub fn losses(run: &Path) -> Vec<f64> {
    std::fs::read_to_string(run.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["loss"]
                .as_f64()
                .unwrap()
        })
        .collect()
}

/// `aurl supervised` (Sup) of a small, one-thread run of 2 epochs on `data` into `out`.
pub fn supervised_args(data: &Path, out: &Path) -> Vec<String> {
    [
        "supervised",
        "--epochs",
        "2",
        "--batch",
        "8",
        "--threads",
        "1",
        "--dataset",
        arg(data),
        "--out",
        arg(out),
    ]
    .map(String::from)
    .to_vec()
}

/// `aurl pretrain` of a small, one-thread run of `epochs` epochs.
pub fn pretrain_args(data: &Path, run: &Path, epochs: usize) -> Vec<String> {
    [
        "pretrain",
        "--run",
        &run.display().to_string(),
        "--dataset",
        &data.display().to_string(),
        "--preset",
        "reference-code",
        "--width",
        "0.0625",
        "--batch",
        "4",
        "--epochs",
        &epochs.to_string(),
        "--checkpoint-every",
        "2",
        "--warmup-epochs",
        "0",
        "--threads",
        "1",
        "--jobs",
        "1",
    ]
    .map(String::from)
    .to_vec()
}

/// Whether offscreen rendering works here; if not, says loudly that the tests skip (under CI:
/// fails, since `cargo xtask test` installs Mesa's EGL).
pub fn renders_here() -> bool {
    match aurl_sim::render::available() {
        Ok(()) => true,
        Err(e) => {
            let message =
                format!("SKIPPED: no offscreen rendering here ({e}), so filming is not tested");
            assert!(
                std::env::var_os("CI").is_none(),
                "{message}; CI runs every test"
            );
            eprintln!("\n*** {message} ***\n");
            false
        }
    }
}
