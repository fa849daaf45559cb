//! One writer at a time: an OS file lock on `DIR/.aurl-lock`.
//!
//! Every command that writes into a dataset directory (collect, import, merge, split, the
//! feature cache) holds the exclusive lock for as long as it writes; readers (verify, training)
//! hold the shared one, so that they never see a writer's half-made dataset and a writer never
//! starts under a reader. A second writer is refused at once, with the holder's process id and
//! command line, which the holder writes into the lock file. The lock is the kernel's (`flock`
//! through `std::fs::File::try_lock`), so it dies with its process: a SIGKILLed collector
//! leaves nothing to clean up. The file itself stays (emptied when released): deleting a lock
//! file races with a process that has it open.

use super::{DatasetError, io_error};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The lock file's name inside a dataset directory.
pub const LOCK_FILE: &str = ".aurl-lock";

/// A held lock on a dataset directory, released when dropped.
#[derive(Debug)]
pub struct DatasetLock {
    file: File,
    path: PathBuf,
    exclusive: bool,
}

impl DatasetLock {
    /// The exclusive lock on `dir` (created if missing), for a writer described by `command`.
    pub fn exclusive(dir: &Path, command: &str) -> Result<Self, DatasetError> {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        let (mut file, path) = Self::open(dir, true)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => return Err(refusal(&mut file, dir, true)),
            Err(TryLockError::Error(e)) => return Err(io_error(&path)(e)),
        }
        // Only a lock that is held is a `DatasetLock`, whose drop empties and releases it.
        let mut lock = DatasetLock {
            file,
            path,
            exclusive: true,
        };
        let holder = format!(
            "pid {}: {}\n",
            std::process::id(),
            if command.is_empty() { "aurl" } else { command }
        );
        lock.rewrite(holder.as_bytes())?;
        Ok(lock)
    }

    /// The shared lock on the existing directory `dir`, for a reader.
    pub fn shared(dir: &Path) -> Result<Self, DatasetError> {
        if !dir.is_dir() {
            return Err(io_error(dir)(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "no such dataset directory",
            )));
        }
        let (mut file, path) = Self::open(dir, false)?;
        match file.try_lock_shared() {
            Ok(()) => Ok(DatasetLock {
                file,
                path,
                exclusive: false,
            }),
            Err(TryLockError::WouldBlock) => Err(refusal(&mut file, dir, false)),
            Err(TryLockError::Error(e)) => Err(io_error(&path)(e)),
        }
    }

    fn open(dir: &Path, exclusive: bool) -> Result<(File, PathBuf), DatasetError> {
        let path = dir.join(LOCK_FILE);
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .or_else(|e| {
                // A reader of a read-only copy of a dataset cannot create the file; it can
                // still lock an existing one it may only read, or do without.
                if exclusive { Err(e) } else { File::open(&path) }
            })
            .map_err(io_error(&path))?;
        Ok((file, path))
    }

    fn rewrite(&mut self, bytes: &[u8]) -> Result<(), DatasetError> {
        let path = self.path.clone();
        (|| {
            self.file.set_len(0)?;
            self.file.rewind()?;
            self.file.write_all(bytes)?;
            self.file.flush()
        })()
        .map_err(io_error(&path))
    }
}

/// The error for a lock someone else holds, naming them where the lock file says who.
fn refusal(file: &mut File, dir: &Path, exclusive: bool) -> DatasetError {
    // A writer names itself right after it locks: give it a moment to do so.
    let mut holder = String::new();
    for _ in 0..5 {
        let mut text = String::new();
        let _ = file.rewind().and_then(|()| file.read_to_string(&mut text));
        holder = text.lines().next().unwrap_or("").trim().to_string();
        if !holder.is_empty() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let holder = if holder.is_empty() {
        "another aurl process is reading it (a verify, features or training run)".to_string()
    } else {
        format!("being written by {holder}")
    };
    DatasetError::Locked {
        dir: dir.display().to_string(),
        holder: format!(
            "{holder}; {} waits until it is done",
            if exclusive {
                "a second writer"
            } else {
                "a reader"
            }
        ),
    }
}

impl Drop for DatasetLock {
    fn drop(&mut self) {
        if self.exclusive {
            // Say no one holds it; a killed holder's line stays, and the next writer replaces it.
            let _ = self.file.set_len(0);
        }
        let _ = self.file.unlock();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_writer_or_a_reader_is_refused_while_one_writes() {
        let dir = std::env::temp_dir().join(format!("aurl-lock-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let writer = DatasetLock::exclusive(&dir, "aurl collect --out x").unwrap();
        let e = DatasetLock::exclusive(&dir, "other")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("in use") && e.contains(&format!("pid {}", std::process::id())),
            "{e}"
        );
        assert!(e.contains("aurl collect --out x"), "{e}");
        let e = DatasetLock::shared(&dir).unwrap_err().to_string();
        assert!(e.contains("being written by"), "{e}");
        drop(writer);
        assert_eq!(std::fs::read(dir.join(LOCK_FILE)).unwrap(), b"");
        let r1 = DatasetLock::shared(&dir).unwrap();
        let _r2 = DatasetLock::shared(&dir).unwrap();
        let e = DatasetLock::exclusive(&dir, "w").unwrap_err().to_string();
        assert!(e.contains("reading it"), "{e}");
        drop((r1, _r2));
        drop(DatasetLock::exclusive(&dir, "w").unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
