//! One episode executed and recorded: reset, execute, the clip checked against what the caller
//! expects and cut or padded to its length. The collector, the rollouts and the search all
//! record through here, so that their clips are made exactly as the dataset's were. A failed
//! reset or execution stops the arm before the error goes up (on a robot, a failed reset may
//! have moved it); a clip refused afterwards (no audio, another rate or channel count) is
//! refused once the program has ended, with nothing left moving.

use aurl_gym::{
    Audio, BackendFailure, Episode, Fault, RobotBackend, TaskSpec, WavFormat, decode_wav,
    encode_wav, trajectory,
};
use thiserror::Error;

/// What a recording must be to stand beside a dataset's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Expected {
    pub sample_rate: u32,
    pub microphones: usize,
    /// A longer clip is cut to this, a shorter one padded with silence.
    pub clip_samples: usize,
}

/// An episode that could not be recorded; `fault` says whether the robot stopped (and why)
/// rather than the software failing.
#[derive(Debug, Error)]
#[error("{stage}: {source}")]
pub struct EpisodeError {
    pub stage: &'static str,
    pub fault: Option<Fault>,
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync>,
}

impl EpisodeError {
    fn refused(reason: String) -> Self {
        EpisodeError {
            stage: "recording",
            fault: None,
            source: reason.into(),
        }
    }
}

/// Runs `action` (in the task's space) once from a reset with `seed`, and returns the episode
/// and its clip, checked against `expected`.
pub fn record_episode<B: RobotBackend>(
    backend: &mut B,
    spec: &TaskSpec,
    action: &[f64],
    seed: u64,
    expected: &Expected,
) -> Result<(Episode, Audio), EpisodeError> {
    let trajectory = trajectory(spec, action).map_err(|e| EpisodeError {
        stage: "trajectory",
        fault: None,
        source: Box::new(e),
    })?;
    let stopped = |backend: &mut B, stage: &'static str, e: B::Error| {
        backend.stop_after_failure(&format!("the episode's {stage}"));
        EpisodeError {
            stage,
            fault: e.fault().cloned(),
            source: Box::new(e),
        }
    };
    if let Err(e) = backend.reset(spec, seed) {
        return Err(stopped(backend, "reset", e));
    }
    let episode = match backend.execute(&trajectory) {
        Ok(episode) => episode,
        Err(e) => return Err(stopped(backend, "execute", e)),
    };
    let mut audio = episode
        .audio
        .clone()
        .ok_or_else(|| EpisodeError::refused("the backend recorded no audio".into()))?;
    if audio.sample_rate != expected.sample_rate {
        return Err(EpisodeError::refused(format!(
            "recorded at {} Hz for a dataset at {} Hz: refused, never relabelled",
            audio.sample_rate, expected.sample_rate
        )));
    }
    if audio.channels.len() != expected.microphones {
        return Err(EpisodeError::refused(format!(
            "{} channels recorded for {} microphones",
            audio.channels.len(),
            expected.microphones
        )));
    }
    for c in &mut audio.channels {
        c.resize(expected.clip_samples, 0.0);
    }
    Ok((episode, audio))
}

/// `audio` as a dataset keeps it: through 16-bit PCM and back, so that a fresh recording
/// compares with the dataset's clips as one of them would.
pub fn as_recorded(audio: &Audio) -> Result<Audio, String> {
    decode_wav(&encode_wav(audio, WavFormat::Pcm16)?)
}
