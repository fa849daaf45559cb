//! The dataset on disk: plain files that Python reads with standard packages.
//!
//! ```text
//! DIR/dataset.json            metadata (task, backend and its settings, sample rate,
//!                             microphones, seeds, counts, software version, command)
//! DIR/episodes/000123.wav     one WAV per episode: 16-bit PCM, 44.1 kHz, channels = microphones
//! DIR/episodes/000123.json    that episode's manifest row, written after its WAV
//! DIR/manifest.jsonl          every row, in episode order (written once all are present)
//! ```
//!
//! An episode is part of the dataset once its row file exists: the WAV is written first, each
//! file to a temporary name and renamed into place, so a kill at any moment leaves complete
//! episodes and at most stray temporaries (`.*.partial`), which a resume deletes. Nothing in
//! the files depends on when or in which order episodes ran, so a resumed collection ends with
//! the same bytes as an uninterrupted one.

use aurl_gym::ContactSummary;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The format's name and version in `dataset.json`.
pub const FORMAT: &str = "aurl-dataset";
pub const FORMAT_VERSION: u32 = 1;

#[derive(Debug, Error)]
pub enum DatasetError {
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
    #[error(
        "{dir} holds a different dataset ({fields}); use another directory or the same command"
    )]
    Mismatch { dir: String, fields: String },
    #[error(transparent)]
    Wav(#[from] aurl_gym::WavError),
}

pub(crate) fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |error| DatasetError::Io {
        path: path.to_path_buf(),
        error,
    }
}

fn invalid(path: &Path, reason: impl Into<String>) -> DatasetError {
    DatasetError::Invalid {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// Which part of a collection a directory holds: the unique actions whose id is `index`
/// modulo `count` (all repeats of an action stay together).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    pub fn holds(&self, action_id: usize) -> bool {
        action_id % self.count == self.index
    }
}

impl std::str::FromStr for Shard {
    type Err = String;

    /// `K/M`, with K counted from 0.
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, m) = s
            .split_once('/')
            .ok_or_else(|| format!("shard {s:?}: expected K/M, e.g. 0/4"))?;
        let parse = |v: &str| {
            v.trim()
                .parse::<usize>()
                .map_err(|_| format!("shard {s:?}: {v:?} is not a whole number"))
        };
        let (index, count) = (parse(k)?, parse(m)?);
        if count == 0 || index >= count {
            return Err(format!("shard {s:?}: K must be in 0..M and M at least 1"));
        }
        Ok(Shard { index, count })
    }
}

/// `dataset.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Metadata {
    pub format: String,
    pub version: u32,
    /// The task's name (`aurl tasks`).
    pub task: String,
    pub action_names: Vec<String>,
    /// The backend's name and what it says about its settings (for the simulator: MuJoCo's
    /// version, physics, timing jitter and the sound model's parameters with their hash).
    pub backend: String,
    pub backend_settings: serde_json::Value,
    pub sample_rate: u32,
    /// Channel order of every WAV.
    pub microphones: Vec<String>,
    pub clip_samples: usize,
    /// Unique actions and repeats of the whole collection, and the seed that draws the actions
    /// and every episode's seed (null for imported recordings, which no seed made).
    pub actions: usize,
    pub repeats: usize,
    pub seed: Option<u64>,
    pub shard: Shard,
    /// The software that wrote it, and the command line.
    pub software: String,
    pub command: String,
}

impl Metadata {
    /// The fields that must agree for a directory to be resumed or merged: all but the shard
    /// (which resume and merge check their own ways) and the command.
    pub fn differences(&self, other: &Metadata) -> Vec<&'static str> {
        let mut d = Vec::new();
        let checks: [(&'static str, bool); 12] = [
            (
                "format",
                self.format == other.format && self.version == other.version,
            ),
            ("task", self.task == other.task),
            ("action_names", self.action_names == other.action_names),
            ("backend", self.backend == other.backend),
            (
                "backend_settings",
                self.backend_settings == other.backend_settings,
            ),
            ("sample_rate", self.sample_rate == other.sample_rate),
            ("microphones", self.microphones == other.microphones),
            ("clip_samples", self.clip_samples == other.clip_samples),
            ("actions", self.actions == other.actions),
            ("repeats", self.repeats == other.repeats),
            ("seed", self.seed == other.seed),
            ("software", self.software == other.software),
        ];
        for (name, same) in checks {
            if !same {
                d.push(name);
            }
        }
        d
    }
}

