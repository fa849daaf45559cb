//! Calibration: the values of some sound parameters that make a simulator's sound of a
//! dataset's actions closest to that dataset's recordings (a robot's, say), found by Nelder
//! and Mead's simplex ([`crate::nelder_mead`]) within a budget of candidates, from the task's
//! values. (The cross-entropy method, which the search uses, collapsed across the valley that
//! a louder gain and a lossier plate make, and stopped far from a known answer.)
//!
//! Each candidate is the target's first `clips` recordings' actions simulated once each, with
//! the same episode seeds for every candidate (common random numbers: two candidates differ by
//! their parameters alone, so the objective is smooth in them): each recording's own seed
//! where it has one (a simulator's or the twin's collection, whose physics the simulator then
//! repeats, so that only the sound differs; on a robot the seed sets the simulation alone),
//! else one drawn from the calibration's seed. They are scored against the
//! recordings, each simulated clip shifted so that its first strike heard falls where the
//! recording's does and both compared over that strike's ring alone (to the next strike, or
//! half a second), by the objective [`OBJECTIVE`]: the mean over clips of the paper's mel features'
//! L1 distance in dB ([`gap::spectral::log_mel_l1_db`], what the encoder hears, which weighs
//! levels and the broad spectrum) plus the multi-scale spectral distance
//! ([`gap::spectral::multiscale_distance`], which resolves frequency to 21 Hz and weighs the
//! quiet parts). Parameters are searched in [0, 1] across each one's range; what they mean
//! and how a candidate's backend is made is the caller's.
//!
//! Every candidate is appended to a log beside the result as it is scored; a run started
//! again with the same settings replays the log (the simplex's moves depend only on the values
//! it has seen) and goes on from its end, so a killed calibration loses at most
//! the candidate it was scoring, and one given a larger budget goes on where the last stopped.

use crate::collect::episode_seed;
use crate::dataset::{DatasetError, DatasetLock, Layout, Metadata, read_manifest, read_metadata};
use crate::features::resample;
use crate::gap;
use crate::nelder_mead;
use crate::record::{EpisodeError, Expected, as_recorded, record_episode};
use crate::recording::read_dataset_recording;
use aurl_gym::{Audio, RobotBackend, TaskSpec};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// What the calibration minimises, in words (the result records it).
pub const OBJECTIVE: &str =
    "mean over clips of log_mel_l1_db (dB) + multiscale_spectral, over the first strike's ring";

/// Mixed into the calibration's seed for the episodes of recordings that have none of their
/// own (imported ones).
const CALIBRATE_STREAM: u64 = 0x6361_6c69_6272_6174;

#[derive(Debug, Error)]
pub enum CalibrateError {
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error(transparent)]
    Recording(#[from] crate::recording::RecordingError),
    #[error(transparent)]
    Feature(#[from] crate::features::FeatureError),
    #[error(transparent)]
    Resample(#[from] crate::features::ResampleError),
    #[error("episode {clip} of the calibration: {source}")]
    Episode {
        clip: usize,
        #[source]
        source: EpisodeError,
    },
    #[error("the backend for a candidate: {0}")]
    Backend(String),
    #[error("{path}: {reason}", path = .path.display())]
    Log { path: PathBuf, reason: String },
    #[error("{0}")]
    Config(String),
}

/// One parameter as the search sees it: its name, its range and where the task's value lies.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Parameter {
    pub name: String,
    /// The task's value's position in [0, 1] across the range: where the search starts.
    pub start: f64,
}

/// A calibration's settings; all of them key its log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationPlan {
    /// The recordings to match.
    pub target: PathBuf,
    pub parameters: Vec<Parameter>,
    /// Candidates in all.
    pub budget: usize,
    /// The target's recordings used (its first, in episode order).
    pub clips: usize,
    pub seed: u64,
}

