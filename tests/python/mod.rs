//! Loading a dataset with the Python script users read it with, where Python has what the
//! script needs.

use std::path::Path;
use std::process::Command;

/// `AURL_PYTHON`, else `python3`, if it imports numpy and soundfile; otherwise `None`, after
/// saying that the calling test is skipped and why.
pub fn python_with_numpy_and_soundfile() -> Option<String> {
    let python = std::env::var("AURL_PYTHON").unwrap_or_else(|_| "python3".into());
    let probe = Command::new(&python)
        .args(["-c", "import numpy, soundfile"])
        .output();
    if probe.is_ok_and(|o| o.status.success()) {
        Some(python)
    } else {
        eprintln!(
            "skipped: {python} lacks numpy or soundfile (pip install numpy soundfile, or set AURL_PYTHON)"
        );
        None
    }
}

/// Runs `scripts/load_dataset.py DIR` and returns the summary it prints.
pub fn load_dataset(python: &str, dir: &Path) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/load_dataset.py");
    let out = Command::new(python).arg(script).arg(dir).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}
