//! `aurl dataset verify`: checks a dataset directory against its plan, not only its files
//! against their rows. A dataset that passes holds exactly the episodes its metadata plans, in
//! order, each of them the plan's (action, repeat and seed), with a WAV that is the row's.

use super::{
    DatasetLock, IMPORTED_BACKEND, Layout, Metadata, Record, episode_ids, is_backend_name,
    read_episode_wav, read_manifest_text, read_metadata, read_record, read_split, same_action,
};
use crate::collect::{draw_actions, episode_seed};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// What `verify` found.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Report {
    /// Episodes the metadata says the directory holds.
    pub expected: usize,
    /// Episodes whose row, WAV and checksum are all right.
    pub good: usize,
    /// Each problem, naming its file (and the field or line).
    pub problems: Vec<String>,
}

impl Report {
    pub fn is_ok(&self) -> bool {
        self.problems.is_empty()
    }
}

/// Checks a dataset directory, under its shared lock (a directory being written is refused,
/// not half-checked):
/// - the metadata: parsed and bounded, task and backend known;
/// - every planned episode's row: present, readable, its ids its place in the layout, its
///   action in the task's space and equal across the action's repeats, and for a seeded
///   collection the action and seed the plan draws; its WAV present, readable, at the
///   metadata's rate, channels and length, with the row's checksum; its frames, where the
///   dataset stores them, as many as it says, each a PNG of its size with the row's checksum;
/// - the manifest: every episode once, in order, each line equal to its row file;
/// - `split.json`, if present: disjoint, every action of the directory once, its episodes
///   those of its actions;
/// - files in `episodes/` that belong to no planned episode.
///
/// Returns every problem, not just the first; only a missing, unreadable or invalid metadata
/// file (which leaves nothing to check against) and a held lock are errors.
pub fn verify(dir: &Path) -> Result<Report, super::DatasetError> {
    let _lock = DatasetLock::shared(dir)?;
    verify_locked(dir)
}

/// [`verify`] for a caller that already holds the directory's lock.
pub(crate) fn verify_locked(dir: &Path) -> Result<Report, super::DatasetError> {
    let layout = Layout::new(dir);
    let metadata = read_metadata(&layout)?;
    let ids: Vec<usize> = episode_ids(&metadata).collect();
    let mut report = Report {
        expected: ids.len(),
        ..Default::default()
    };
    let meta_path = layout.metadata();
    if !is_backend_name(&metadata.backend) {
        report.problems.push(format!(
            "{}: backend {:?} is no backend's name (lowercase letters, digits and dashes)",
            meta_path.display(),
            metadata.backend,
        ));
    }
    let spec = metadata.spec().expect("parsing checked the task");
    // The plan: a seeded collection's actions and seeds follow from its seed; recordings
    // have none.
    let drawn = match metadata.seed {
        Some(seed) if metadata.backend != IMPORTED_BACKEND => {
            match draw_actions(&spec, metadata.actions, seed) {
                Ok(actions) => Some((seed, actions)),
                Err(e) => {
                    report
                        .problems
                        .push(format!("{}: {e}", meta_path.display()));
                    None
                }
            }
        }
        Some(_) => {
            report.problems.push(format!(
                "{}: seed: imported recordings have none",
                meta_path.display()
            ));
            None
        }
        None if metadata.backend != IMPORTED_BACKEND => {
            report.problems.push(format!(
                "{}: seed: null, but a collection draws its actions from one",
                meta_path.display()
            ));
            None
        }
        None => None,
    };
    let mut records = BTreeMap::new();
    let mut first_of_action: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
    for &episode in &ids {
        let path = layout.record(episode);
        let name = path.display();
        if !path.exists() {
            report
                .problems
                .push(format!("{name}: missing (episode {episode})"));
            continue;
        }
        let record = match read_record(&path) {
            Ok(r) => r,
            Err(e) => {
                report.problems.push(e.to_string());
                continue;
            }
        };
        let before = report.problems.len();
        let (action_id, repeat) = metadata.place(episode);
        if record.episode != episode || record.action_id != action_id || record.repeat != repeat {
            report.problems.push(format!(
                "{name}: says episode {} (action {}, repeat {}); its place is episode {episode} (action {action_id}, repeat {repeat})",
                record.episode, record.action_id, record.repeat,
            ));
        }
        if let Err(e) = spec.check_action(&record.action) {
            report.problems.push(format!(
                "{name}: action {:?}: {e} (the task is {})",
                record.action, spec.name
            ));
        }
        match first_of_action.get(&action_id) {
            Some(first) if !same_action(first, &record.action) => {
                report.problems.push(format!(
                    "{name}: action {:?} differs from its action's first repeat {first:?}",
                    record.action
                ));
            }
            Some(_) => {}
            None => {
                first_of_action.insert(action_id, record.action.clone());
            }
        }
        match &drawn {
            Some((seed, actions)) => {
                if !same_action(&actions[action_id], &record.action) {
                    report.problems.push(format!(
                        "{name}: action {:?}; seed {seed} draws {:?} for action {action_id}",
                        record.action, actions[action_id]
                    ));
                }
                let expected = episode_seed(*seed, episode);
                if record.seed != Some(expected) {
                    report.problems.push(format!(
                        "{name}: seed {:?}; the collection's seed {seed} gives episode {episode} seed {expected}",
                        record.seed
                    ));
                }
            }
            None if metadata.seed.is_none() && record.seed.is_some() => {
                report.problems.push(format!(
                    "{name}: seed {:?} in a dataset no seed made",
                    record.seed
                ));
            }
            None => {}
        }
        check_draws(&metadata, &record, &mut report.problems);
        check_wav(&layout, &metadata, &record, &mut report.problems);
        check_frames(&layout, &metadata, &record, &mut report.problems);
        if report.problems.len() == before {
            report.good += 1;
        }
        records.insert(episode, record);
    }
    check_manifest(&layout, &metadata, &ids, &records, &mut report.problems);
    if layout.split().exists() {
        match read_split(&layout) {
            Err(e) => report.problems.push(e.to_string()),
            Ok(split) => report.problems.extend(
                split
                    .check(&metadata)
                    .into_iter()
                    .map(|p| format!("{}: {p}", layout.split().display())),
            ),
        }
    }
    // Files that belong to no episode of this dataset (named by parsing, so that a plan of
    // millions of episodes needs no set of their names).
    if let Ok(entries) = std::fs::read_dir(layout.episodes()) {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().to_string();
            let belongs = name
                .split_once('.')
                .and_then(|(stem, _)| stem.parse::<usize>().ok())
                .is_some_and(|e| {
                    ids.binary_search(&e).is_ok()
                        && ([Layout::audio_name(e), Layout::record_name(e)]
                            .contains(&format!("episodes/{name}"))
                            || super::frames::is_frame_of(
                                &name,
                                e,
                                metadata.frames.map_or(0, |f| f.count),
                            ))
                });
            if !belongs {
                report.problems.push(format!(
                    "{}: belongs to no episode of this dataset",
                    entry.path().display()
                ));
            }
        }
    }
    Ok(report)
}

