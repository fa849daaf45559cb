//! A recording as a model will hear it, checked before anything is computed from it.
//!
//! A model was trained on recordings of one rate, microphone count and length (its dataset's),
//! and what it says about anything else is not what it learned. So a WAV handed to a model is
//! read in this order: the header's channel count and rate are checked against the model's
//! before a sample is read; only the frames the model needs are read (a one-hour file costs
//! four seconds of memory); every sample must be finite and within full scale (|x| <= 1), the
//! range of the WAV formats a dataset holds, and what a sound card can record. A different
//! rate or length is refused unless the caller allows it (`aurl predict --resample`, `--fit`),
//! and then the change is reported beside the result ([`Adjustments`]), never made silently.
//!
//! Dataset recordings ([`read_dataset_recording`]) allow no change: they must be exactly what
//! the dataset's metadata says.

use crate::dataset::Metadata;
use crate::features::resample::{RATES, resample};
use crate::record::Expected;
use aurl_gym::{Audio, WavError, WavInfo, read_wav_with};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum RecordingError {
    #[error(transparent)]
    Wav(#[from] WavError),
    #[error("{path}: {reason}")]
    Samples { path: PathBuf, reason: String },
    #[error("{path}: {source}")]
    Resample {
        path: PathBuf,
        #[source]
        source: crate::features::ResampleError,
    },
}

/// What a model's recordings were: the rate, the microphones and the length of its dataset's
/// clips.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecordingFormat {
    pub sample_rate: u32,
    pub channels: usize,
    /// Samples per channel.
    pub frames: usize,
}

impl From<&Expected> for RecordingFormat {
    fn from(e: &Expected) -> Self {
        RecordingFormat {
            sample_rate: e.sample_rate,
            channels: e.microphones,
            frames: e.clip_samples,
        }
    }
}

impl From<&Metadata> for RecordingFormat {
    fn from(m: &Metadata) -> Self {
        RecordingFormat {
            sample_rate: m.sample_rate,
            channels: m.microphones.len(),
            frames: m.clip_samples,
        }
    }
}

/// The changes a caller allows to fit a recording to a model's format.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Allowed {
    /// Another rate (within the resampler's [`RATES`]) is resampled to the model's.
    pub resample: bool,
    /// Another length is cut, or padded with silence at its end, to the model's.
    pub fit_length: bool,
}

/// What a recording was and what was done to it before the model heard it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Adjustments {
    /// The recording's rate, Hz, and its length in its own samples.
    pub sample_rate: u32,
    pub frames: usize,
    /// Resampled from its rate to the model's (`None`: it was the model's).
    pub resampled_from: Option<u32>,
    /// Samples of silence added at its end, in the recording's rate.
    pub padded_frames: usize,
    /// Samples cut from its end (never read), in the recording's rate.
    pub trimmed_frames: usize,
}

/// Every sample finite and within full scale: the first offending one is named.
pub fn check_full_scale(channels: &[Vec<f32>]) -> Result<(), String> {
    for (c, channel) in channels.iter().enumerate() {
        if let Some(i) = channel.iter().position(|x| x.is_nan() || x.abs() > 1.0) {
            return Err(format!(
                "sample {i} of channel {c} is {}: samples must be finite and within full scale (-1 to 1)",
                channel[i]
            ));
        }
    }
    Ok(())
}

/// The recording's length at its own rate that covers the model's clip.
fn frames_at(rate: u32, format: &RecordingFormat) -> usize {
    (format.frames as u128 * u128::from(rate)).div_ceil(u128::from(format.sample_rate)) as usize
}

fn seconds(frames: usize, rate: u32) -> f64 {
    frames as f64 / f64::from(rate)
}

