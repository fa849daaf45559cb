//! The feature cache beside a dataset: `DIR/features/PRESET.safetensors`, holding every
//! episode's features (`episodes x microphones x mels x frames`, f32), each episode's
//! per-channel moments (for the statistics of any subset), the episode ids, and in its
//! metadata the preset and a fingerprint of the dataset. It is reused only while both match,
//! its shape and episode ids are the dataset's, and every WAV still has the checksum the
//! manifest gives; it is rebuilt when the dataset or the preset changed or the file is damaged
//! (never trusted). Features read only the dataset's own episode files, each checked against
//! its checksum and the metadata's rate, channels and length as it is read.

use super::stats::{ChannelStats, Moments, channel_stats, clip_moments};
use super::{Extractor, FeatureError, Preset};
use crate::dataset::{
    DatasetLock, Layout, Metadata, Record, episode_ids, limits, parse_manifest, parse_metadata,
    read_episode_wav, read_manifest_text, read_text, remove_partials, write_atomic,
};
use crate::workers::for_each_parallel;
use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

const FORMAT: &str = "aurl-features";
const VERSION: &str = "1";

/// A dataset's features by one preset, in episode order.
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureCache {
    pub preset: Preset,
    /// Episodes, microphones, mels, frames.
    pub shape: [usize; 4],
    pub episodes: Vec<usize>,
    pub features: Vec<f32>,
    /// Per episode, per channel.
    pub moments: Vec<Vec<Moments>>,
}

impl FeatureCache {
    /// Episode `i`'s features (`microphones x mels x frames`).
    pub fn clip(&self, i: usize) -> &[f32] {
        let per = self.shape[1] * self.shape[2] * self.shape[3];
        &self.features[i * per..(i + 1) * per]
    }

    /// Per-channel statistics over the given episode ids (all episodes if `None`).
    pub fn stats(&self, episodes: Option<&[usize]>) -> ChannelStats {
        let channels = self.shape[1];
        match episodes {
            None => channel_stats(self.moments.iter().map(Vec::as_slice), channels),
            Some(ids) => {
                let index: HashMap<usize, usize> = self
                    .episodes
                    .iter()
                    .enumerate()
                    .map(|(i, &e)| (e, i))
                    .collect();
                channel_stats(
                    ids.iter()
                        .filter_map(|e| index.get(e))
                        .map(|&i| self.moments[i].as_slice()),
                    channels,
                )
            }
        }
    }
}

/// What `load_or_build` did.
#[derive(Clone, Debug, PartialEq)]
pub enum CacheStatus {
    Reused,
    Built,
    /// Rebuilt, and why the file there was not used.
    Rebuilt(String),
}

pub fn cache_path(dir: &Path, preset: &Preset) -> PathBuf {
    dir.join("features")
        .join(format!("{}.safetensors", preset.name))
}

/// The dataset's identity: the SHA-256 of its metadata and manifest (which holds every WAV's
/// checksum), so that any change to the data changes it.
pub fn fingerprint(dir: &Path) -> Result<String, FeatureError> {
    let layout = Layout::new(dir);
    let path = layout.metadata();
    let metadata_text = read_text(&path, limits::MAX_METADATA_BYTES)?;
    let metadata = parse_metadata(&path, &metadata_text)?;
    Ok(fingerprint_of(
        &metadata_text,
        &read_manifest_text(&layout, &metadata)?,
    ))
}

/// [`fingerprint`] of the two files' texts.
fn fingerprint_of(metadata: &str, manifest: &str) -> String {
    let mut hash = Sha256::new();
    for text in [metadata, manifest] {
        hash.update((text.len() as u64).to_le_bytes());
        hash.update(text.as_bytes());
    }
    format!("{:x}", hash.finalize())
}

