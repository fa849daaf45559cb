//! How far two datasets of one task sound apart, and where: a simulator's against a robot's,
//! one simulator against itself with other sound parameters, or one physics engine against
//! another. The figures are those the sim-to-real literature reports for impact sound
//! (RealImpact's fitted modes in cents and decay ratios, multi-scale spectral and log-mel
//! distances), the paper's own envelope DTW on each side's repeat scale (Table 2's terms), and
//! what a learner of the task hears: when the first strike comes, how many strikes, how loud
//! at each microphone.
//!
//! Every figure is computed from the audio alone, the same way on both sides: a recording has
//! no contact log, so a strike here is an onset heard ([`onsets`]), not a contact counted.
//!
//! Actions are paired by value ([`matching`]); each pair of actions compares every repeat of
//! one side with every repeat of the other. Each side's repeats give its scale: the mean and
//! spread of the distance between two recordings of one action, on which 0 is "as far as a
//! repeat", and the distance of random pairs (two different actions) says how far apart a
//! wrong action sounds.

pub mod files;
pub mod matching;
pub mod modes;
pub mod onsets;
pub mod spectral;
pub mod stats;

pub use matching::{ActionPair, pair_actions};
pub use modes::FittedMode;
pub use stats::Distribution;

use crate::dataset::{
    DatasetError, DatasetLock, Layout, Metadata, Record, read_manifest, read_metadata,
    verify_locked,
};
use crate::features::{FeatureError, ResampleError, resample};
use crate::recording::{RecordingError, read_dataset_recording};
use crate::similarity::{RepeatStats, SimilarityError, audio_distance};
use crate::workers::for_each_parallel;
use aurl_gym::{Audio, TaskSpec};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use thiserror::Error;

/// Actions whose first two repeats make the random pairs, at most (their pairs grow as the
/// square).
pub const RANDOM_PAIR_ACTIONS: usize = 30;
/// Two modes match when within this many cents: half the least spacing of two fitted modes
/// ([`modes::APART`]), so that no mode can match two.
pub fn mode_match_cents() -> f64 {
    0.5 * 1200.0 * (1.0 + modes::APART).log2()
}

