//! The dataset on disk: plain files that Python reads with standard packages.
//!
//! ```text
//! DIR/dataset.json            metadata (task, backend and its settings, sample rate,
//!                             microphones, seeds, counts, software version, command)
//! DIR/episodes/000123.wav     one WAV per episode: 16-bit PCM, 44.1 kHz, channels = microphones
//! DIR/episodes/000123.frame-0.png ...  its frames, where the collection films them
//!                             (`aurl collect --frames N`), written before its WAV
//! DIR/episodes/000123.json    that episode's manifest row, written after its WAV
//! DIR/manifest.jsonl          every row, in episode order (written once all are present)
//! DIR/split.json              the train/test split by unique action (`aurl dataset split`)
//! DIR/.aurl-lock              the lock that admits one writer at a time ([`lock`])
//! ```
//!
//! An episode is part of the dataset once its row file exists: the WAV is written first, each
//! file to a temporary name unique to the writing process and renamed into place, so a kill at
//! any moment leaves complete episodes and at most stray temporaries (`.*.partial`), which a
//! resume deletes. The row's checksum is taken from the bytes written, never re-read. Nothing
//! in the files depends on when or in which order episodes ran, so a resumed collection ends
//! with the same bytes as an uninterrupted one.
//!
//! Everything read back is validated as it is parsed: counts within [`limits`], a shard index
//! below its count, an audio path that is the episode's own file inside the directory. A
//! damaged or edited file is an error that names the file and the field, never a panic, a hang
//! or an allocation sized by the file.

pub mod durable;
mod frames;
pub mod limits;
pub mod lock;
mod merge;
mod split;
mod verify;

pub use durable::{Durability, Flusher};
pub use frames::{
    FrameFile, FrameSpec, MAX_FRAMES_PER_EPISODE, decode_png, encode_png, read_frames, write_frames,
};
pub use lock::DatasetLock;
pub use merge::merge;
pub use split::{Split, read_split, split};
pub(crate) use verify::verify_locked;
pub use verify::{Report, verify};

use aurl_gym::ContactSummary;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The format's name and version in `dataset.json`.
pub const FORMAT: &str = "aurl-dataset";
pub const FORMAT_VERSION: u32 = 1;

/// Whether `name` can name a backend (`RobotBackend::name`): lowercase letters, digits and
/// dashes, at most 32. Any engine's datasets verify, the simulators' ("mujoco", "rapier"),
/// the robot's ("ur10-rtde"), imported recordings' and a user's own engine's; a name outside
/// this form is damage to the metadata.
pub fn is_backend_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 32
        && name
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-')
}
/// The backend name of a dataset imported from the AuRL recordings.
pub const IMPORTED_BACKEND: &str = "aurl-recordings";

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
    Mismatch { dir: PathBuf, fields: String },
    #[error("{dir} is in use: {holder}")]
    Locked { dir: PathBuf, holder: String },
    #[error(transparent)]
    Wav(#[from] aurl_gym::WavError),
}

impl DatasetError {
    /// Whether another process holds the directory's lock.
    pub fn is_locked(&self) -> bool {
        matches!(self, DatasetError::Locked { .. })
    }
}

pub(crate) fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |error| DatasetError::Io {
        path: path.to_path_buf(),
        error,
    }
}

pub(crate) fn invalid(path: &Path, reason: impl Into<String>) -> DatasetError {
    DatasetError::Invalid {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// Which part of a collection a directory holds: the unique actions whose id is `index`
/// modulo `count` (all repeats of an action stay together). Only valid shards exist: `count`
/// is at least 1 and `index` below it, however the value was made or parsed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "ShardFields")]
pub struct Shard {
    index: usize,
    count: usize,
}

#[derive(Deserialize)]
struct ShardFields {
    index: usize,
    count: usize,
}

impl TryFrom<ShardFields> for Shard {
    type Error = String;

    fn try_from(f: ShardFields) -> Result<Self, String> {
        Shard::new(f.index, f.count)
    }
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    pub fn new(index: usize, count: usize) -> Result<Self, String> {
        if count == 0 || index >= count {
            return Err(format!(
                "shard {index}/{count}: the index must be below the count, and the count at least 1"
            ));
        }
        Ok(Shard { index, count })
    }

    pub fn index(&self) -> usize {
        self.index
    }

    pub fn count(&self) -> usize {
        self.count
    }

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
        Shard::new(parse(k)?, parse(m)?).map_err(|e| format!("shard {s:?}: {e}"))
    }
}

/// Serde for a type that checks itself as it is parsed: its derived impls (`remote = "Self"`
/// makes them inherent functions) wrapped so that deserializing runs its `check()`.
macro_rules! checked_serde {
    ($t:ty) => {
        impl Serialize for $t {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                <$t>::serialize(self, s)
            }
        }

        impl<'de> Deserialize<'de> for $t {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let value = <$t>::deserialize(d)?;
                value.check().map_err(serde::de::Error::custom)?;
                Ok(value)
            }
        }
    };
}