impl CalibrationPlan {
    pub fn check(&self) -> Result<(), String> {
        if self.parameters.is_empty() {
            return Err("no parameters to fit".into());
        }
        if self.budget < self.parameters.len() + 1 {
            return Err(format!(
                "budget {}: at least {} candidates, the first simplex of {} parameters",
                self.budget,
                self.parameters.len() + 1,
                self.parameters.len()
            ));
        }
        if self.budget > 100_000 {
            return Err(format!("budget {}: at most 100000 candidates", self.budget));
        }
        if !(1..=10_000).contains(&self.clips) {
            return Err(format!("clips {}: between 1 and 10000", self.clips));
        }
        Ok(())
    }
}

/// How one candidate scored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Score {
    /// [`OBJECTIVE`].
    pub objective: f64,
    pub log_mel_l1_db: f64,
    pub multiscale_spectral: f64,
}

/// A line of the log: the candidate's place in [0, 1] per parameter and its score.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Logged {
    index: usize,
    point: Vec<f64>,
    score: Score,
}

/// What a calibration found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    pub plan: CalibrationPlan,
    pub objective: String,
    /// The task's values (every parameter at its start).
    pub before: Score,
    /// The best candidate's place per parameter and its score.
    pub best: Vec<f64>,
    pub after: Score,
    /// Candidates scored in all (this run's and the log's).
    pub evaluated: usize,
    /// Of which this run scored.
    pub new: usize,
}

/// The target's recordings the calibration matches, with their actions.
struct Target {
    spec: TaskSpec,
    expected: Expected,
    /// Each recording's action, its episode seed (where it has one) and its audio.
    clips: Vec<(Vec<f64>, Option<u64>, Audio)>,
    _reader: DatasetLock,
}

impl Target {
    fn open(plan: &CalibrationPlan) -> Result<Self, CalibrateError> {
        let reader = DatasetLock::shared(&plan.target)?;
        let layout = Layout::new(&plan.target);
        let metadata: Metadata = read_metadata(&layout)?;
        let spec = metadata.spec().map_err(CalibrateError::Config)?;
        let mut clips = Vec::new();
        for record in read_manifest(&layout, &metadata)?
            .into_iter()
            .take(plan.clips)
        {
            let audio = read_dataset_recording(&layout.audio(record.episode), &(&metadata).into())?;
            clips.push((record.action, record.seed, audio));
        }
        if clips.is_empty() {
            return Err(CalibrateError::Config(format!(
                "{}: no recordings to calibrate to",
                plan.target.display()
            )));
        }
        Ok(Target {
            expected: Expected {
                sample_rate: metadata.sample_rate,
                microphones: metadata.microphones.len(),
                clip_samples: metadata.clip_samples,
            },
            spec,
            clips,
            _reader: reader,
        })
    }
}

/// Scores one candidate: the target's actions simulated by `backend` and compared.
fn score<B: RobotBackend>(
    backend: &mut B,
    target: &Target,
    seed: u64,
) -> Result<Score, CalibrateError> {
    let (mut mel, mut mss) = (0.0, 0.0);
    for (i, (action, own_seed, recorded)) in target.clips.iter().enumerate() {
        let episode_seed = own_seed.unwrap_or_else(|| episode_seed(seed ^ CALIBRATE_STREAM, i));
        let (_, audio) = record_episode(
            backend,
            &target.spec,
            action,
            episode_seed,
            &target.expected,
        )
        .map_err(|source| CalibrateError::Episode { clip: i, source })?;
        let simulated = as_recorded(&audio).map_err(CalibrateError::Config)?;
        let simulated = if simulated.sample_rate == recorded.sample_rate {
            simulated
        } else {
            Audio {
                channels: resample(
                    &simulated.channels,
                    simulated.sample_rate,
                    recorded.sample_rate,
                )?,
                sample_rate: recorded.sample_rate,
                channel_names: simulated.channel_names,
            }
        };
        let (simulated, recorded) = first_rings(&aligned(&simulated, recorded), recorded);
        let recorded = &recorded;
        mel += gap::spectral::log_mel_l1_db(&simulated, recorded, &target.spec)?;
        let (a, b) = gap::same_length(&simulated, recorded);
        mss += gap::spectral::multiscale_distance(&a, &b)?;
    }
    let n = target.clips.len() as f64;
    let (mel, mss) = (mel / n, mss / n);
    Ok(Score {
        objective: mel + mss,
        log_mel_l1_db: mel,
        multiscale_spectral: mss,
    })
}

