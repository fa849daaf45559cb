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

use super::{DatasetError, invalid, io_error};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The lock file's name inside a dataset directory.
pub const LOCK_FILE: &str = ".aurl-lock";

/// A held lock on a dataset directory, released when dropped.
#[derive(Debug)]
pub struct DatasetLock {
    /// `None` for a reader of a read-only directory without a lock file, which no writer can
    /// write into either.
    file: Option<File>,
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
            file: Some(file),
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
        let path = dir.join(LOCK_FILE);
        let mut file = match Self::open(dir, false) {
            Ok((file, _)) => file,
            Err(DatasetError::Io { error, .. })
                if matches!(
                    error.kind(),
                    std::io::ErrorKind::NotFound
                        | std::io::ErrorKind::PermissionDenied
                        | std::io::ErrorKind::ReadOnlyFilesystem
                ) && !path.exists() =>
            {
                return Ok(DatasetLock {
                    file: None,
                    path,
                    exclusive: false,
                });
            }
            Err(e) => return Err(e),
        };
        match file.try_lock_shared() {
            Ok(()) => Ok(DatasetLock {
                file: Some(file),
                path,
                exclusive: false,
            }),
            Err(TryLockError::WouldBlock) => Err(refusal(&mut file, dir, false)),
            Err(TryLockError::Error(e)) => Err(io_error(&path)(e)),
        }
    }

    /// Opens (creating, for a writer) the lock file, never through a symbolic link: a dataset
    /// whose `.aurl-lock` links elsewhere must not get that file emptied.
    fn open(dir: &Path, exclusive: bool) -> Result<(File, PathBuf), DatasetError> {
        let path = dir.join(LOCK_FILE);
        let mut options = OpenOptions::new();
        options.read(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt;
            options.custom_flags(libc::O_NOFOLLOW);
        }
        let file = options
            .clone()
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            // A reader of a read-only copy can still lock the file it may only read.
            .or_else(|e| {
                if exclusive {
                    Err(e)
                } else {
                    options.open(&path)
                }
            })
            .map_err(|e| match e.raw_os_error() {
                #[cfg(unix)]
                Some(libc::ELOOP) => invalid(&path, "is a symbolic link, not this dataset's lock"),
                _ => io_error(&path)(e),
            })?;
        if !file.metadata().map_err(io_error(&path))?.is_file() {
            return Err(invalid(&path, "is not a regular file"));
        }
        Ok((file, path))
    }

    fn rewrite(&mut self, bytes: &[u8]) -> Result<(), DatasetError> {
        let Some(file) = self.file.as_mut() else {
            return Ok(());
        };
        (|| {
            file.set_len(0)?;
            file.rewind()?;
            file.write_all(bytes)?;
            file.flush()
        })()
        .map_err(io_error(&self.path))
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
        if !holder.is_empty() && !holder_is_dead(&holder) {
            break;
        }
        holder.clear();
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let holder = if holder.is_empty() {
        "another aurl process holds it (a reader such as verify, or a writer starting)".to_string()
    } else {
        format!("being written by {holder}")
    };
    DatasetError::Locked {
        dir: dir.to_path_buf(),
        holder: format!(
            "{holder}; {} is refused, try again when it is done",
            if exclusive {
                "a second writer"
            } else {
                "a reader"
            }
        ),
    }
}

/// Whether the process a holder line (`pid N: ...`) names is gone: a killed writer's line
/// stays in the file until the next writer replaces it. Only Linux's /proc can say; elsewhere
/// the line is believed.
fn holder_is_dead(holder: &str) -> bool {
    let pid = holder
        .strip_prefix("pid ")
        .and_then(|rest| rest.split(':').next())
        .and_then(|p| p.trim().parse::<u32>().ok());
    match pid {
        Some(pid) => {
            Path::new("/proc/self").exists() && !Path::new("/proc").join(pid.to_string()).exists()
        }
        None => false,
    }
}

impl Drop for DatasetLock {
    fn drop(&mut self) {
        let Some(file) = &self.file else { return };
        if self.exclusive {
            // Say no one holds it; a killed holder's line stays, and the next writer replaces it.
            let _ = file.set_len(0);
        }
        let _ = file.unlock();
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
        assert!(e.contains("a reader such as verify"), "{e}");
        drop((r1, _r2));
        drop(DatasetLock::exclusive(&dir, "w").unwrap());
        // A killed writer's line is not believed.
        std::fs::write(dir.join(LOCK_FILE), "pid 4000000000: aurl collect\n").unwrap();
        let _reader = DatasetLock::shared(&dir).unwrap();
        let e = DatasetLock::exclusive(&dir, "w").unwrap_err().to_string();
        assert!(e.contains("a reader such as verify"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_lock_file_that_links_elsewhere_is_refused_and_left_alone() {
        let dir = std::env::temp_dir().join(format!("aurl-lock-link-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let victim = dir.join("victim.txt");
        std::fs::write(&victim, "keep me").unwrap();
        std::os::unix::fs::symlink(&victim, dir.join(LOCK_FILE)).unwrap();
        let e = DatasetLock::exclusive(&dir, "w").unwrap_err().to_string();
        assert!(e.contains("symbolic link"), "{e}");
        assert!(DatasetLock::shared(&dir).is_err());
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep me");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