/// `dataset.json`. Parsing checks every count against [`limits`] and the task against the
/// known tasks, so that a reader can plan from it without further checks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(remote = "Self")]
pub struct Metadata {
    pub format: String,
    pub version: u32,
    /// The task's name (`aurl tasks`).
    pub task: String,
    pub action_names: Vec<String>,
    /// The backend's name ([`is_backend_name`]) and what it says about its settings (for the
    /// simulator: MuJoCo's version, physics, timing jitter and the sound model's parameters
    /// with their hash).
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
    /// The parameters drawn per episode (`aurl collect --randomize`), whose draws each row
    /// holds; absent for a collection at the defaults.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variation: Option<aurl_gym::Variation>,
    /// The frames each episode stores (`aurl collect --frames N`); absent where none are.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames: Option<FrameSpec>,
}

checked_serde!(Metadata);

impl Metadata {
    /// The checks every parsed metadata passes (a freshly planned one too, before it is
    /// written): each names the field.
    pub fn check(&self) -> Result<(), String> {
        use limits::*;
        if self.format != FORMAT || self.version != FORMAT_VERSION {
            return Err(format!(
                "format {} version {}, this software reads {FORMAT} version {FORMAT_VERSION}",
                self.format, self.version
            ));
        }
        let spec = self.spec()?;
        if self.action_names != spec.action_space.names {
            return Err(format!(
                "action_names {:?}: the task {} has {:?}",
                self.action_names, spec.name, spec.action_space.names
            ));
        }
        check_plan(
            self.actions,
            self.repeats,
            self.shard.count,
            ["actions", "repeats"],
        )?;
        within("microphones", self.microphones.len(), 1, MAX_CHANNELS)?;
        within(
            "sample_rate",
            self.sample_rate as usize,
            MIN_SAMPLE_RATE as usize,
            MAX_SAMPLE_RATE as usize,
        )?;
        within("clip_samples", self.clip_samples, 1, MAX_CLIP_SAMPLES)?;
        if let Some(variation) = &self.variation {
            variation
                .check()
                .map_err(|(parameter, why)| format!("variation: {parameter}: {why}"))?;
        }
        if let Some(frames) = &self.frames {
            frames.check()?;
        }
        Ok(())
    }

    /// Episode `episode`'s action id and repeat.
    pub fn place(&self, episode: usize) -> (usize, usize) {
        (episode / self.repeats, episode % self.repeats)
    }

    /// The unique actions this directory holds (its shard's), in order.
    pub fn held_actions(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.actions).filter(|a| self.shard.holds(*a))
    }

    /// The episodes of action `action_id`, in order.
    pub fn episodes_of(&self, action_id: usize) -> impl Iterator<Item = usize> + use<> {
        let repeats = self.repeats;
        (0..repeats).map(move |r| action_id * repeats + r)
    }

    /// The task the dataset is of.
    pub fn spec(&self) -> Result<aurl_gym::TaskSpec, String> {
        self.task
            .parse::<aurl_gym::TaskId>()
            .map(aurl_gym::TaskId::spec)
            .map_err(|e| format!("task: {e}"))
    }

    /// The fields that must agree for a directory to be resumed or merged: all but the shard
    /// (which resume and merge check their own ways) and the command.
    pub fn differences(&self, other: &Metadata) -> Vec<&'static str> {
        let mut d = Vec::new();
        let checks: [(&'static str, bool); 14] = [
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
            ("variation", self.variation == other.variation),
            ("frames", self.frames == other.frames),
        ];
        for (name, same) in checks {
            if !same {
                d.push(name);
            }
        }
        d
    }

    /// The size in bytes of every episode's WAV (16-bit PCM, as [`write_episode`] writes it).
    pub fn wav_bytes(&self) -> u64 {
        aurl_gym::wav_file_bytes(
            self.microphones.len(),
            self.clip_samples,
            aurl_gym::WavFormat::Pcm16,
        )
    }

    /// Whether `audio` has this dataset's rate, channels and length, or what it has instead.
    pub fn check_audio(&self, audio: &aurl_gym::Audio) -> Result<(), String> {
        if audio.sample_rate != self.sample_rate
            || audio.channels.len() != self.microphones.len()
            || audio.len() != self.clip_samples
        {
            return Err(format!(
                "{} Hz, {} channels, {} samples; the dataset is {} Hz, {} channels, {} samples",
                audio.sample_rate,
                audio.channels.len(),
                audio.len(),
                self.sample_rate,
                self.microphones.len(),
                self.clip_samples
            ));
        }
        Ok(())
    }
}

