//! The SHA-256 of every file a checkpoint or an evaluation directory holds, kept beside them
//! in `digests.json` and checked before anything is loaded.
//!
//! safetensors checks its header's offsets and shapes but nothing of the values: 200 flipped
//! bytes in a model's weights load without a word and move its results. The digests catch
//! that, and also a damaged `state.json` or `model.json` whose JSON still parses. A directory
//! without `digests.json` (older versions of aurl wrote none) is read unverified.

use crate::dataset::sha256_hex;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The file of a directory's digests.
pub const DIGESTS_FILE: &str = "digests.json";

/// The largest `digests.json` read: a few hundred bytes a file, for a handful of files.
const MAX_DIGESTS_BYTES: u64 = 1 << 20;

#[derive(Debug, Error)]
pub enum DigestError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a list of digests: {detail}")]
    Format { path: PathBuf, detail: String },
    #[error(
        "{path} is damaged: its SHA-256 is {found}, {expected} when it was written ({digests})"
    )]
    Damaged {
        path: PathBuf,
        expected: String,
        found: String,
        digests: PathBuf,
    },
    #[error("{path}: not among the files {digests} lists, so it cannot be verified")]
    Unlisted { path: PathBuf, digests: PathBuf },
}

/// File name to SHA-256 (hex) of the files of one directory.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Digests {
    pub files: BTreeMap<String, String>,
}

/// What [`verify`] found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verified {
    /// Every file asked for has the digest recorded when it was written.
    Intact,
    /// The directory has no digests (written before they were kept).
    Unrecorded,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DigestError + '_ {
    move |source| DigestError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A file name alone: no separator, not `.` or `..`, not empty.
fn is_plain_file_name(name: &str) -> bool {
    !name.is_empty() && name != "." && name != ".." && !name.contains(['/', '\\', '\0'])
}

/// Reads each of `names` in `dir` back from disk and writes their digests to
/// `dir/digests.json` (atomically): what was written, as it is on disk.
pub fn record(dir: &Path, names: &[&str]) -> Result<Digests, DigestError> {
    let mut digests = Digests::default();
    for name in names {
        let path = dir.join(name);
        let bytes = std::fs::read(&path).map_err(io(&path))?;
        digests.files.insert(name.to_string(), sha256_hex(&bytes));
    }
    let path = dir.join(DIGESTS_FILE);
    let text = serde_json::to_string_pretty(&digests).expect("digests serialise");
    aurl_gym::write_atomic(&path, text.as_bytes()).map_err(io(&path))?;
    Ok(digests)
}

/// The digests recorded in `dir`, if any.
pub fn recorded(dir: &Path) -> Result<Option<Digests>, DigestError> {
    let path = dir.join(DIGESTS_FILE);
    let size = match std::fs::metadata(&path) {
        Ok(m) => m.len(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(&path)(e)),
    };
    let format = |detail: String| DigestError::Format {
        path: path.clone(),
        detail,
    };
    if size > MAX_DIGESTS_BYTES {
        return Err(format(format!(
            "{size} bytes, more than the {MAX_DIGESTS_BYTES} a list of digests takes"
        )));
    }
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    let digests: Digests = serde_json::from_str(&text).map_err(|e| format(e.to_string()))?;
    // Names of files beside it, never a path: a hostile list could send the check to read
    // `/dev/zero` or a file outside the directory.
    if let Some(name) = digests.files.keys().find(|n| !is_plain_file_name(n)) {
        return Err(format(format!(
            "{name:?} is not the name of a file beside it"
        )));
    }
    Ok(Some(digests))
}

/// Checks `names` in `dir` against the digests recorded there: each must be listed and
/// unchanged. Every listed file is checked when `names` is empty.
pub fn verify(dir: &Path, names: &[&str]) -> Result<Verified, DigestError> {
    let Some(digests) = recorded(dir)? else {
        return Ok(Verified::Unrecorded);
    };
    let listed: Vec<&str> = digests.files.keys().map(String::as_str).collect();
    let names = if names.is_empty() { &listed } else { names };
    for name in names {
        let path = dir.join(name);
        let Some(expected) = digests.files.get(*name) else {
            return Err(DigestError::Unlisted {
                path,
                digests: dir.join(DIGESTS_FILE),
            });
        };
        let meta = std::fs::symlink_metadata(&path).map_err(io(&path))?;
        if !meta.is_file() {
            return Err(DigestError::Format {
                path: path.clone(),
                detail: "not a regular file".into(),
            });
        }
        let bytes = std::fs::read(&path).map_err(io(&path))?;
        let found = sha256_hex(&bytes);
        if &found != expected {
            return Err(DigestError::Damaged {
                path,
                expected: expected.clone(),
                found,
                digests: dir.join(DIGESTS_FILE),
            });
        }
    }
    Ok(Verified::Intact)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_changed_byte_is_caught_naming_the_file_and_an_unrecorded_directory_is_said_so() {
        let dir = std::env::temp_dir().join(format!("aurl-digest-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("a.bin"), [1u8, 2, 3]).unwrap();
        std::fs::write(dir.join("b.json"), b"{}").unwrap();
        assert_eq!(verify(&dir, &["a.bin"]).unwrap(), Verified::Unrecorded);
        record(&dir, &["a.bin", "b.json"]).unwrap();
        assert_eq!(verify(&dir, &[]).unwrap(), Verified::Intact);
        std::fs::write(dir.join("a.bin"), [1u8, 2, 4]).unwrap();
        let err = verify(&dir, &[]).unwrap_err().to_string();
        assert!(err.contains("a.bin is damaged"), "{err}");
        assert!(verify(&dir, &["b.json"]).is_ok());
        let err = verify(&dir, &["c.txt"]).unwrap_err().to_string();
        assert!(err.contains("c.txt") && err.contains("not among"), "{err}");
        std::fs::write(
            dir.join(DIGESTS_FILE),
            br#"{"files": {"../../etc/passwd": "00"}}"#,
        )
        .unwrap();
        let err = verify(&dir, &[]).unwrap_err().to_string();
        assert!(err.contains("not the name of a file beside it"), "{err}");
        std::fs::write(dir.join(DIGESTS_FILE), b"[1,2").unwrap();
        assert!(matches!(verify(&dir, &[]), Err(DigestError::Format { .. })));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
