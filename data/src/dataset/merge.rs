//! `aurl dataset merge`: the shards of one collection (`aurl collect --shard K/M` for every K)
//! joined into the whole, as if it had been collected in one directory.
//!
//! The merged directory is written like a collection: its metadata first, then each episode
//! (WAV, then row) copied from its shard, the manifest last. So a killed merge is resumed by
//! the same command, which copies only the episodes still missing.

use super::verify::verify_locked;
use super::{
    DatasetError, DatasetLock, Layout, Metadata, Planned, Record, Report, Shard, episode_ids,
    invalid, io_error, open_for_writing, read_episode_wav, read_metadata, read_record,
    write_atomic, write_manifest, write_row,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Joins the shards `sources` of one collection (the same plan, shards K/M for every K) into
/// `dir`: each is verified first (under its shared lock), their episodes are copied (each
/// frame's and WAV's checksum checked against its row as it is copied), and `dir` gets the whole
/// collection's metadata (with `command`) and manifest. Refuses shards of different plans,
/// missing or repeated shards, a damaged shard, a source that is `dir`, and a `dir` that
/// holds anything but an interrupted merge of the same collection, which it resumes.
pub fn merge(sources: &[PathBuf], dir: &Path, command: &str) -> Result<Report, DatasetError> {
    let first = sources
        .first()
        .ok_or_else(|| invalid(dir, "no shards to merge"))?;
    let out_canonical = std::fs::canonicalize(dir).ok();
    let mut locks = Vec::with_capacity(sources.len());
    for source in sources {
        if out_canonical.is_some() && std::fs::canonicalize(source).ok() == out_canonical {
            return Err(invalid(
                dir,
                "is one of the shards; merge into a new directory",
            ));
        }
        locks.push(DatasetLock::shared(source)?);
    }
    let base = read_metadata(&Layout::new(first))?;
    let count = base.shard.count();
    let mut seen: Vec<Option<(PathBuf, Metadata)>> = vec![None; count];
    for source in sources {
        let layout = Layout::new(source);
        let metadata = read_metadata(&layout)?;
        let differences = metadata.differences(&base);
        if !differences.is_empty() || metadata.shard.count() != count {
            return Err(invalid(
                &layout.metadata(),
                format!(
                    "another collection than {}: {}",
                    first.display(),
                    if differences.is_empty() {
                        "shard count".to_string()
                    } else {
                        differences.join(", ")
                    }
                ),
            ));
        }
        let index = metadata.shard.index();
        if let Some((other, _)) = seen[index].replace((source.clone(), metadata)) {
            return Err(invalid(
                source,
                format!("shard {index}/{count} again (also {})", other.display()),
            ));
        }
        let report = verify_locked(source)?;
        if !report.is_ok() {
            return Err(invalid(
                source,
                format!(
                    "{} problems, the first: {} (run aurl dataset verify)",
                    report.problems.len(),
                    report.problems[0]
                ),
            ));
        }
    }
    if let Some(k) = seen.iter().position(Option::is_none) {
        return Err(invalid(dir, format!("shard {k}/{count} is missing")));
    }
    let out = Layout::new(dir);
    let _lock = DatasetLock::exclusive(dir, command)?;
    // Only the lock (and the episodes folder a writer makes after the metadata) may be there
    // without an interrupted merge's metadata.
    let holds_other_things = std::fs::read_dir(&out.root)
        .map_err(io_error(&out.root))?
        .flatten()
        .any(|e| {
            let name = e.file_name();
            name != super::lock::LOCK_FILE
                && !(name == "episodes"
                    && std::fs::read_dir(e.path()).is_ok_and(|mut d| d.next().is_none()))
        });
    if holds_other_things && !out.metadata().exists() {
        return Err(invalid(
            dir,
            "is not empty and holds no interrupted merge; merge into a new directory",
        ));
    }
    let metadata = Metadata {
        shard: Shard::WHOLE,
        command: command.to_string(),
        ..base
    };
    // Where each episode comes from (the shard's directory), and its row.
    let mut origin: BTreeMap<usize, (&Path, Record)> = BTreeMap::new();
    let shards: Vec<(PathBuf, Metadata)> = seen.into_iter().flatten().collect();
    for (source, shard_meta) in &shards {
        let layout = Layout::new(source);
        for episode in episode_ids(shard_meta) {
            origin.insert(episode, (source, read_record(&layout.record(episode))?));
        }
    }
    let planned = |episode: usize| {
        let row = &origin[&episode].1;
        Planned {
            action: row.action.clone(),
            seed: row.seed,
        }
    };
    let resume = open_for_writing(&out, &metadata, &planned)?;
    for episode in resume.todo {
        let (source, row) = &origin[&episode];
        let from = Layout::new(source);
        // Every shard's WAVs have the whole collection's size (their metadata agree).
        let bytes = read_episode_wav(&from, &metadata, row).map_err(|why| {
            invalid(
                &from.audio(episode),
                format!("{why} (it changed since it was verified)"),
            )
        })?;
        for k in 0..row.frames.len() {
            let frame = super::frames::read_frame(&from, row, k).map_err(|why| {
                invalid(
                    &from.frame(episode, k),
                    format!("{why} (it changed since it was verified)"),
                )
            })?;
            write_atomic(&out.frame(episode, k), &frame)?;
        }
        write_atomic(&out.audio(episode), &bytes)?;
        write_row(&out, row, super::Durability::EachFile)?;
    }
    write_manifest(&out, &metadata)?;
    drop(locks);
    verify_locked(dir)
}
