//! Imports the public AuRL dataset into this project's dataset format, so that the real
//! recordings train and evaluate through the same pipeline as simulated ones.
//!
//! The AuRL layout is a directory per task holding one folder per sample (named by time and
//! the collector's git hash), each with `audio-clip.wav` (16-bit PCM at 44.1 kHz, as many
//! channels as the sound card recorded) and `params.pt` (the action, a 1-D tensor saved with
//! `torch.save`, in the authors' order), beside files this importer ignores (`video.mp4`).
//! The layout does not say which task it is, so the caller does.
//!
//! As the reference code does, samples are taken in the sorted order of their folder names,
//! repeats are the samples whose action tensors are exactly equal, and each recording keeps
//! its first `microphones` channels. Unlike it, nothing is dropped silently:
//! - every folder is checked before anything is written, and a damaged one (a missing or
//!   unreadable file, an action of the wrong length or outside the task's space, a recording
//!   at another rate or with too few channels) is an error naming it, or is skipped and listed
//!   in the metadata with `skip_damaged`;
//! - the dataset format has a fixed number of repeats per action: actions recorded more often
//!   keep their first `repeats` samples and those recorded less often are left out, both
//!   listed in the metadata;
//! - every clip is zero-padded (or cut) to one length, by default the longest recording's, and
//!   each episode's row names its source folder and the recording's true length.
//!
//! An import is resumable like a collection: rerunning the same command continues it.

use crate::dataset::{
    DatasetError, DatasetLock, Durability, FORMAT, FORMAT_VERSION, IMPORTED_BACKEND, Layout,
    Metadata, Planned, Record, Shard, Source, episode_ids, limits, open_for_writing, write_episode,
    write_manifest,
};
use crate::torchfile::{DType, read_tensor};
use crate::workers::for_each_parallel;
use aurl_gym::{SAMPLE_RATE, TaskSpec, WavFormat, probe_wav, read_wav};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use thiserror::Error;

/// The files of one AuRL sample.
pub const AUDIO_FILE: &str = "audio-clip.wav";
pub const PARAMS_FILE: &str = "params.pt";

#[derive(Debug, Error)]
pub enum ImportError {
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error("{0}")]
    Source(String),
    #[error(
        "{source_dir}: {count} damaged samples (nothing was written; --skip-damaged leaves them out):\n{list}"
    )]
    Damaged {
        source_dir: PathBuf,
        count: usize,
        list: String,
    },
}

/// How to import.
#[derive(Clone, Debug)]
pub struct ImportOptions {
    pub spec: TaskSpec,
    /// Repeats per unique action; by default the most common count in the source.
    pub repeats: Option<usize>,
    /// Samples per clip; by default the longest recording's.
    pub clip_samples: Option<usize>,
    /// Leave damaged samples out (listed in the metadata) instead of refusing the import.
    pub skip_damaged: bool,
    /// Parallel file copies.
    pub jobs: usize,
    /// The command line, for the metadata.
    pub command: String,
}

/// A sample folder left out, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Skipped {
    pub folder: String,
    pub reason: String,
}

/// What an import did.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportSummary {
    /// Sample folders in the source.
    pub folders: usize,
    pub actions: usize,
    pub repeats: usize,
    /// Episodes of the dataset, already there when the run started, and written by it.
    pub episodes: usize,
    pub resumed: usize,
    pub imported: usize,
    /// Damaged samples left out (with `skip_damaged`).
    pub damaged: Vec<Skipped>,
    /// Samples beyond `repeats` of their action, and samples of actions with fewer.
    pub surplus: Vec<String>,
    pub incomplete: Vec<String>,
    /// Recordings padded and cut to the clip length.
    pub padded: usize,
    pub cut: usize,
    /// Episodes that were there but damaged (a partial row, a missing or changed WAV) and
    /// were imported again, each with why.
    pub redone: Vec<String>,
}

/// One good sample of the source.
#[derive(Clone, Debug)]
struct Sample {
    folder: String,
    action: Vec<f64>,
    dtype: DType,
    frames: usize,
    channels: usize,
    format: WavFormat,
}