#[derive(Debug, Error)]
pub enum GapError {
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error("{dir}: {problems} (aurl dataset verify {dir} lists them)", dir = .dir.display())]
    Unverified { dir: PathBuf, problems: String },
    #[error("{a} is of {task_a} and {b} of {task_b}: a gap compares two datasets of one task", a = .a.display(), b = .b.display())]
    Tasks {
        a: PathBuf,
        task_a: String,
        b: PathBuf,
        task_b: String,
    },
    #[error("{a} has {count_a} microphones and {b} {count_b}: the figures compare microphone by microphone", a = .a.display(), b = .b.display())]
    Microphones {
        a: PathBuf,
        count_a: usize,
        b: PathBuf,
        count_b: usize,
    },
    #[error("{dir}: {reason}", dir = .dir.display())]
    Invalid { dir: PathBuf, reason: String },
    #[error(transparent)]
    Feature(#[from] FeatureError),
    #[error(transparent)]
    Resample(#[from] ResampleError),
    #[error(transparent)]
    Similarity(#[from] SimilarityError),
}

/// One dataset as a side of the comparison, read under its shared lock.
pub struct Side {
    pub layout: Layout,
    pub metadata: Metadata,
    pub spec: TaskSpec,
    /// Every episode's row, by action id, in repeat order.
    pub actions: BTreeMap<usize, Vec<Record>>,
    _reader: DatasetLock,
}

impl Side {
    /// Opens and verifies the dataset at `dir`: a gap from damaged files would be a gap in
    /// the files.
    pub fn open(dir: &Path) -> Result<Self, GapError> {
        let reader = DatasetLock::shared(dir)?;
        let report = verify_locked(dir)?;
        if !report.is_ok() {
            let shown: Vec<&str> = report.problems.iter().take(3).map(String::as_str).collect();
            return Err(GapError::Unverified {
                dir: dir.to_path_buf(),
                problems: format!(
                    "{} problem(s), the first: {}",
                    report.problems.len(),
                    shown.join("; ")
                ),
            });
        }
        let layout = Layout::new(dir);
        let metadata = read_metadata(&layout)?;
        let spec = metadata.spec().map_err(|reason| GapError::Invalid {
            dir: dir.to_path_buf(),
            reason,
        })?;
        let mut actions: BTreeMap<usize, Vec<Record>> = BTreeMap::new();
        for record in read_manifest(&layout, &metadata)? {
            actions.entry(record.action_id).or_default().push(record);
        }
        if actions.is_empty() {
            return Err(GapError::Invalid {
                dir: dir.to_path_buf(),
                reason: "no episodes to compare".into(),
            });
        }
        Ok(Side {
            layout,
            metadata,
            spec,
            actions,
            _reader: reader,
        })
    }

    pub fn dir(&self) -> &Path {
        &self.layout.root
    }

    /// Each action's id and value.
    pub fn action_values(&self) -> Vec<(usize, Vec<f64>)> {
        self.actions
            .iter()
            .map(|(&id, records)| (id, records[0].action.clone()))
            .collect()
    }

    /// An episode's recording, brought to `rate` Hz.
    pub fn read(&self, record: &Record, rate: u32) -> Result<Audio, GapError> {
        let audio =
            read_dataset_recording(&self.layout.audio(record.episode), &(&self.metadata).into())?;
        if audio.sample_rate == rate {
            return Ok(audio);
        }
        Ok(Audio {
            sample_rate: rate,
            channel_names: audio.channel_names,
            channels: resample(&audio.channels, audio.sample_rate, rate)?,
        })
    }
}

/// What is heard in one clip.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClipFigures {
    pub episode: usize,
    pub action_id: usize,
    pub repeat: usize,
    /// Each microphone's RMS level over the clip, dB re full scale.
    pub rms_dbfs: Vec<f64>,
    /// Each further microphone's RMS level against the first's, dB (none for one).
    pub level_difference_db: Vec<f64>,
    pub centroid_hz: Option<f64>,
    /// The first strike heard, s after the program's start where the recording says when it
    /// started, else after the clip's start.
    pub first_strike_s: Option<f64>,
    /// Strikes heard ([`onsets`]).
    pub strikes: usize,
    /// The modes fitted from each microphone's signal from the first strike on, loudest first.
    pub modes: Vec<Vec<FittedMode>>,
}

impl ClipFigures {
    pub fn of(audio: &Audio, record: &Record) -> Self {
        let rms_dbfs = spectral::rms_dbfs(audio);
        let level_difference_db = rms_dbfs.iter().skip(1).map(|r| r - rms_dbfs[0]).collect();
        let strikes = onsets::strikes(audio);
        let start = strikes.first().map_or(0, |&t| {
            ((t * f64::from(audio.sample_rate)) as usize).min(audio.len())
        });
        // The second strike, s after the first: where the first one's ring stops being its own.
        let until = match strikes.as_slice() {
            [first, second, ..] => Some(second - first),
            _ => None,
        };
        ClipFigures {
            episode: record.episode,
            action_id: record.action_id,
            repeat: record.repeat,
            level_difference_db,
            rms_dbfs,
            centroid_hz: spectral::centroid_hz(audio),
            first_strike_s: strikes
                .first()
                .map(|t| t - record.program_start_s.unwrap_or(0.0)),
            strikes: strikes.len(),
            modes: audio
                .channels
                .iter()
                .map(|c| modes::fit(&c[start..], audio.sample_rate, until))
                .collect(),
        }
    }
}

/// How two clips of (what was paired as) one action differ, B against A.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairFigures {
    pub episode_a: usize,
    pub episode_b: usize,
    pub action_a: usize,
    pub action_b: usize,
    /// The actions' distance in the normalised action space (0: the same action).
    pub action_distance: f64,
    /// The paper's features' mean absolute difference, dB ([`spectral::log_mel_l1_db`]).
    pub log_mel_l1_db: f64,
    /// [`spectral::multiscale_distance`].
    pub multiscale_spectral: f64,
    /// The paper's envelope DTW distance, raw.
    pub envelope_dtw: f64,
    /// The same on A's and on B's repeat scale (0: as far as one of that side's repeats);
    /// `None` where that side has no repeats that differ.
    pub envelope_dtw_on_a: Option<f64>,
    pub envelope_dtw_on_b: Option<f64>,
    /// B's first strike minus A's, s.
    pub first_strike_difference_s: Option<f64>,
    /// B's strikes minus A's.
    pub strike_difference: i64,
    /// B's RMS level minus A's per microphone, dB.
    pub rms_difference_db: Vec<f64>,
    /// B's centroid against A's, cents.
    pub centroid_difference_cents: Option<f64>,
    /// A's modes that B has within [`mode_match_cents`] on the same microphone, of A's modes.
    pub modes_matched: usize,
    pub modes_a: usize,
    /// The matched modes' median frequency error, |cents|.
    pub mode_error_cents: Option<f64>,
    /// The geometric mean of B's decay over A's, over matched modes with both decays resolved.
    pub mode_decay_ratio: Option<f64>,
}