/// Reads the WAV at `path` for a model trained on `format`, changing only what `allowed`
/// allows, and says what was changed.
pub fn read_for_model(
    path: &Path,
    format: &RecordingFormat,
    allowed: Allowed,
) -> Result<(Audio, Adjustments), RecordingError> {
    let check = |info: &WavInfo| -> Result<usize, String> {
        if info.channels != format.channels {
            return Err(format!(
                "{} channels; the model was trained on {} microphones",
                info.channels, format.channels
            ));
        }
        if info.sample_rate != format.sample_rate {
            if !allowed.resample {
                return Err(format!(
                    "recorded at {} Hz; the model was trained on {} Hz recordings (allow resampling to use it: `aurl predict --resample`)",
                    info.sample_rate, format.sample_rate
                ));
            }
            if !RATES.contains(&info.sample_rate) {
                return Err(format!(
                    "recorded at {} Hz, outside the rates that can be resampled ({}-{} Hz)",
                    info.sample_rate,
                    RATES.start(),
                    RATES.end()
                ));
            }
        }
        if info.frames == 0 {
            return Err("it holds no samples".into());
        }
        let needed = frames_at(info.sample_rate, format);
        if info.frames != needed && !allowed.fit_length {
            return Err(format!(
                "{} samples ({:.3} s); the model was trained on {:.3} s clips ({} samples at {} Hz) (allow cutting or padding to use it: `aurl predict --fit`)",
                info.frames,
                seconds(info.frames, info.sample_rate),
                seconds(format.frames, format.sample_rate),
                needed,
                info.sample_rate
            ));
        }
        Ok(needed)
    };
    let (mut audio, info) = read_wav_with(path, check)?;
    let samples = |reason| RecordingError::Samples {
        path: path.to_path_buf(),
        reason,
    };
    check_full_scale(&audio.channels).map_err(samples)?;
    let needed = frames_at(info.sample_rate, format);
    let adjustments = Adjustments {
        sample_rate: info.sample_rate,
        frames: info.frames,
        resampled_from: (info.sample_rate != format.sample_rate).then_some(info.sample_rate),
        padded_frames: needed.saturating_sub(info.frames),
        trimmed_frames: info.frames.saturating_sub(needed),
    };
    for channel in &mut audio.channels {
        channel.resize(needed, 0.0);
    }
    if adjustments.resampled_from.is_some() {
        audio.channels =
            resample(&audio.channels, info.sample_rate, format.sample_rate).map_err(|source| {
                RecordingError::Resample {
                    path: path.to_path_buf(),
                    source,
                }
            })?;
        audio.sample_rate = format.sample_rate;
        // The resampled length rounds up; the model's clip is exact.
        for channel in &mut audio.channels {
            channel.resize(format.frames, 0.0);
        }
    }
    Ok((audio, adjustments))
}

/// Reads a dataset's recording, which must be exactly what the dataset's metadata says
/// (`format`): checked from the header before the samples are read, then sample by sample.
pub fn read_dataset_recording(
    path: &Path,
    format: &RecordingFormat,
) -> Result<Audio, RecordingError> {
    read_for_model(path, format, Allowed::default()).map(|(audio, _)| audio)
}

#[cfg(test)]
mod tests {
    use super::*;
    use aurl_gym::{WavFormat, write_wav};

    fn format() -> RecordingFormat {
        RecordingFormat {
            sample_rate: 44_100,
            channels: 2,
            frames: 4_410,
        }
    }