/// Checks one sample folder without reading its audio.
fn scan_sample(dir: &Path, folder: &str, spec: &TaskSpec) -> Result<Sample, String> {
    let path = dir.join(folder);
    let params = path.join(PARAMS_FILE);
    let wav = path.join(AUDIO_FILE);
    for file in [&params, &wav] {
        if !file.is_file() {
            return Err(format!(
                "{} is missing",
                file.file_name().expect("a file name").to_string_lossy()
            ));
        }
    }
    let tensor = read_tensor(&params).map_err(|e| format!("{PARAMS_FILE}: {}", e.reason))?;
    if tensor.shape.len() != 1 {
        return Err(format!(
            "{PARAMS_FILE}: a tensor of shape {:?}; an action is 1-D",
            tensor.shape
        ));
    }
    spec.check_action(&tensor.values).map_err(|e| {
        format!(
            "{PARAMS_FILE}: {e} (the {} action is {}; is this the right --task?)",
            spec.name,
            spec.action_space.names.join(", ")
        )
    })?;
    let info = probe_wav(&wav).map_err(|e| match e {
        aurl_gym::WavError::Invalid { reason, .. } => format!("{AUDIO_FILE}: {reason}"),
        aurl_gym::WavError::Io { error, .. } => format!("{AUDIO_FILE}: {error}"),
    })?;
    if info.sample_rate != SAMPLE_RATE {
        return Err(format!(
            "{AUDIO_FILE}: recorded at {} Hz; the dataset is at {SAMPLE_RATE} Hz",
            info.sample_rate
        ));
    }
    if info.channels < spec.channels() {
        return Err(format!(
            "{AUDIO_FILE}: {} channels, the task has {} microphones",
            info.channels,
            spec.channels()
        ));
    }
    if info.frames == 0 {
        return Err(format!("{AUDIO_FILE}: no samples"));
    }
    if info.frames > limits::MAX_CLIP_SAMPLES {
        return Err(format!(
            "{AUDIO_FILE}: {} samples per channel, more than the {} a clip may have",
            info.frames,
            limits::MAX_CLIP_SAMPLES
        ));
    }
    Ok(Sample {
        folder: folder.to_string(),
        action: tensor.values,
        dtype: tensor.dtype,
        frames: info.frames,
        channels: info.channels,
        format: info.format,
    })
}

/// The sample folders of `src` in sorted order, and the entries that are not sample folders
/// (plain files; hidden entries are ignored).
fn list_folders(src: &Path) -> Result<(Vec<String>, Vec<Skipped>), ImportError> {
    let entries = std::fs::read_dir(src)
        .map_err(|e| ImportError::Source(format!("{}: {e}", src.display())))?;
    let (mut folders, mut others) = (Vec::new(), Vec::new());
    for entry in entries {
        let entry = entry.map_err(|e| ImportError::Source(format!("{}: {e}", src.display())))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') {
            continue;
        }
        if entry.path().is_dir() {
            folders.push(name);
        } else {
            others.push(Skipped {
                folder: name,
                reason: "not a sample folder".into(),
            });
        }
    }
    folders.sort();
    Ok((folders, others))
}

/// The plan of an import: which samples make which episodes.
struct Plan {
    /// Per unique action (in order of first appearance), its samples (in folder order).
    actions: Vec<Vec<Sample>>,
    repeats: usize,
    clip_samples: usize,
    metadata: Metadata,
    summary: ImportSummary,
}