/// The episode's draws: those the collection's variation gives its seed, exactly (a row can be
/// replayed from them), and none where nothing was varied.
fn check_draws(metadata: &Metadata, record: &Record, problems: &mut Vec<String>) {
    let name = Layout::record_name(record.episode);
    match (&metadata.variation, &record.variation, record.seed) {
        (None, None, _) => {}
        (None, Some(_), _) => problems.push(format!(
            "{name}: variation: draws in a dataset collected at the defaults"
        )),
        (Some(_), _, None) => problems.push(format!(
            "{name}: variation: a varied episode without the seed its draws come from"
        )),
        (Some(variation), found, Some(seed)) => {
            let expected = variation.draw(seed);
            if found.as_ref() != Some(&expected) {
                problems.push(format!(
                    "{name}: variation: {found:?}; the dataset's variation draws {expected:?} for seed {seed}"
                ));
            }
        }
    }
}

/// The episode's WAV: present, the dataset's size, the row's checksum, the metadata's rate,
/// channels and length.
fn check_wav(layout: &Layout, metadata: &Metadata, record: &Record, problems: &mut Vec<String>) {
    let name = layout.audio(record.episode);
    let problem = read_episode_wav(layout, metadata, record).and_then(|bytes| {
        let audio = aurl_gym::decode_wav(&bytes)?;
        metadata.check_audio(&audio)
    });
    if let Err(why) = problem {
        problems.push(format!(
            "{}: {why} ({} lists it)",
            name.display(),
            Layout::record_name(record.episode)
        ));
    }
}

/// The episode's frames: as many as the metadata stores, each present with its row's checksum
/// and a PNG of the metadata's size.
fn check_frames(layout: &Layout, metadata: &Metadata, record: &Record, problems: &mut Vec<String>) {
    let row = Layout::record_name(record.episode);
    let count = metadata.frames.map_or(0, |f| f.count);
    if record.frames.len() != count {
        problems.push(format!(
            "{row}: {} frames listed; the dataset stores {count} an episode",
            record.frames.len()
        ));
        return;
    }
    let Some(spec) = &metadata.frames else {
        return;
    };
    for k in 0..count {
        let problem = super::frames::read_frame(layout, record, k)
            .and_then(|bytes| super::decode_png(&bytes, spec).map(|_| ()));
        if let Err(why) = problem {
            problems.push(format!(
                "{}: {why} ({row} lists it)",
                layout.frame(record.episode, k).display()
            ));
        }
    }
}

/// The manifest: one line per planned episode, in order, each equal to its row file.
fn check_manifest(
    layout: &Layout,
    metadata: &Metadata,
    ids: &[usize],
    records: &BTreeMap<usize, Record>,
    problems: &mut Vec<String>,
) {
    let manifest = layout.manifest();
    let name = manifest.display();
    let text = match read_manifest_text(layout, metadata) {
        Ok(t) => t,
        Err(e) => {
            problems.push(format!(
                "{e} (the collection is not complete, or the manifest was lost)"
            ));
            return;
        }
    };
    let rows: Vec<&str> = text.lines().collect();
    if rows.len() != ids.len() {
        problems.push(format!(
            "{name}: {} rows, the dataset has {} episodes",
            rows.len(),
            ids.len()
        ));
    }
    let mut seen = BTreeSet::new();
    for (line, row) in rows.iter().enumerate() {
        let at = format!("{name} line {}", line + 1);
        match serde_json::from_str::<Record>(row) {
            Err(e) => problems.push(format!("{at}: not a manifest row: {e}")),
            Ok(r) => {
                if !seen.insert(r.episode) {
                    problems.push(format!("{at}: episode {} again", r.episode));
                } else if ids.get(line) != Some(&r.episode) {
                    problems.push(format!(
                        "{at}: episode {} out of order (the plan's episode here is {})",
                        r.episode,
                        ids.get(line).map_or("none".to_string(), |e| e.to_string())
                    ));
                }
                match records.get(&r.episode) {
                    Some(file) if *file == r => {}
                    Some(_) => problems.push(format!(
                        "{at}: episode {} differs from its row file",
                        r.episode
                    )),
                    None if ids.binary_search(&r.episode).is_err() => problems.push(format!(
                        "{at}: episode {} is not one this dataset plans",
                        r.episode
                    )),
                    None => {} // its row file's problem is reported above
                }
            }
        }
    }
}