/// One episode's row of the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// action_id * repeats + repeat: unique in the collection, stable across shards.
    pub episode: usize,
    pub action_id: usize,
    pub repeat: usize,
    pub action: Vec<f64>,
    /// The episode's seed (null for an imported recording).
    pub seed: Option<u64>,
    /// The WAV, relative to the dataset directory.
    pub audio: String,
    /// SHA-256 of the WAV file, hex.
    pub sha256: String,
    pub duration_s: f64,
    /// The program's start and end in the recording, s (null where the recording does not
    /// say), and why it stopped early, if it did.
    pub program_start_s: Option<f64>,
    pub program_end_s: Option<f64>,
    pub fault: Option<String>,
    /// Peak level per microphone, dB re full scale (-200 for digital silence: JSON has no
    /// infinity).
    pub peak_dbfs: Vec<f64>,
    pub contacts: Option<ContactSummary>,
    /// Where an imported episode came from; absent for collected ones.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<Source>,
}

/// The recording an imported episode was made from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Source {
    /// The sample's folder, relative to the imported directory.
    pub folder: String,
    /// Samples per channel and channels of the original recording (the episode keeps the
    /// first `microphones` channels, padded with zeros or cut to `clip_samples`).
    pub samples: usize,
    pub channels: usize,
}

/// Paths inside a dataset directory.
#[derive(Clone, Debug)]
pub struct Layout {
    pub root: PathBuf,
}

impl Layout {
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    pub fn metadata(&self) -> PathBuf {
        self.root.join("dataset.json")
    }

    pub fn manifest(&self) -> PathBuf {
        self.root.join("manifest.jsonl")
    }

    pub fn episodes(&self) -> PathBuf {
        self.root.join("episodes")
    }

    pub fn audio_name(episode: usize) -> String {
        format!("episodes/{episode:06}.wav")
    }

    pub fn split(&self) -> PathBuf {
        self.root.join("split.json")
    }

    /// An episode's row file, relative to the dataset directory.
    pub fn record_name(episode: usize) -> String {
        format!("episodes/{episode:06}.json")
    }