fn plan(src: &Path, options: &ImportOptions) -> Result<Plan, ImportError> {
    let spec = &options.spec;
    let (folders, not_samples) = list_folders(src)?;
    if folders.is_empty() {
        return Err(ImportError::Source(format!(
            "{}: no sample folders (each holding {AUDIO_FILE} and {PARAMS_FILE})",
            src.display()
        )));
    }
    let mut samples = Vec::with_capacity(folders.len());
    let mut damaged = Vec::new();
    for folder in &folders {
        match scan_sample(src, folder, spec) {
            Ok(s) => samples.push(s),
            Err(reason) => damaged.push(Skipped {
                folder: folder.clone(),
                reason,
            }),
        }
    }
    if !damaged.is_empty() && !options.skip_damaged {
        return Err(ImportError::Damaged {
            source_dir: src.to_path_buf(),
            count: damaged.len(),
            list: damaged
                .iter()
                .map(|d| format!("  {}: {}", d.folder, d.reason))
                .collect::<Vec<_>>()
                .join("\n"),
        });
    }
    if samples.is_empty() {
        return Err(ImportError::Source(format!(
            "{}: every sample folder is damaged",
            src.display()
        )));
    }

    // Repeats: the samples whose action tensors are equal bit for bit.
    let mut index: BTreeMap<Vec<u64>, usize> = BTreeMap::new();
    let mut groups: Vec<Vec<Sample>> = Vec::new();
    for s in samples {
        let key: Vec<u64> = s.action.iter().map(|v| v.to_bits()).collect();
        let next = groups.len();
        let g = *index.entry(key).or_insert(next);
        if g == groups.len() {
            groups.push(Vec::new());
        }
        groups[g].push(s);
    }
    let repeats = match options.repeats {
        Some(r) => {
            limits::within("--repeats", r, 1, limits::MAX_REPEATS).map_err(ImportError::Source)?;
            r
        }
        None => {
            // The most common count, the larger on a tie.
            let mut counts: BTreeMap<usize, usize> = BTreeMap::new();
            for g in &groups {
                *counts.entry(g.len()).or_default() += 1;
            }
            counts
                .iter()
                .max_by_key(|&(len, n)| (*n, *len))
                .map(|(len, _)| *len)
                .expect("at least one group")
        }
    };
    let (mut surplus, mut incomplete) = (Vec::new(), Vec::new());
    let mut actions = Vec::new();
    for mut g in groups {
        if g.len() < repeats {
            incomplete.extend(g.into_iter().map(|s| s.folder));
            continue;
        }
        surplus.extend(g.drain(repeats..).map(|s| s.folder));
        actions.push(g);
    }
    if actions.is_empty() {
        return Err(ImportError::Source(format!(
            "{}: no action was recorded {repeats} times",
            src.display()
        )));
    }
    let kept = || actions.iter().flatten();
    let longest = kept().map(|s| s.frames).max().expect("at least one sample");
    let clip_samples = match options.clip_samples {
        Some(n) => {
            limits::within("--clip-samples", n, 1, limits::MAX_CLIP_SAMPLES)
                .map_err(ImportError::Source)?;
            n
        }
        None => longest,
    };
    let distinct = |f: &dyn Fn(&Sample) -> String| -> Vec<String> {
        kept().map(f).collect::<BTreeSet<_>>().into_iter().collect()
    };
    let source = std::fs::canonicalize(src).unwrap_or_else(|_| src.to_path_buf());
    let mut skipped = not_samples;
    skipped.extend(damaged.iter().cloned());
    let backend_settings = serde_json::json!({
        "source": source.display().to_string(),
        "layout": format!("AuRL: a folder per sample with {AUDIO_FILE} and {PARAMS_FILE}"),
        "folders": folders.len(),
        "params_dtypes": distinct(&|s| format!("{:?}", s.dtype).to_lowercase()),
        "source_channels": distinct(&|s| s.channels.to_string()),
        "source_formats": distinct(&|s| format!("{:?}", s.format).to_lowercase()),
        // The first this many channels of each recording are the microphones.
        "channels_kept": spec.channels(),
        "recorded_samples": {
            "min": kept().map(|s| s.frames).min(),
            "max": longest,
        },
        "skipped": skipped,
        "surplus_repeats": surplus,
        "incomplete_actions": incomplete,
    });
    let metadata = Metadata {
        format: FORMAT.into(),
        version: FORMAT_VERSION,
        task: spec.name.into(),
        action_names: spec.action_space.names.clone(),
        backend: IMPORTED_BACKEND.into(),
        backend_settings,
        sample_rate: SAMPLE_RATE,
        microphones: spec.microphones.iter().map(|m| m.to_string()).collect(),
        clip_samples,
        actions: actions.len(),
        repeats,
        seed: None,
        shard: Shard::WHOLE,
        software: format!("aurl {}", env!("CARGO_PKG_VERSION")),
        command: options.command.clone(),
        variation: None,
        frames: None,
    };
    let summary = ImportSummary {
        folders: folders.len(),
        actions: actions.len(),
        repeats,
        episodes: actions.len() * repeats,
        resumed: 0,
        imported: 0,
        damaged,
        surplus,
        incomplete,
        padded: kept().filter(|s| s.frames < clip_samples).count(),
        cut: kept().filter(|s| s.frames > clip_samples).count(),
        redone: Vec::new(),
    };
    Ok(Plan {
        actions,
        repeats,
        clip_samples,
        metadata,
        summary,
    })
}