/// The cache of `dir`'s features by `preset`: the file if it matches the dataset and preset,
/// else computed (with `jobs` workers, `progress(done, total)` after each episode) and saved,
/// under the directory's lock.
pub fn load_or_build(
    dir: &Path,
    preset: &Preset,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(FeatureCache, CacheStatus), FeatureError> {
    limits::within("--jobs", jobs, 1, limits::MAX_JOBS).map_err(FeatureError::Input)?;
    let path = cache_path(dir, preset);
    let mut status = CacheStatus::Built;
    {
        // Reusing only reads: a reader's lock, so that other readers (another preset's
        // reuse, training) go on meanwhile.
        let _reader = DatasetLock::shared(dir)?;
        let input = Input::read(dir, preset)?;
        if path.exists() {
            match read_cache(&path, preset, &input.print).and_then(|c| input.agrees(c, jobs)) {
                Ok(cache) => return Ok((cache, CacheStatus::Reused)),
                Err(reason) => {
                    tracing::warn!("{}: {reason}; rebuilding it", path.display());
                    status = CacheStatus::Rebuilt(reason);
                }
            }
        }
    }
    let _writer = DatasetLock::exclusive(dir, &format!("aurl features --preset {}", preset.name))?;
    // Read again under the writer's lock: the dataset may have changed in between.
    let input = Input::read(dir, preset)?;
    let cache = input.build(jobs, progress)?;
    let folder = path.parent().expect("the cache lives in a folder");
    std::fs::create_dir_all(folder)
        .map_err(|e| FeatureError::Input(format!("{}: {e}", folder.display())))?;
    remove_partials(folder)?;
    write_cache(&path, &cache, &input.print)?;
    Ok((cache, status))
}

/// Computes the features of every episode of `dir` (the caller holds its lock).
pub fn build(
    dir: &Path,
    preset: &Preset,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<FeatureCache, FeatureError> {
    Input::read(dir, preset)?.build(jobs, progress)
}

/// What features are computed from: a complete dataset's metadata and rows, checked against
/// each other, its [`fingerprint`] (of the very texts parsed), and the extractor for its task
/// and rate.
struct Input {
    layout: Layout,
    metadata: Metadata,
    rows: Vec<Record>,
    print: String,
    extractor: Extractor,
}

impl Input {
    fn read(dir: &Path, preset: &Preset) -> Result<Input, FeatureError> {
        let layout = Layout::new(dir);
        let path = layout.metadata();
        let metadata_text = read_text(&path, limits::MAX_METADATA_BYTES)?;
        let metadata = parse_metadata(&path, &metadata_text)?;
        let spec = metadata.spec().map_err(FeatureError::Input)?;
        let manifest_text = read_manifest_text(&layout, &metadata)?;
        let manifest = layout.manifest();
        let rows = parse_manifest(&manifest_text)
            .map_err(|reason| FeatureError::Input(format!("{}: {reason}", manifest.display())))?;
        if rows.is_empty() {
            return Err(FeatureError::Input(format!(
                "{}: lists no episodes",
                manifest.display()
            )));
        }
        let ids: Vec<usize> = episode_ids(&metadata).collect();
        if rows.len() != ids.len() || rows.iter().zip(&ids).any(|(r, &e)| r.episode != e) {
            return Err(FeatureError::Input(format!(
                "{}: its {} rows are not the dataset's {} episodes in order (run aurl dataset verify)",
                manifest.display(),
                rows.len(),
                ids.len()
            )));
        }
        let extractor = Extractor::new(preset, &spec, metadata.sample_rate);
        Ok(Input {
            print: fingerprint_of(&metadata_text, &manifest_text),
            layout,
            metadata,
            rows,
            extractor,
        })
    }

    /// Episode `row`'s audio: its own file, of the dataset's size, with the manifest's
    /// checksum and the metadata's rate, channels and length.
    fn audio(&self, row: &Record) -> Result<aurl_gym::Audio, FeatureError> {
        let bytes = self.checked_bytes(row)?;
        let fail = |reason: String| {
            FeatureError::Input(format!(
                "{}: {reason} (run aurl dataset verify)",
                self.layout.audio(row.episode).display()
            ))
        };
        let audio = aurl_gym::decode_wav(&bytes).map_err(fail)?;
        self.metadata.check_audio(&audio).map_err(fail)?;
        crate::recording::check_full_scale(&audio.channels).map_err(fail)?;
        Ok(audio)
    }

    /// The bytes of episode `row`'s WAV, if they are the manifest's.
    fn checked_bytes(&self, row: &Record) -> Result<Vec<u8>, FeatureError> {
        read_episode_wav(&self.layout, &self.metadata, row).map_err(|why| {
            FeatureError::Input(format!(
                "{}: {why}, not the manifest's (run aurl dataset verify)",
                self.layout.audio(row.episode).display()
            ))
        })
    }

    /// `cache` if it is this dataset's: the extractor's shape, the manifest's episodes, and
    /// every WAV still with the manifest's checksum (read again, `jobs` at a time).
    fn agrees(&self, cache: FeatureCache, jobs: usize) -> Result<FeatureCache, String> {
        let [channels, mels, frames] = self.extractor.shape();
        let expected = [self.rows.len(), channels, mels, frames];
        if cache.shape != expected {
            return Err(format!(
                "its shape {:?} is not the dataset's {expected:?}",
                cache.shape
            ));
        }
        if cache
            .episodes
            .iter()
            .zip(&self.rows)
            .any(|(&e, r)| e != r.episode)
        {
            return Err("its episode ids are not the dataset's".into());
        }
        for_each_parallel(
            vec![(); jobs.max(1)],
            &self.rows,
            |_, row| self.checked_bytes(row).map(|_| ()),
            &|| {},
        )
        .map_err(|e| format!("the WAVs changed since it was made: {e}"))?;
        Ok(cache)
    }

    fn build(
        &self,
        jobs: usize,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<FeatureCache, FeatureError> {
        let [channels, mels, frames] = self.extractor.shape();
        let rows = &self.rows;
        let per = channels * mels * frames;
        // One slot per episode for its features and moments, filled by whichever worker runs it.
        type Computed = (Vec<f32>, Vec<Moments>);
        let slots: Vec<Mutex<Option<Computed>>> = rows.iter().map(|_| Mutex::new(None)).collect();
        let indices: Vec<usize> = (0..rows.len()).collect();
        let done = AtomicUsize::new(0);
        for_each_parallel(
            vec![(); jobs.max(1)],
            &indices,
            |_, &i| -> Result<(), FeatureError> {
                let audio = self.audio(&rows[i])?;
                let features = self.extractor.extract(&audio).map_err(|e| {
                    FeatureError::Input(format!(
                        "{}: {e}",
                        self.layout.audio(rows[i].episode).display()
                    ))
                })?;
                let moments = clip_moments(&features, channels);
                *slots[i].lock().expect("no worker panics holding it") = Some((features, moments));
                Ok(())
            },
            &|| progress(done.fetch_add(1, Ordering::Relaxed) + 1, rows.len()),
        )?;
        let mut features = Vec::with_capacity(rows.len() * per);
        let mut moments = Vec::with_capacity(rows.len());
        for slot in slots {
            let (f, m) = slot
                .into_inner()
                .expect("workers are done")
                .expect("every episode was computed");
            features.extend(f);
            moments.push(m);
        }
        Ok(FeatureCache {
            preset: self.extractor.preset().clone(),
            shape: [rows.len(), channels, mels, frames],
            episodes: rows.iter().map(|r| r.episode).collect(),
            features,
            moments,
        })
    }
}

/// SHA-256 of the tensors' bytes, in order, so that damage inside the data (which leaves a
/// valid safetensors file) is found too.
fn data_sha256(parts: &[&[u8]]) -> String {
    let mut hash = Sha256::new();
    for p in parts {
        hash.update((p.len() as u64).to_le_bytes());
        hash.update(p);
    }
    format!("{:x}", hash.finalize())
}

fn view(dtype: Dtype, shape: Vec<usize>, data: &[u8]) -> TensorView<'_> {
    TensorView::new(dtype, shape, data).expect("shapes match the data")
}

fn le_bytes<T: Copy, const N: usize>(values: &[T], to: impl Fn(T) -> [u8; N]) -> Vec<u8> {
    values.iter().flat_map(|&v| to(v)).collect()
}

fn write_cache(path: &Path, cache: &FeatureCache, print: &str) -> Result<(), FeatureError> {
    let features = le_bytes(&cache.features, f32::to_le_bytes);
    let moments: Vec<f64> = cache
        .moments
        .iter()
        .flatten()
        .flat_map(|m| [m.count as f64, m.mean, m.m2])
        .collect();
    let moments = le_bytes(&moments, f64::to_le_bytes);
    let episodes: Vec<i64> = cache.episodes.iter().map(|&e| e as i64).collect();
    let episodes = le_bytes(&episodes, i64::to_le_bytes);
    let [n, c, m, t] = cache.shape;
    let data_hash = data_sha256(&[&features, &moments, &episodes]);
    let tensors = vec![
        ("features", view(Dtype::F32, vec![n, c, m, t], &features)),
        ("moments", view(Dtype::F64, vec![n, c, 3], &moments)),
        ("episodes", view(Dtype::I64, vec![n], &episodes)),
    ];
    let metadata: HashMap<String, String> = [
        ("format", FORMAT.to_string()),
        ("version", VERSION.to_string()),
        (
            "preset",
            serde_json::to_string(&cache.preset).expect("presets serialise"),
        ),
        ("dataset", print.to_string()),
        ("data_sha256", data_hash),
        ("software", format!("aurl {}", env!("CARGO_PKG_VERSION"))),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    let bytes = safetensors::serialize(tensors, Some(metadata))
        .map_err(|e| FeatureError::Input(format!("{}: {e}", path.display())))?;
    write_atomic(path, &bytes)?;
    Ok(())
}

/// Reads a cache file, or says why it cannot be used for `preset` on the dataset `print`.
pub fn read_cache(path: &Path, preset: &Preset, print: &str) -> Result<FeatureCache, String> {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    let (_, header) =
        SafeTensors::read_metadata(&bytes).map_err(|e| format!("not a safetensors file: {e}"))?;
    let meta = header.metadata().clone().unwrap_or_default();
    let field = |k: &str| meta.get(k).map(String::as_str).unwrap_or("");
    if field("format") != FORMAT || field("version") != VERSION {
        return Err(format!(
            "format {:?} version {:?}, this software writes {FORMAT} version {VERSION}",
            field("format"),
            field("version")
        ));
    }
    let stored: Preset =
        serde_json::from_str(field("preset")).map_err(|e| format!("an unreadable preset: {e}"))?;
    if &stored != preset {
        return Err(format!("made with another preset ({})", field("preset")));
    }
    if field("dataset") != print {
        return Err("made from another version of the dataset".into());
    }
    let st = SafeTensors::deserialize(&bytes).map_err(|e| format!("damaged: {e}"))?;
    let get = |name: &str, dtype: Dtype, rank: usize| {
        let t = st
            .tensor(name)
            .map_err(|e| format!("no {name} tensor: {e}"))?;
        if t.dtype() != dtype || t.shape().len() != rank {
            return Err(format!(
                "{name} is {:?} {:?}, expected {dtype:?} of rank {rank}",
                t.dtype(),
                t.shape()
            ));
        }
        Ok(t)
    };
    let features = get("features", Dtype::F32, 4)?;
    let shape: [usize; 4] = features.shape().try_into().expect("rank 4");
    if shape.contains(&0) {
        return Err(format!("an empty features tensor of shape {shape:?}"));
    }
    let moments = get("moments", Dtype::F64, 3)?;
    let episodes = get("episodes", Dtype::I64, 1)?;
    if moments.shape() != [shape[0], shape[1], 3] || episodes.shape() != [shape[0]] {
        return Err("its tensors disagree on the number of episodes or channels".into());
    }
    if data_sha256(&[features.data(), moments.data(), episodes.data()]) != field("data_sha256") {
        return Err("damaged: its data does not match its checksum".into());
    }
    let f32s = |b: &[u8]| -> Vec<f32> {
        b.chunks_exact(4)
            .map(|x| f32::from_le_bytes(x.try_into().expect("4 bytes")))
            .collect()
    };
    let f64s = |b: &[u8]| -> Vec<f64> {
        b.chunks_exact(8)
            .map(|x| f64::from_le_bytes(x.try_into().expect("8 bytes")))
            .collect()
    };
    let features = f32s(features.data());
    if features.iter().any(|v| !v.is_finite()) {
        return Err("holds non-finite features".into());
    }
    // Each clip's moments are over its mels x frames values per channel, finite, with a
    // non-negative sum of squared deviations.
    let values_per_channel = (shape[2] * shape[3]) as f64;
    let moments = f64s(moments.data());
    if moments.chunks_exact(3).any(|m| {
        m[0] != values_per_channel || !m[1].is_finite() || !(m[2] >= 0.0 && m[2].is_finite())
    }) {
        return Err(
            "holds moments that are not its features' (a count, mean or spread out of place)"
                .into(),
        );
    }
    let moments: Vec<Vec<Moments>> = moments
        .chunks_exact(3 * shape[1])
        .map(|clip| {
            clip.chunks_exact(3)
                .map(|m| Moments {
                    count: m[0] as u64,
                    mean: m[1],
                    m2: m[2],
                })
                .collect()
        })
        .collect();
    let episodes = episodes
        .data()
        .chunks_exact(8)
        .map(|x| usize::try_from(i64::from_le_bytes(x.try_into().expect("8 bytes"))))
        .collect::<Result<Vec<usize>, _>>()
        .map_err(|_| "a negative episode id".to_string())?;
    Ok(FeatureCache {
        preset: stored,
        shape,
        episodes,
        features,
        moments,
    })
}