    pub fn record(&self, episode: usize) -> PathBuf {
        self.root.join(Self::record_name(episode))
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory, synced, then
/// renamed: readers see the old file or the whole new one, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), DatasetError> {
    let tmp = aurl_gym::wav::partial_path(path).ok_or_else(|| invalid(path, "not a file path"))?;
    let result = (|| {
        let mut file = std::fs::File::create(&tmp).map_err(io_error(path))?;
        file.write_all(bytes).map_err(io_error(path))?;
        file.sync_all().map_err(io_error(path))?;
        std::fs::rename(&tmp, path).map_err(io_error(path))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// SHA-256 of a file, hex.
pub fn sha256_file(path: &Path) -> Result<String, DatasetError> {
    let bytes = std::fs::read(path).map_err(io_error(path))?;
    Ok(format!("{:x}", Sha256::digest(&bytes)))
}

pub fn read_metadata(layout: &Layout) -> Result<Metadata, DatasetError> {
    let path = layout.metadata();
    let text = std::fs::read_to_string(&path).map_err(io_error(&path))?;
    let metadata: Metadata = serde_json::from_str(&text)
        .map_err(|e| invalid(&path, format!("not a dataset description: {e}")))?;
    if metadata.format != FORMAT || metadata.version != FORMAT_VERSION {
        return Err(invalid(
            &path,
            format!(
                "format {} version {}, this software reads {FORMAT} version {FORMAT_VERSION}",
                metadata.format, metadata.version
            ),
        ));
    }
    Ok(metadata)
}

pub fn read_record(path: &Path) -> Result<Record, DatasetError> {
    let text = std::fs::read_to_string(path).map_err(io_error(path))?;
    serde_json::from_str(&text).map_err(|e| invalid(path, format!("not a manifest row: {e}")))
}

/// The rows of a complete dataset's manifest, in its order.
pub fn read_manifest(layout: &Layout) -> Result<Vec<Record>, DatasetError> {
    let path = layout.manifest();
    let text = std::fs::read_to_string(&path).map_err(io_error(&path))?;
    text.lines()
        .enumerate()
        .map(|(i, line)| {
            serde_json::from_str(line)
                .map_err(|e| invalid(&path, format!("line {}: not a manifest row: {e}", i + 1)))
        })
        .collect()
}

/// The manifest's text: one JSON object per line, in episode order.
pub fn manifest_text(records: &[Record]) -> String {
    let mut text = String::new();
    for r in records {
        text.push_str(&serde_json::to_string(r).expect("records serialise"));
        text.push('\n');
    }
    text
}

/// The episode ids a (shard of a) collection holds, in order.
pub fn episode_ids(metadata: &Metadata) -> impl Iterator<Item = usize> + '_ {
    let (shard, repeats) = (metadata.shard, metadata.repeats);
    (0..metadata.actions)
        .filter(move |a| shard.holds(*a))
        .flat_map(move |a| (0..repeats).map(move |r| a * repeats + r))
}

/// Readies `layout` for writing the dataset `metadata` describes, or for resuming it: writes
/// the metadata if there is none, else refuses a directory whose metadata differs (naming the
/// fields, the shard included); deletes the temporaries an interrupted write left; returns the
/// episodes that still lack their row file, in order.
pub fn open_for_writing(layout: &Layout, metadata: &Metadata) -> Result<Vec<usize>, DatasetError> {
    std::fs::create_dir_all(layout.episodes()).map_err(io_error(&layout.episodes()))?;
    if layout.metadata().exists() {
        let existing = read_metadata(layout)?;
        let mut fields = existing.differences(metadata);
        if existing.shard != metadata.shard {
            fields.push("shard");
        }
        if !fields.is_empty() {
            return Err(DatasetError::Mismatch {
                dir: layout.root.display().to_string(),
                fields: fields.join(", "),
            });
        }
    } else {
        let text = serde_json::to_string_pretty(metadata).expect("metadata serialises");
        write_atomic(&layout.metadata(), text.as_bytes())?;
    }
    remove_partials(&layout.root)?;
    remove_partials(&layout.episodes())?;
    Ok(episode_ids(metadata)
        .filter(|&e| !layout.record(e).exists())
        .collect())
}

fn remove_partials(dir: &Path) -> Result<(), DatasetError> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for entry in entries {
        let entry = entry.map_err(io_error(dir))?;
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if name.starts_with('.') && name.ends_with(".partial") {
            std::fs::remove_file(entry.path()).map_err(io_error(&entry.path()))?;
        }
    }
    Ok(())
}

/// Once every episode of `metadata` has its row file: writes the manifest from them and
/// returns the rows.
pub fn write_manifest(layout: &Layout, metadata: &Metadata) -> Result<Vec<Record>, DatasetError> {
    let records = episode_ids(metadata)
        .map(|e| read_record(&layout.record(e)))
        .collect::<Result<Vec<_>, _>>()?;
    write_atomic(&layout.manifest(), manifest_text(&records).as_bytes())?;
    Ok(records)
}

/// Writes an episode: its WAV, then its row (with the WAV's checksum) naming it, each
/// atomically, so that the row's presence means the episode is complete.
pub fn write_episode(
    layout: &Layout,
    record: &mut Record,
    audio: &aurl_gym::Audio,
) -> Result<(), DatasetError> {
    record.audio = Layout::audio_name(record.episode);
    let wav = layout.root.join(&record.audio);
    aurl_gym::write_wav(&wav, audio, aurl_gym::WavFormat::Pcm16)?;
    record.sha256 = sha256_file(&wav)?;
    record.duration_s = audio.duration();
    record.peak_dbfs = audio
        .peak_dbfs()
        .into_iter()
        .map(|p| if p.is_finite() { p } else { -200.0 })
        .collect();
    let text = serde_json::to_string(record).expect("records serialise");
    write_atomic(&layout.record(record.episode), text.as_bytes())
}

/// What `verify` found.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Report {
    /// Episodes the metadata says the directory holds.
    pub expected: usize,
    /// Episodes whose row, WAV and checksum are all right.
    pub good: usize,
    /// Each problem, naming its file.
    pub problems: Vec<String>,
}

impl Report {
    pub fn is_ok(&self) -> bool {
        self.problems.is_empty()
    }
}

/// Checks a dataset directory: the metadata; every expected episode's row (ids consistent with
/// its place) and WAV (present, readable, the metadata's rate, channels and length, the row's
/// checksum); the manifest (present, one row per episode in order, equal to the row files);
/// files that belong to no episode. Returns every problem, not just the first; only a missing
/// or unreadable metadata file is an error.
pub fn verify(dir: &Path) -> Result<Report, DatasetError> {
    let layout = Layout::new(dir);
    let metadata = read_metadata(&layout)?;
    let ids: Vec<usize> = episode_ids(&metadata).collect();
    let mut report = Report {
        expected: ids.len(),
        ..Default::default()
    };
    let mut records = Vec::new();
    for &episode in &ids {
        let path = layout.record(episode);
        if !path.exists() {
            report
                .problems
                .push(format!("{}: missing (episode {episode})", path.display()));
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
        let (action_id, repeat) = (episode / metadata.repeats, episode % metadata.repeats);
        if record.episode != episode
            || record.action_id != action_id
            || record.repeat != repeat
            || record.audio != Layout::audio_name(episode)
        {
            report.problems.push(format!(
                "{}: says episode {} (action {}, repeat {}, audio {}); its place is episode {episode} (action {action_id}, repeat {repeat})",
                path.display(),
                record.episode,
                record.action_id,
                record.repeat,
                record.audio
            ));
        }
        if record.action.len() != metadata.action_names.len() {
            report.problems.push(format!(
                "{}: an action of {} values, the task has {}",
                path.display(),
                record.action.len(),
                metadata.action_names.len()
            ));
        }
        let wav = layout.root.join(Layout::audio_name(episode));
        if !wav.exists() {
            report.problems.push(format!(
                "{}: missing, but {} lists it",
                wav.display(),
                path.display()
            ));
        } else {
            match aurl_gym::read_wav(&wav) {
                Err(e) => report.problems.push(e.to_string()),
                Ok(audio) => {
                    if audio.sample_rate != metadata.sample_rate
                        || audio.channels.len() != metadata.microphones.len()
                        || audio.len() != metadata.clip_samples
                    {
                        report.problems.push(format!(
                            "{}: {} Hz, {} channels, {} samples; the dataset is {} Hz, {} channels, {} samples",
                            wav.display(),
                            audio.sample_rate,
                            audio.channels.len(),
                            audio.len(),
                            metadata.sample_rate,
                            metadata.microphones.len(),
                            metadata.clip_samples
                        ));
                    }
                    match sha256_file(&wav) {
                        Ok(sum) if sum != record.sha256 => report.problems.push(format!(
                            "{}: checksum {sum} differs from its row's {}",
                            wav.display(),
                            record.sha256
                        )),
                        Ok(_) => {}
                        Err(e) => report.problems.push(e.to_string()),
                    }
                }
            }
        }
        if report.problems.len() == before {
            report.good += 1;
        }
        records.push(record);
    }
    let by_episode: std::collections::BTreeMap<usize, &Record> =
        records.iter().map(|r| (r.episode, r)).collect();
    let manifest = layout.manifest();
    match std::fs::read_to_string(&manifest) {
        Err(e) => report.problems.push(format!(
            "{}: {e} (the collection is not complete, or the manifest was lost)",
            manifest.display()
        )),
        Ok(text) => {
            let rows: Vec<&str> = text.lines().collect();
            if rows.len() != ids.len() {
                report.problems.push(format!(
                    "{}: {} rows, the dataset has {} episodes",
                    manifest.display(),
                    rows.len(),
                    ids.len()
                ));
            }
            for (line, row) in rows.iter().enumerate() {
                match serde_json::from_str::<Record>(row) {
                    Err(e) => report.problems.push(format!(
                        "{} line {}: not a manifest row: {e}",
                        manifest.display(),
                        line + 1
                    )),
                    Ok(r) => {
                        let wav = layout.root.join(&r.audio);
                        if !wav.exists() {
                            report.problems.push(format!(
                                "{} line {}: episode {} has no audio ({} is missing)",
                                manifest.display(),
                                line + 1,
                                r.episode,
                                wav.display()
                            ));
                        }
                        if by_episode.get(&r.episode) != Some(&&r) {
                            report.problems.push(format!(
                                "{} line {}: episode {} differs from its row file",
                                manifest.display(),
                                line + 1,
                                r.episode
                            ));
                        }
                    }
                }
            }
        }
    }
    // Files that belong to no episode of this dataset.
    let expected: BTreeSet<String> = ids
        .iter()
        .flat_map(|&e| [format!("{e:06}.wav"), format!("{e:06}.json")])
        .collect();
    if let Ok(entries) = std::fs::read_dir(layout.episodes()) {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().to_string();
            if !expected.contains(&name) {
                report.problems.push(format!(
                    "{}: belongs to no episode of this dataset",
                    entry.path().display()
                ));
            }
        }
    }
    Ok(report)
}

/// `split.json`: the split by unique action (all repeats of an action on one side).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Split {
    pub seed: u64,
    pub test_actions: Vec<usize>,
    pub train_actions: Vec<usize>,
    pub test_episodes: Vec<usize>,
    pub train_episodes: Vec<usize>,
}