    /// A fresh directory of this test's own.
    fn scratch(test: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("aurl-recording-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn wav(dir: &Path, name: &str, rate: u32, channels: usize, frames: usize) -> PathBuf {
        let path = dir.join(name);
        let audio = Audio {
            sample_rate: rate,
            channel_names: vec![String::new(); channels],
            channels: (0..channels)
                .map(|c| {
                    (0..frames)
                        .map(|i| 0.5 * ((i + c) as f32 * 0.01).sin())
                        .collect()
                })
                .collect(),
        };
        write_wav(&path, &audio, WavFormat::F32).unwrap();
        path
    }

    #[test]
    fn the_models_format_passes_unchanged_and_every_change_is_refused_unless_allowed() {
        let dir = scratch("changes");
        let ok = wav(&dir, "ok.wav", 44_100, 2, 4_410);
        let (audio, adj) = read_for_model(&ok, &format(), Allowed::default()).unwrap();
        assert_eq!((audio.len(), audio.sample_rate), (4_410, 44_100));
        assert_eq!(
            (adj.resampled_from, adj.padded_frames, adj.trimmed_frames),
            (None, 0, 0)
        );

        // Row by row: the file (name, rate, frames), the flag its refusal names, what the
        // permission allows, and what it reports (resampled from, padded, trimmed).
        let rows = [
            ("short.wav", 44_100, 10, "--fit", fit(), (None, 4_400, 0)),
            (
                "long.wav",
                44_100,
                44_100,
                "--fit",
                fit(),
                (None, 0, 39_690),
            ),
            (
                "8k.wav",
                8_000,
                800,
                "--resample",
                resample_only(),
                (Some(8_000), 0, 0),
            ),
            (
                "8k-short.wav",
                8_000,
                80,
                "--resample",
                both(),
                (Some(8_000), 720, 0),
            ),
        ];
        for (name, rate, frames, flag, allowed, (from, padded, trimmed)) in rows {
            let path = wav(&dir, name, rate, 2, frames);
            let err = read_for_model(&path, &format(), Allowed::default())
                .unwrap_err()
                .to_string();
            assert!(err.contains(name) && err.contains(flag), "{name}: {err}");
            let (audio, adj) = read_for_model(&path, &format(), allowed).unwrap();
            assert_eq!((audio.len(), audio.sample_rate), (4_410, 44_100), "{name}");
            assert_eq!(
                (adj.resampled_from, adj.padded_frames, adj.trimmed_frames),
                (from, padded, trimmed),
                "{name}"
            );
            assert_eq!((adj.sample_rate, adj.frames), (rate, frames), "{name}");
        }
        // The channel count is never adapted, and is checked before the samples are read.
        let mono = wav(&dir, "mono.wav", 44_100, 1, 4_410);
        let err = read_for_model(&mono, &format(), both()).unwrap_err();
        assert!(err.to_string().contains("2 microphones"), "{err}");
    }

    fn fit() -> Allowed {
        Allowed {
            fit_length: true,
            ..Allowed::default()
        }
    }

    fn resample_only() -> Allowed {
        Allowed {
            resample: true,
            ..Allowed::default()
        }
    }

    fn both() -> Allowed {
        Allowed {
            resample: true,
            fit_length: true,
        }
    }

    #[test]
    fn rates_at_the_resamplers_bounds_are_taken_and_beyond_them_refused() {
        let dir = scratch("rates");
        for (rate, ok) in [
            (7_999, false),
            (8_000, true),
            (384_000, true),
            (384_001, false),
            (u32::MAX, false),
        ] {
            // Written at 44.1 kHz, then the header's rate (and byte rate) fields say `rate` (a
            // writer would overflow its byte rate at the extremes).
            let path = wav(&dir, &format!("{rate}.wav"), 44_100, 2, 4);
            let mut bytes = std::fs::read(&path).unwrap();
            let block_align = u32::from(u16::from_le_bytes([bytes[32], bytes[33]]));
            bytes[24..28].copy_from_slice(&rate.to_le_bytes());
            bytes[28..32].copy_from_slice(&rate.wrapping_mul(block_align).to_le_bytes());
            std::fs::write(&path, bytes).unwrap();
            let got = read_for_model(&path, &format(), both());
            assert_eq!(got.is_ok(), ok, "{rate} Hz: {:?}", got.err());
        }
    }

    #[test]
    fn samples_beyond_full_scale_or_not_finite_are_named() {
        for (value, ok) in [
            (1.0f32, true),
            (-1.0, true),
            (1.000_001, false),
            (1e30, false),
            (1e38, false),
            (f32::MAX, false),
            (f32::INFINITY, false),
            (f32::NAN, false),
        ] {
            let mut channels = vec![vec![0.0f32; 100]; 2];
            channels[1][42] = value;
            let got = check_full_scale(&channels);
            assert_eq!(got.is_ok(), ok, "{value}");
            if let Err(e) = got {
                assert!(e.contains("sample 42 of channel 1"), "{e}");
            }
        }
    }
}