/// Imports the AuRL-layout directory `src` into the dataset directory `dir` (new, or an
/// interrupted import of the same source with the same options). `progress(done, total)` is
/// called after every episode.
pub fn import_aurl(
    src: &Path,
    dir: &Path,
    options: &ImportOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<ImportSummary, ImportError> {
    limits::within("--jobs", options.jobs, 1, limits::MAX_JOBS).map_err(ImportError::Source)?;
    refuse_overlap(src, dir)?;
    // The plan only reads the source: a refused import writes nothing, not even the lock.
    let Plan {
        actions,
        repeats,
        clip_samples,
        metadata,
        mut summary,
    } = plan(src, options)?;
    let _lock = DatasetLock::exclusive(dir, &options.command)?;
    let layout = Layout::new(dir);
    let planned = |episode: usize| Planned {
        action: actions[episode / repeats][0].action.clone(),
        seed: None,
    };
    let resume = open_for_writing(&layout, &metadata, &planned)?;
    let todo = resume.todo;
    summary.redone = resume.redone;
    let total = episode_ids(&metadata).count();
    summary.resumed = total - todo.len();
    summary.imported = todo.len();
    progress(summary.resumed, total);
    let done = AtomicUsize::new(summary.resumed);
    let microphones = metadata.microphones.clone();
    for_each_parallel(
        vec![(); options.jobs],
        &todo,
        |_, &episode| {
            let (action_id, repeat) = (episode / repeats, episode % repeats);
            let sample = &actions[action_id][repeat];
            import_episode(
                src,
                &layout,
                sample,
                episode,
                repeats,
                clip_samples,
                &microphones,
            )
        },
        &|| progress(done.fetch_add(1, Ordering::Relaxed) + 1, total),
    )?;
    write_manifest(&layout, &metadata)?;
    Ok(summary)
}

/// Refuses a dataset directory that is the source, inside it (it would become one of its
/// sample folders) or holds it (the import would write over the recordings' neighbours).
fn refuse_overlap(src: &Path, dir: &Path) -> Result<(), ImportError> {
    let src = std::fs::canonicalize(src)
        .map_err(|e| ImportError::Source(format!("{}: {e}", src.display())))?;
    let dir_resolved =
        resolve(dir).map_err(|e| ImportError::Source(format!("{}: {e}", dir.display())))?;
    if dir_resolved.starts_with(&src) || src.starts_with(&dir_resolved) {
        return Err(ImportError::Source(format!(
            "{} and {} overlap: import into a directory outside the recordings",
            dir.display(),
            src.display()
        )));
    }
    Ok(())
}

/// Where `path` (which may not exist yet) would be: every existing prefix resolved as the
/// file system resolves it (links, `..` after a link), the rest taken as written, `..`
/// included.
fn resolve(path: &Path) -> std::io::Result<PathBuf> {
    use std::path::Component;
    let mut out = std::env::current_dir()?;
    for part in path.components() {
        match part {
            Component::Prefix(_) | Component::RootDir => out = PathBuf::from(part.as_os_str()),
            Component::CurDir => {}
            Component::ParentDir => {
                out = std::fs::canonicalize(&out).unwrap_or(out);
                out.pop();
            }
            Component::Normal(name) => {
                out.push(name);
                if let Ok(real) = std::fs::canonicalize(&out) {
                    out = real;
                }
            }
        }
    }
    Ok(out)
}

fn import_episode(
    src: &Path,
    layout: &Layout,
    sample: &Sample,
    episode: usize,
    repeats: usize,
    clip_samples: usize,
    microphones: &[String],
) -> Result<(), ImportError> {
    let wav: PathBuf = src.join(&sample.folder).join(AUDIO_FILE);
    let mut audio = read_wav(&wav).map_err(DatasetError::from)?;
    if audio.len() != sample.frames || audio.channels.len() != sample.channels {
        return Err(ImportError::Source(format!(
            "{}: changed during the import",
            wav.display()
        )));
    }
    audio.channels.truncate(microphones.len());
    audio.channel_names = microphones.to_vec();
    for c in &mut audio.channels {
        c.resize(clip_samples, 0.0);
    }
    let mut record = Record {
        episode,
        action_id: episode / repeats,
        repeat: episode % repeats,
        action: sample.action.clone(),
        seed: None,
        audio: String::new(),
        sha256: String::new(),
        duration_s: 0.0,
        program_start_s: None,
        program_end_s: None,
        fault: None,
        peak_dbfs: Vec::new(),
        contacts: None,
        source: Some(Source {
            folder: sample.folder.clone(),
            samples: sample.frames,
            channels: sample.channels,
        }),
        variation: None,
        frames: Vec::new(),
    };
    write_episode(layout, &mut record, &audio, Durability::EachFile)?;
    Ok(())
}