/// One episode's row of the manifest. Parsing checks that its values are in range and that
/// its audio is its own episode's file (`episodes/NNNNNN.wav`), so no row can point a reader
/// outside the dataset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(remote = "Self")]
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
    /// Earlier versions wrote it as text; such rows read as [`aurl_gym::Fault::Controller`].
    #[serde(default, deserialize_with = "aurl_gym::ur::deserialize_optional_fault")]
    pub fault: Option<aurl_gym::Fault>,
    /// Peak level per microphone, dB re full scale (-200 for digital silence: JSON has no
    /// infinity).
    pub peak_dbfs: Vec<f64>,
    pub contacts: Option<ContactSummary>,
    /// Where an imported episode came from; absent for collected ones.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<Source>,
    /// The episode's draws of the collection's variation (its factors and offsets, by
    /// parameter); absent at the defaults.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variation: Option<aurl_gym::Draws>,
    /// The episode's frames, in time order, where the dataset stores them; absent where not.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub frames: Vec<FrameFile>,
}

checked_serde!(Record);

impl Record {
    /// The checks every parsed row passes; those that need the metadata (ids against the
    /// layout, the action against the task) are [`verify`]'s.
    pub fn check(&self) -> Result<(), String> {
        use limits::*;
        within("episode", self.episode, 0, MAX_EPISODES - 1)?;
        within("action_id", self.action_id, 0, MAX_ACTIONS - 1)?;
        within("repeat", self.repeat, 0, MAX_REPEATS - 1)?;
        within("action", self.action.len(), 1, MAX_ACTION_DIMS)?;
        within("peak_dbfs", self.peak_dbfs.len(), 0, MAX_CHANNELS)?;
        if let Some(draws) = &self.variation {
            within(
                "variation",
                draws.len(),
                1,
                aurl_gym::variation::MAX_PARAMETERS,
            )?;
        }
        if self.audio != Layout::audio_name(self.episode) {
            return Err(format!(
                "audio {:?}: episode {}'s audio is {}",
                self.audio,
                self.episode,
                Layout::audio_name(self.episode)
            ));
        }
        if !is_sha256_hex(&self.sha256) {
            return Err(format!(
                "sha256 {:?} is not a SHA-256 in lowercase hex",
                self.sha256
            ));
        }
        within("frames", self.frames.len(), 0, MAX_FRAMES_PER_EPISODE)?;
        for (k, frame) in self.frames.iter().enumerate() {
            let own = Layout::frame_name(self.episode, k);
            if frame.file != own {
                return Err(format!(
                    "frames[{k}] {:?}: episode {}'s frame {k} is {own}",
                    frame.file, self.episode
                ));
            }
            if !is_sha256_hex(&frame.sha256) {
                return Err(format!(
                    "frames[{k}].sha256 {:?} is not a SHA-256 in lowercase hex",
                    frame.sha256
                ));
            }
        }
        if !(self.duration_s.is_finite() && self.duration_s >= 0.0) {
            return Err(format!("duration_s {} is not a duration", self.duration_s));
        }
        if let Some(source) = &self.source {
            within("source.channels", source.channels, 1, u16::MAX as usize)?;
        }
        Ok(())
    }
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

    pub fn audio(&self, episode: usize) -> PathBuf {
        self.root.join(Self::audio_name(episode))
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

/// Writes `bytes` to `path` atomically ([`aurl_gym::write_atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), DatasetError> {
    aurl_gym::write_atomic(path, bytes).map_err(io_error(path))
}

/// Whether `text` is a SHA-256 as rows write it: 64 lowercase hex digits.
fn is_sha256_hex(text: &str) -> bool {
    text.len() == 64
        && text
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}

/// SHA-256 of some bytes, hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    format!("{:x}", Sha256::digest(bytes))
}

/// Reads a text file of at most `max_bytes`, so that a file grown by accident or malice is an
/// error, not an allocation of its size.
pub(crate) fn read_text(path: &Path, max_bytes: u64) -> Result<String, DatasetError> {
    let size = std::fs::metadata(path).map_err(io_error(path))?.len();
    if size > max_bytes {
        return Err(invalid(
            path,
            format!("{size} bytes, more than the {max_bytes} such a file can need"),
        ));
    }
    let bytes = std::fs::read(path).map_err(io_error(path))?;
    String::from_utf8(bytes).map_err(|e| invalid(path, format!("not UTF-8 text: {e}")))
}