/// Splits the dataset's unique actions into `test_actions` for testing and the rest for
/// training, shuffled reproducibly from `seed` (FACTS.md: 200 of 1000, seed 42), and saves the
/// split beside the data as `split.json`.
pub fn split(dir: &Path, test_actions: usize, seed: u64) -> Result<Split, DatasetError> {
    use rand::SeedableRng;
    use rand::seq::SliceRandom;
    let layout = Layout::new(dir);
    let metadata = read_metadata(&layout)?;
    let mut actions: Vec<usize> = (0..metadata.actions)
        .filter(|a| metadata.shard.holds(*a))
        .collect();
    if test_actions == 0 || test_actions >= actions.len() {
        return Err(invalid(
            &layout.metadata(),
            format!(
                "{} unique actions cannot give {test_actions} test actions and some to train on",
                actions.len()
            ),
        ));
    }
    actions.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
    let mut test = actions[..test_actions].to_vec();
    let mut train = actions[test_actions..].to_vec();
    test.sort_unstable();
    train.sort_unstable();
    let episodes = |ids: &[usize]| {
        ids.iter()
            .flat_map(|a| (0..metadata.repeats).map(move |r| a * metadata.repeats + r))
            .collect::<Vec<_>>()
    };
    let split = Split {
        seed,
        test_episodes: episodes(&test),
        train_episodes: episodes(&train),
        test_actions: test,
        train_actions: train,
    };
    let text = serde_json::to_string_pretty(&split).expect("splits serialise");
    write_atomic(&layout.split(), text.as_bytes())?;
    Ok(split)
}