/// `simulated` shifted so that its first strike heard falls where `recorded`'s does (cut or
/// padded with silence at its start, its length kept): the calibration fits how the strikes
/// sound, not when the physics makes them, which a frame-by-frame distance would mix up.
fn aligned(simulated: &Audio, recorded: &Audio) -> Audio {
    let first = |a: &Audio| gap::onsets::strikes(a).first().copied();
    let (Some(s), Some(r)) = (first(simulated), first(recorded)) else {
        return simulated.clone();
    };
    let shift = ((r - s) * f64::from(simulated.sample_rate)).round() as isize;
    let channels = simulated
        .channels
        .iter()
        .map(|c| {
            let n = c.len() as isize;
            (0..n)
                .map(|i| {
                    let from = i - shift;
                    if (0..n).contains(&from) {
                        c[from as usize]
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    Audio {
        sample_rate: simulated.sample_rate,
        channel_names: simulated.channel_names.clone(),
        channels,
    }
}

/// The first simplex's step along each parameter, in [0, 1] across its range.
const FIRST_STEP: f64 = 0.15;

/// The longest stretch of a first strike's ring compared, s.
const RING_S: f64 = 0.5;
/// How long before the first strike its window opens, s (the onset's frame).
const LEAD_S: f64 = 0.01;

/// Both clips (aligned at their first strike) silenced outside the first strike's ring: from
/// just before it to the next strike heard in either, or [`RING_S`] on. How loud the first
/// strike rings and how fast it dies is what the sound's parameters set; when the physics
/// brings the next strikes (a ball's rebounds), and how many, varies from seed to seed and
/// would pull a frame-by-frame distance towards silence.
fn first_rings(simulated: &Audio, recorded: &Audio) -> (Audio, Audio) {
    let (s, r) = (
        gap::onsets::strikes(simulated),
        gap::onsets::strikes(recorded),
    );
    let Some(&first) = r.first() else {
        return (simulated.clone(), recorded.clone());
    };
    let next = [s.get(1), r.get(1)]
        .into_iter()
        .flatten()
        .copied()
        .fold(first + RING_S, f64::min);
    let window = |a: &Audio| {
        let rate = f64::from(a.sample_rate);
        let (from, to) = (
            ((first - LEAD_S).max(0.0) * rate) as usize,
            (next * rate) as usize,
        );
        Audio {
            sample_rate: a.sample_rate,
            channel_names: a.channel_names.clone(),
            channels: a
                .channels
                .iter()
                .map(|c| {
                    c.iter()
                        .enumerate()
                        .map(|(i, &v)| if (from..to).contains(&i) { v } else { 0.0 })
                        .collect()
                })
                .collect(),
        }
    };
    (window(simulated), window(recorded))
}

/// Runs (or resumes, from `log`) the calibration `plan`; `make_backend(point)` makes the
/// backend of the candidate at `point` (in [0, 1] per parameter). `progress(done, budget)`
/// after each candidate.
pub fn calibrate<B, F>(
    plan: &CalibrationPlan,
    log: &Path,
    make_backend: F,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Calibration, CalibrateError>
where
    B: RobotBackend,
    F: Fn(&[f64]) -> Result<B, String>,
{
    plan.check().map_err(CalibrateError::Config)?;
    let target = Target::open(plan)?;
    let logged = read_log(log, plan)?;
    let mut file = open_log(log, plan, (!logged.is_empty()).then_some(logged.len()))?;
    let log_error = |e: std::io::Error| CalibrateError::Log {
        path: log.to_path_buf(),
        reason: e.to_string(),
    };
    let start: Vec<f64> = plan.parameters.iter().map(|p| p.start).collect();
    let run = |point: &[f64]| -> Result<Score, CalibrateError> {
        let mut backend = make_backend(point).map_err(CalibrateError::Backend)?;
        score(&mut backend, &target, plan.seed)
    };
    let mut scores: Vec<Score> = Vec::new();
    let mut new = 0;
    let minimum = nelder_mead::minimise(&start, FIRST_STEP, plan.budget, |point, index| {
        let score = match logged.get(index) {
            Some(line) => {
                if line
                    .point
                    .iter()
                    .zip(point)
                    .any(|(a, b)| (a - b).abs() > 1e-9)
                {
                    return Err(CalibrateError::Log {
                        path: log.to_path_buf(),
                        reason: format!(
                            "candidate {index} was {:?}, this run makes {point:?}: the log is of another calibration",
                            line.point
                        ),
                    });
                }
                line.score.clone()
            }
            None => {
                let score = run(point)?;
                let line = Logged {
                    index,
                    point: point.to_vec(),
                    score: score.clone(),
                };
                writeln!(
                    file,
                    "{}",
                    serde_json::to_string(&line).expect("a line serialises")
                )
                .and_then(|()| file.flush())
                .map_err(log_error)?;
                new += 1;
                score
            }
        };
        let value = score.objective;
        scores.push(score);
        progress(index + 1, plan.budget);
        Ok(value)
    })?;
    let best_index = minimum
        .values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, _)| i)
        .expect("a budget of at least one candidate");
    Ok(Calibration {
        plan: plan.clone(),
        objective: OBJECTIVE.into(),
        // The simplex's first candidate is the start itself: the gap before, scored once (and
        // on a resume read from the log with the rest).
        before: scores[0].clone(),
        best: minimum.point,
        after: scores[best_index].clone(),
        evaluated: minimum.values.len(),
        new,
    })
}

/// The log's candidates, checked against `plan` (its first line); none if there is no log.
fn read_log(log: &Path, plan: &CalibrationPlan) -> Result<Vec<Logged>, CalibrateError> {
    let text = match std::fs::read_to_string(log) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => {
            return Err(CalibrateError::Log {
                path: log.to_path_buf(),
                reason: e.to_string(),
            });
        }
    };
    let bad = |reason: String| CalibrateError::Log {
        path: log.to_path_buf(),
        reason,
    };
    let mut lines = text.lines();
    let Some(header) = lines.next() else {
        return Ok(Vec::new());
    };
    let logged_plan: CalibrationPlan = serde_json::from_str(header)
        .map_err(|e| bad(format!("line 1: not a calibration's settings: {e}")))?;
    // The budget only says how far to go: a larger one goes on from the log's end.
    let same_but_budget = CalibrationPlan {
        budget: plan.budget,
        ..logged_plan.clone()
    };
    if &same_but_budget != plan {
        return Err(bad(format!(
            "the log is of another calibration ({}); remove it or give the same settings",
            serde_json::to_string(&logged_plan).unwrap_or_default()
        )));
    }
    let mut logged = Vec::new();
    for (n, line) in lines.enumerate() {
        // A line cut short by a kill is the candidate being scored: scored again.
        let Ok(entry) = serde_json::from_str::<Logged>(line) else {
            break;
        };
        if entry.index != n {
            return Err(bad(format!(
                "line {}: candidate {} out of order",
                n + 2,
                entry.index
            )));
        }
        logged.push(entry);
    }
    Ok(logged)
}

/// The log opened for appending: a new one with the settings first, or an old one cut to its
/// settings and `kept` candidates (dropping a line a kill cut short).
fn open_log(
    log: &Path,
    plan: &CalibrationPlan,
    kept: Option<usize>,
) -> Result<std::fs::File, CalibrateError> {
    let error = |e: std::io::Error| CalibrateError::Log {
        path: log.to_path_buf(),
        reason: e.to_string(),
    };
    let Some(kept) = kept else {
        let mut file = std::fs::File::create(log).map_err(error)?;
        writeln!(
            file,
            "{}",
            serde_json::to_string(plan).expect("a plan serialises")
        )
        .map_err(error)?;
        return Ok(file);
    };
    let text = std::fs::read_to_string(log).map_err(error)?;
    let length: usize = text
        .split_inclusive('\n')
        .take(1 + kept)
        .map(str::len)
        .sum();
    let file = std::fs::OpenOptions::new()
        .append(true)
        .open(log)
        .map_err(error)?;
    file.set_len(length as u64).map_err(error)?;
    Ok(file)
}