pub fn read_metadata(layout: &Layout) -> Result<Metadata, DatasetError> {
    let path = layout.metadata();
    parse_metadata(&path, &read_text(&path, limits::MAX_METADATA_BYTES)?)
}

/// Parses the text of `dataset.json` read from `path`.
pub(crate) fn parse_metadata(path: &Path, text: &str) -> Result<Metadata, DatasetError> {
    serde_json::from_str(text).map_err(|e| invalid(path, format!("not a dataset description: {e}")))
}

pub fn read_record(path: &Path) -> Result<Record, DatasetError> {
    let text = read_text(path, limits::MAX_ROW_BYTES)?;
    serde_json::from_str(&text).map_err(|e| invalid(path, format!("not a manifest row: {e}")))
}

/// The text of a complete dataset's manifest, bounded by the size the dataset `metadata`
/// describes can have.
pub(crate) fn read_manifest_text(
    layout: &Layout,
    metadata: &Metadata,
) -> Result<String, DatasetError> {
    read_text(
        &layout.manifest(),
        limits::max_manifest_bytes(episode_ids(metadata).count()),
    )
}

/// The rows of a complete dataset's manifest, in its order (each row checked as it is parsed;
/// the order and count against the metadata are [`verify`]'s).
pub fn read_manifest(layout: &Layout, metadata: &Metadata) -> Result<Vec<Record>, DatasetError> {
    parse_manifest(&read_manifest_text(layout, metadata)?)
        .map_err(|reason| invalid(&layout.manifest(), reason))
}