/// Joins the shards `sources` of one collection (the same plan, shards K/M for every K) into
/// `dir`: each is verified first, their episodes are copied, and `dir` gets the whole
/// collection's metadata (with `command`) and manifest. Refuses shards of different plans,
/// missing or repeated shards, a damaged shard and a non-empty `dir`.
pub fn merge(sources: &[PathBuf], dir: &Path, command: &str) -> Result<Report, DatasetError> {
    let first = sources
        .first()
        .ok_or_else(|| invalid(dir, "no shards to merge"))?;
    let base = read_metadata(&Layout::new(first))?;
    let count = base.shard.count;
    let mut seen = vec![None; count];
    for source in sources {
        let layout = Layout::new(source);
        let metadata = read_metadata(&layout)?;
        let differences = metadata.differences(&base);
        if !differences.is_empty() || metadata.shard.count != count {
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
        if let Some(other) = seen[metadata.shard.index].replace(source.clone()) {
            return Err(invalid(
                source,
                format!(
                    "shard {}/{count} again (also {})",
                    metadata.shard.index,
                    other.display()
                ),
            ));
        }
        let report = verify(source)?;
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
    if out.root.exists()
        && std::fs::read_dir(&out.root)
            .map_err(io_error(&out.root))?
            .next()
            .is_some()
    {
        return Err(invalid(dir, "is not empty; merge into a new directory"));
    }
    std::fs::create_dir_all(out.episodes()).map_err(io_error(&out.episodes()))?;
    let metadata = Metadata {
        shard: Shard::WHOLE,
        command: command.to_string(),
        ..base
    };
    let mut records = Vec::new();
    for source in seen.into_iter().flatten() {
        let layout = Layout::new(&source);
        let shard_meta = read_metadata(&layout)?;
        for episode in episode_ids(&shard_meta) {
            for name in [Layout::audio_name(episode), Layout::record_name(episode)] {
                let bytes =
                    std::fs::read(source.join(&name)).map_err(io_error(&source.join(&name)))?;
                write_atomic(&out.root.join(&name), &bytes)?;
            }
            records.push(read_record(&layout.record(episode))?);
        }
    }
    records.sort_by_key(|r| r.episode);
    let text = serde_json::to_string_pretty(&metadata).expect("metadata serialises");
    write_atomic(&out.metadata(), text.as_bytes())?;
    write_atomic(&out.manifest(), manifest_text(&records).as_bytes())?;
    verify(dir)
}
