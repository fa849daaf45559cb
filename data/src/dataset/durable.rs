//! When a collection's files reach the disk.
//!
//! Each episode's files are renamed into place whole, so a killed process leaves complete
//! episodes and stray temporaries, whichever way they are written. What a sync adds is survival
//! of a power loss or a kernel crash, and syncing each file before its rename made the disk's
//! latency part of every episode: 1.5 to 3 ms of a 30 to 90 ms simulated episode, a worker
//! idle all the while. So the collector writes its episodes unsynced and a [`Flusher`] syncs
//! the dataset's filesystem once a second, beside the workers, and once more before the
//! manifest is written: the manifest's presence still means everything it lists is on disk.
//! A power loss loses at most the last second's episodes, whose rows may then name short or
//! empty files; a resume checks every row's WAV against its checksum (and its frames), and
//! collects again what does not match, the same bytes from the same seeds.

use super::{DatasetError, io_error};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// How an episode's files reach the disk.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Durability {
    /// Each file synced before it is renamed into place (and so before the row naming it).
    EachFile,
    /// Renamed into place unsynced, while a [`Flusher`] syncs the filesystem.
    Flushed,
}

/// Writes `bytes` to `path` atomically, synced as `durability` says.
pub fn write_durably(
    path: &Path,
    bytes: &[u8],
    durability: Durability,
) -> Result<(), DatasetError> {
    match durability {
        Durability::EachFile => aurl_gym::write_atomic(path, bytes),
        Durability::Flushed => aurl_gym::write_atomic_unsynced(path, bytes),
    }
    .map_err(io_error(path))
}

/// Syncs the filesystem holding `dir`: every file written to it so far is on disk after.
#[cfg(target_os = "linux")]
pub fn sync_filesystem(dir: &Path) -> std::io::Result<()> {
    use std::os::fd::AsRawFd;
    let handle = std::fs::File::open(dir)?;
    // SAFETY: `handle` is an open descriptor for the whole call.
    if unsafe { libc::syncfs(handle.as_raw_fd()) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Syncs the filesystem holding `dir` (here: every filesystem, POSIX has no narrower call).
#[cfg(all(unix, not(target_os = "linux")))]
pub fn sync_filesystem(dir: &Path) -> std::io::Result<()> {
    std::fs::metadata(dir)?;
    // SAFETY: sync(2) takes no arguments and cannot fail.
    unsafe { libc::sync() };
    Ok(())
}

/// The durability a collection writes with: [`Durability::Flushed`] where the filesystem can
/// be synced as a whole, else each file synced.
pub fn collection_durability() -> Durability {
    if cfg!(unix) {
        Durability::Flushed
    } else {
        Durability::EachFile
    }
}

/// Syncs a dataset's filesystem every [`Flusher::PERIOD`] on a thread of its own, until
/// [`Flusher::finish`] syncs it a last time.
pub struct Flusher {
    root: PathBuf,
    stop: Arc<(Mutex<bool>, Condvar)>,
    thread: Option<JoinHandle<Option<std::io::Error>>>,
}

impl Flusher {
    /// How long an episode may stay unsynced, at most about: the episodes a power loss can cost.
    pub const PERIOD: Duration = Duration::from_secs(1);

    /// Starts syncing the filesystem holding `root` (where unsynced writes are the
    /// collection's [`collection_durability`]; else it only syncs at the end).
    pub fn start(root: &Path) -> Self {
        let stop = Arc::new((Mutex::new(false), Condvar::new()));
        let thread = (collection_durability() == Durability::Flushed).then(|| {
            let (stop, root) = (stop.clone(), root.to_path_buf());
            std::thread::spawn(move || {
                let (stopped, wake) = &*stop;
                let mut guard = stopped.lock().expect("no flusher panics holding it");
                loop {
                    let (next, timeout) = wake
                        .wait_timeout(guard, Self::PERIOD)
                        .expect("no flusher panics holding it");
                    guard = next;
                    if *guard {
                        return None;
                    }
                    if timeout.timed_out()
                        && let Err(e) = sync_filesystem(&root)
                    {
                        return Some(e);
                    }
                }
            })
        });
        Self {
            root: root.to_path_buf(),
            stop,
            thread,
        }
    }

    /// Stops the background syncs and syncs once more: every file written before is on disk.
    /// A sync that failed on the way is the error, naming the dataset's directory.
    pub fn finish(mut self) -> Result<(), DatasetError> {
        let failed = self.halt();
        match failed {
            Some(error) => Err(io_error(&self.root)(error)),
            None if collection_durability() == Durability::Flushed => {
                sync_filesystem(&self.root).map_err(io_error(&self.root))
            }
            None => Ok(()),
        }
    }

    /// Stops the thread, returning the error it stopped on, if it did.
    fn halt(&mut self) -> Option<std::io::Error> {
        let thread = self.thread.take()?;
        let (stopped, wake) = &*self.stop;
        *stopped.lock().expect("no flusher panics holding it") = true;
        wake.notify_all();
        thread.join().expect("the flusher does not panic")
    }
}

impl Drop for Flusher {
    /// A collection that stops on an error still syncs what it wrote, for the resume to keep.
    fn drop(&mut self) {
        if self.thread.is_some() {
            self.halt();
            let _ = sync_filesystem(&self.root);
        }
    }
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    /// A fresh directory of this test's own.
    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("aurl-durable-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_flushed_write_is_whole_and_leaves_no_temporary() {
        let dir = scratch("whole");
        let path = dir.join("a.wav");
        let flusher = Flusher::start(&dir);
        write_durably(&path, b"RIFF", Durability::Flushed).unwrap();
        write_durably(&path, b"RIFF2", Durability::Flushed).unwrap();
        flusher.finish().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"RIFF2");
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["a.wav"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_sync_of_a_missing_directory_is_an_error_naming_it() {
        let gone = scratch("gone").join("gone");
        let error = Flusher::start(&gone).finish().unwrap_err();
        assert!(error.to_string().contains("gone"), "{error}");
        std::fs::remove_dir_all(gone.parent().unwrap()).unwrap();
    }
}