/// Parses a manifest's text: one row per line.
pub fn parse_manifest(text: &str) -> Result<Vec<Record>, String> {
    text.lines()
        .enumerate()
        .map(|(i, line)| {
            serde_json::from_str(line)
                .map_err(|e| format!("line {}: not a manifest row: {e}", i + 1))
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
    metadata
        .held_actions()
        .flat_map(|a| metadata.episodes_of(a))
}

/// The bytes of episode `record`'s WAV, if the file is there, of the dataset's size and with
/// the row's checksum; else what is wrong (without the path). The size is checked before
/// anything is read, so a file grown by accident is never read whole.
pub fn read_episode_wav(
    layout: &Layout,
    metadata: &Metadata,
    record: &Record,
) -> Result<Vec<u8>, String> {
    let wav = layout.audio(record.episode);
    let size = match std::fs::metadata(&wav) {
        Ok(m) => m.len(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err("missing".into()),
        Err(e) => return Err(e.to_string()),
    };
    if size != metadata.wav_bytes() {
        return Err(format!(
            "{size} bytes, where an episode's WAV of this dataset has {} (cut short or replaced?)",
            metadata.wav_bytes()
        ));
    }
    let bytes = std::fs::read(&wav).map_err(|e| e.to_string())?;
    let sum = sha256_hex(&bytes);
    if sum != record.sha256 {
        return Err(format!(
            "checksum {sum} differs from its row's {}",
            record.sha256
        ));
    }
    Ok(bytes)
}

/// What an episode of a plan must be: its action, and its seed (`None` for a recording no seed
/// made).
#[derive(Clone, Debug, PartialEq)]
pub struct Planned {
    pub action: Vec<f64>,
    pub seed: Option<u64>,
}

/// Where a writer stands in a directory: the episodes still to write, in order, and the ones
/// that were there but damaged and will be written again, each with why.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Resume {
    pub todo: Vec<usize>,
    pub redone: Vec<String>,
}

/// Readies `layout` for writing the dataset `metadata` describes, or for resuming it; the
/// caller holds the directory's [`DatasetLock`]. Refuses a directory whose metadata differs
/// (naming the fields, the shard included) and one holding a row that is not the plan's
/// episode (another task's or seed's, which must not be adopted); an episode whose row is
/// unreadable (a partial write) or whose WAV or a frame is missing or not what its row says
/// is written again. Then writes the metadata if there is none and deletes the temporaries an
/// interrupted write left. `planned(episode)` is what each episode must be.
pub fn open_for_writing(
    layout: &Layout,
    metadata: &Metadata,
    planned: &dyn Fn(usize) -> Planned,
) -> Result<Resume, DatasetError> {
    metadata
        .check()
        .map_err(|reason| invalid(&layout.metadata(), reason))?;
    let existing = layout.metadata().exists();
    if existing {
        let on_disk = read_metadata(layout)?;
        let mut fields = on_disk.differences(metadata);
        if on_disk.shard != metadata.shard {
            fields.push("shard");
        }
        if !fields.is_empty() {
            return Err(DatasetError::Mismatch {
                dir: layout.root.clone(),
                fields: fields.join(", "),
            });
        }
    }
    let mut resume = Resume::default();
    for episode in episode_ids(metadata) {
        let row = layout.record(episode);
        if !row.exists() {
            resume.todo.push(episode);
            continue;
        }
        let text = read_text(&row, limits::MAX_ROW_BYTES)?;
        let redo = match serde_json::from_str::<Record>(&text) {
            // Cut short or garbled: what a full disk or an older version's interrupted write
            // leaves. A row that parses as JSON but is not a valid row is not ours to delete.
            Err(e) if e.is_eof() || e.is_syntax() => Some(format!(
                "{}: not a whole row ({e}), a partial write",
                row.display()
            )),
            Err(e) => {
                return Err(invalid(
                    &row,
                    format!(
                        "not a manifest row of this software ({e}); move it away or use another directory"
                    ),
                ));
            }
            Ok(record) => {
                let plan = planned(episode);
                if record.episode != episode
                    || (record.action_id, record.repeat) != metadata.place(episode)
                    || !same_action(&record.action, &plan.action)
                    || record.seed != plan.seed
                {
                    return Err(invalid(
                        &row,
                        format!(
                            "episode {} (action {:?}, seed {:?}) is not this plan's episode {episode} (action {:?}, seed {:?}): another task's or seed's episodes are in this directory; move them away or use another directory",
                            record.episode, record.action, record.seed, plan.action, plan.seed
                        ),
                    ));
                }
                read_episode_wav(layout, metadata, &record)
                    .map_err(|why| format!("{}: {why}", layout.audio(episode).display()))
                    .and_then(|_| {
                        frames::check_frames_present(layout, metadata.frames.as_ref(), &record)
                    })
                    .err()
            }
        };
        if let Some(why) = redo {
            tracing::warn!("{why}: writing episode {episode} again");
            std::fs::remove_file(&row).map_err(io_error(&row))?;
            resume.redone.push(why);
            resume.todo.push(episode);
        }
    }
    // The metadata first: a directory killed right after holds a resumable plan, not a
    // nameless folder of episodes.
    std::fs::create_dir_all(&layout.root).map_err(io_error(&layout.root))?;
    if !existing {
        let text = serde_json::to_string_pretty(metadata).expect("metadata serialises");
        write_atomic(&layout.metadata(), text.as_bytes())?;
    }
    std::fs::create_dir_all(layout.episodes()).map_err(io_error(&layout.episodes()))?;
    remove_partials(&layout.root)?;
    remove_partials(&layout.episodes())?;
    Ok(resume)
}

/// Actions compared bit for bit (a repeat is the same action, not a near one).
pub(crate) fn same_action(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// Deletes the temporaries an interrupted write left in `dir` (the caller holds the lock).
pub(crate) fn remove_partials(dir: &Path) -> Result<(), DatasetError> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for entry in entries {
        let entry = entry.map_err(io_error(dir))?;
        if aurl_gym::wav::is_partial_name(&entry.file_name().to_string_lossy()) {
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

/// Writes an episode: its WAV, then its row (with the checksum of the bytes written) naming
/// it, each atomically, so that the row's presence means the episode is complete; synced as
/// `durability` says ([`durable`]).
pub fn write_episode(
    layout: &Layout,
    record: &mut Record,
    audio: &aurl_gym::Audio,
    durability: Durability,
) -> Result<(), DatasetError> {
    record.audio = Layout::audio_name(record.episode);
    let wav = layout.audio(record.episode);
    let bytes = aurl_gym::encode_wav(audio, aurl_gym::WavFormat::Pcm16)
        .map_err(|reason| invalid(&wav, reason))?;
    durable::write_durably(&wav, &bytes, durability)?;
    record.sha256 = sha256_hex(&bytes);
    record.duration_s = audio.duration();
    record.peak_dbfs = audio
        .peak_dbfs()
        .into_iter()
        .map(|p| if p.is_finite() { p } else { -200.0 })
        .collect();
    write_row(layout, record, durability)
}

/// Writes an episode's row file atomically.
pub(crate) fn write_row(
    layout: &Layout,
    record: &Record,
    durability: Durability,
) -> Result<(), DatasetError> {
    let text = serde_json::to_string(record).expect("records serialise");
    durable::write_durably(&layout.record(record.episode), text.as_bytes(), durability)
}