impl PairFigures {
    /// The figures of clip `a` against clip `b` of `pair`, given their spectral distances
    /// (`[log-mel L1, multi-scale]`, made for all of the pair's clips at once).
    fn of(
        pair: &ActionPair,
        (a, fa): (&Audio, &ClipFigures),
        (b, fb): (&Audio, &ClipFigures),
        [log_mel_l1_db, multiscale_spectral]: [f64; 2],
        spec: &TaskSpec,
        scales: [Option<RepeatStats>; 2],
    ) -> Result<Self, GapError> {
        let envelope_dtw = audio_distance(a, b, spec)?;
        let (mut errors, mut log_ratios, mut modes_a) = (Vec::new(), Vec::new(), 0);
        for (ma, mb) in fa.modes.iter().zip(&fb.modes) {
            modes_a += ma.len();
            for m in ma {
                let nearest = mb.iter().min_by(|x, y| {
                    let cx = modes::cents(m.frequency_hz, x.frequency_hz).abs();
                    let cy = modes::cents(m.frequency_hz, y.frequency_hz).abs();
                    cx.total_cmp(&cy)
                });
                let Some(n) = nearest else { continue };
                let error = modes::cents(m.frequency_hz, n.frequency_hz).abs();
                if error > mode_match_cents() {
                    continue;
                }
                errors.push(error);
                if let (Some(da), Some(db)) = (m.decay_per_s, n.decay_per_s) {
                    log_ratios.push((db / da).ln());
                }
            }
        }
        let modes_matched = errors.len();
        Ok(PairFigures {
            episode_a: fa.episode,
            episode_b: fb.episode,
            action_a: pair.action_a,
            action_b: pair.action_b,
            action_distance: pair.distance,
            log_mel_l1_db,
            multiscale_spectral,
            envelope_dtw,
            envelope_dtw_on_a: scales[0].map(|s| s.normalise(envelope_dtw)),
            envelope_dtw_on_b: scales[1].map(|s| s.normalise(envelope_dtw)),
            first_strike_difference_s: fa.first_strike_s.zip(fb.first_strike_s).map(|(x, y)| y - x),
            strike_difference: fb.strikes as i64 - fa.strikes as i64,
            rms_difference_db: fa
                .rms_dbfs
                .iter()
                .zip(&fb.rms_dbfs)
                .map(|(x, y)| y - x)
                .collect(),
            centroid_difference_cents: fa
                .centroid_hz
                .zip(fb.centroid_hz)
                .map(|(x, y)| modes::cents(x, y)),
            modes_matched,
            modes_a,
            mode_error_cents: stats::median(&mut errors),
            mode_decay_ratio: (!log_ratios.is_empty())
                .then(|| (log_ratios.iter().sum::<f64>() / log_ratios.len() as f64).exp()),
        })
    }
}

/// Both clips padded with silence to the longer's length (they are at one rate already).
pub fn same_length(a: &Audio, b: &Audio) -> (Audio, Audio) {
    let len = a.len().max(b.len());
    (padded_to(a, len), padded_to(b, len))
}

/// `x` padded with silence to `len` samples (or cut to them).
fn padded_to(x: &Audio, len: usize) -> Audio {
    Audio {
        sample_rate: x.sample_rate,
        channel_names: x.channel_names.clone(),
        channels: x
            .channels
            .iter()
            .map(|c| {
                let mut c = c.clone();
                c.resize(len, 0.0);
                c
            })
            .collect(),
    }
}

/// What one side is, and how its own clips vary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SideSummary {
    pub dir: PathBuf,
    pub backend: String,
    pub sample_rate: u32,
    pub actions: usize,
    pub episodes: usize,
    /// The distance between two repeats of one action: this side's scale. `None` without
    /// repeats that differ.
    pub repeats: Option<RepeatStats>,
    /// Two different actions' distance on this side's scale (the paper's Random row of Table
    /// 2, for this side): first repeat against second, over up to [`RANDOM_PAIR_ACTIONS`]
    /// actions.
    pub random_pairs: Option<Distribution>,
    /// Each clip figure's distribution over this side's clips (modes: over every fitted mode).
    pub figures: BTreeMap<String, Distribution>,
}

/// The whole comparison.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gap {
    pub task: String,
    pub microphones: Vec<String>,
    /// The rate both sides are compared at, Hz (the lower of the two).
    pub rate: u32,
    pub a: SideSummary,
    pub b: SideSummary,
    pub action_pairs: Vec<ActionPair>,
    pub clips_a: Vec<ClipFigures>,
    pub clips_b: Vec<ClipFigures>,
    pub pairs: Vec<PairFigures>,
    /// Each pair figure's distribution over the pairs.
    pub pair_figures: BTreeMap<String, Distribution>,
}

impl Gap {
    /// The action pairs that matched exactly, and the farthest pair's distance in the
    /// normalised action space.
    pub fn matching(&self) -> (usize, f64) {
        let exact = self.action_pairs.iter().filter(|p| p.exact).count();
        let farthest = self
            .action_pairs
            .iter()
            .map(|p| p.distance)
            .fold(0.0, f64::max);
        (exact, farthest)
    }

    /// A's sound of each action judged on B's scale, as Table 2 judges a rollout against the
    /// recording it should reproduce: the mean over pairs (and the reverse below).
    pub fn a_on_b(&self) -> Option<f64> {
        stats::mean(self.pairs.iter().filter_map(|p| p.envelope_dtw_on_b))
    }

    pub fn b_on_a(&self) -> Option<f64> {
        stats::mean(self.pairs.iter().filter_map(|p| p.envelope_dtw_on_a))
    }
}

/// Compares the datasets at `a` and `b` on `jobs` threads; `progress(done, total)` after each
/// action.
pub fn compare(
    a: &Path,
    b: &Path,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Gap, GapError> {
    let side_a = Side::open(a)?;
    let side_b = Side::open(b)?;
    if side_a.metadata.task != side_b.metadata.task {
        return Err(GapError::Tasks {
            a: a.to_path_buf(),
            task_a: side_a.metadata.task.clone(),
            b: b.to_path_buf(),
            task_b: side_b.metadata.task.clone(),
        });
    }
    let (count_a, count_b) = (
        side_a.metadata.microphones.len(),
        side_b.metadata.microphones.len(),
    );
    if count_a != count_b {
        return Err(GapError::Microphones {
            a: a.to_path_buf(),
            count_a,
            b: b.to_path_buf(),
            count_b,
        });
    }
    let spec = side_a.spec.clone();
    let rate = side_a.metadata.sample_rate.min(side_b.metadata.sample_rate);
    let total = side_a.actions.len() + side_b.actions.len() + side_a.actions.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let tick = || {
        progress(
            done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1,
            total,
        )
    };
    let jobs = jobs.max(1);

    let (clips_a, repeats_a) = side_clips(&side_a, rate, jobs, &tick)?;
    let (clips_b, repeats_b) = side_clips(&side_b, rate, jobs, &tick)?;
    let action_pairs = pair_actions(
        &spec.action_space,
        &side_a.action_values(),
        &side_b.action_values(),
    );
    let figures_of = |clips: &[ClipFigures]| -> BTreeMap<usize, usize> {
        clips
            .iter()
            .enumerate()
            .map(|(i, c)| (c.episode, i))
            .collect()
    };
    let (by_episode_a, by_episode_b) = (figures_of(&clips_a), figures_of(&clips_b));
    let found: Mutex<Vec<PairFigures>> = Mutex::new(Vec::new());
    for_each_parallel(
        vec![(); jobs],
        &action_pairs,
        |_, pair| {
            let read_all = |side: &Side, action: usize| -> Result<Vec<(Audio, usize)>, GapError> {
                side.actions[&action]
                    .iter()
                    .map(|r| Ok((side.read(r, rate)?, r.episode)))
                    .collect()
            };
            let clips_of_a = read_all(&side_a, pair.action_a)?;
            let clips_of_b = read_all(&side_b, pair.action_b)?;
            // Each clip's spectrograms and features once, for all of its pairs; the clips of
            // one side share a length, so one padding fits every pair.
            let len = clips_of_a
                .iter()
                .chain(&clips_of_b)
                .map(|(c, _)| c.len())
                .max()
                .unwrap_or(0);
            let shaped = |clips: &[(Audio, usize)]| -> Vec<Audio> {
                clips.iter().map(|(c, _)| padded_to(c, len)).collect()
            };
            let (shaped_a, shaped_b) = (shaped(&clips_of_a), shaped(&clips_of_b));
            let multiscale = spectral::multiscale_distances(
                &shaped_a.iter().collect::<Vec<_>>(),
                &shaped_b.iter().collect::<Vec<_>>(),
            )?;
            let mel = |clips: &[(Audio, usize)]| -> Result<Vec<Vec<f64>>, GapError> {
                clips
                    .iter()
                    .map(|(c, _)| Ok(spectral::log_mel(c, &spec)?))
                    .collect()
            };
            let (mel_a, mel_b) = (mel(&clips_of_a)?, mel(&clips_of_b)?);
            let mut figures = Vec::new();
            for (i, (audio_a, ea)) in clips_of_a.iter().enumerate() {
                for (j, (audio_b, eb)) in clips_of_b.iter().enumerate() {
                    let spectral = [
                        spectral::log_mel_l1_db_between(&mel_a[i], &mel_b[j])?,
                        multiscale[i][j],
                    ];
                    figures.push(PairFigures::of(
                        pair,
                        (audio_a, &clips_a[by_episode_a[ea]]),
                        (audio_b, &clips_b[by_episode_b[eb]]),
                        spectral,
                        &spec,
                        [repeats_a, repeats_b],
                    )?);
                }
            }
            found
                .lock()
                .expect("no worker panics holding it")
                .extend(figures);
            Ok::<(), GapError>(())
        },
        &tick,
    )?;
    let mut pairs = found.into_inner().expect("workers are done");
    pairs.sort_by_key(|p| (p.action_a, p.episode_a, p.episode_b));
    let a_summary = summary(&side_a, &clips_a, repeats_a, rate)?;
    let b_summary = summary(&side_b, &clips_b, repeats_b, rate)?;
    Ok(Gap {
        task: spec.name.to_string(),
        microphones: side_a.metadata.microphones.clone(),
        rate,
        pair_figures: stats::distributions(&stats::pair_values(&pairs)),
        a: a_summary,
        b: b_summary,
        action_pairs,
        clips_a,
        clips_b,
        pairs,
    })
}

/// Every clip's figures of `side`, and its repeat scale, action by action on `jobs` threads.
fn side_clips(
    side: &Side,
    rate: u32,
    jobs: usize,
    tick: &(dyn Fn() + Sync),
) -> Result<(Vec<ClipFigures>, Option<RepeatStats>), GapError> {
    let actions: Vec<&Vec<Record>> = side.actions.values().collect();
    // The repeats' distances by the action's first episode, so that their sums run in one
    // order whichever worker finishes first (the scale is then the same to the bit).
    type Found = (Vec<ClipFigures>, Vec<(usize, Vec<f64>)>);
    let found: Mutex<Found> = Mutex::new((Vec::new(), Vec::new()));
    for_each_parallel(
        vec![(); jobs],
        &actions,
        |_, records| {
            let clips: Vec<Audio> = records
                .iter()
                .map(|r| side.read(r, rate))
                .collect::<Result<_, _>>()?;
            let figures: Vec<ClipFigures> = clips
                .iter()
                .zip(records.iter())
                .map(|(audio, record)| ClipFigures::of(audio, record))
                .collect();
            let mut distances = Vec::new();
            for (i, x) in clips.iter().enumerate() {
                for y in &clips[i + 1..] {
                    distances.push(audio_distance(x, y, &side.spec)?);
                }
            }
            let first = records.first().map_or(0, |r| r.episode);
            let mut found = found.lock().expect("no worker panics holding it");
            found.0.extend(figures);
            found.1.push((first, distances));
            Ok::<(), GapError>(())
        },
        tick,
    )?;
    let (mut clips, mut by_action) = found.into_inner().expect("workers are done");
    clips.sort_by_key(|c| c.episode);
    by_action.sort_by_key(|(first, _)| *first);
    let distances: Vec<f64> = by_action.into_iter().flat_map(|(_, d)| d).collect();
    Ok((clips, RepeatStats::from_distances(&distances).ok()))
}

fn summary(
    side: &Side,
    clips: &[ClipFigures],
    repeats: Option<RepeatStats>,
    rate: u32,
) -> Result<SideSummary, GapError> {
    let random_pairs = match repeats {
        Some(scale) => {
            let chosen: Vec<&Vec<Record>> = side
                .actions
                .values()
                .filter(|r| r.len() >= 2)
                .take(RANDOM_PAIR_ACTIONS)
                .collect();
            let mut read = Vec::new();
            for records in &chosen {
                read.push((side.read(&records[0], rate)?, side.read(&records[1], rate)?));
            }
            let mut distances = Vec::new();
            for (i, (first, _)) in read.iter().enumerate() {
                for (_, second) in &read[i + 1..] {
                    distances.push(scale.normalise(audio_distance(first, second, &side.spec)?));
                }
            }
            Distribution::of(&distances)
        }
        None => None,
    };
    Ok(SideSummary {
        dir: side.dir().to_path_buf(),
        backend: side.metadata.backend.clone(),
        sample_rate: side.metadata.sample_rate,
        actions: side.actions.len(),
        episodes: clips.len(),
        repeats,
        random_pairs,
        figures: stats::distributions(&stats::clip_values(clips)),
    })
}
