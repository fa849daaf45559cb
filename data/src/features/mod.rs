//! Audio features: a recording in, a `microphones x mels x frames` mel spectrogram out, by one
//! of two named presets (the paper's and its authors' code's), never a mix:
//!
//! - `paper`: clip or zero-pad to 4 s, resample to 11 kHz, STFT window 400 hop 160, 16 HTK mel
//!   bands at the signal's rate, power 2.
//! - `reference-code`: what the authors' code did: keep the task's first 100 000 (rattling,
//!   shaking) or 90 000 samples at 44.1 kHz, zero-pad to that, resample to 11 000 Hz, STFT 400
//!   hop 200 divided by the window's norm ("normalized"), 16 HTK mel bands from a filterbank
//!   built for 44 100 Hz although the signal is at 11 kHz (its quirk, a flag here), power 2.
//!
//! The spectrogram and filterbank follow torchaudio's `MelSpectrogram` exactly (checked
//! against it in `tests/mel_reference.rs`); the resampler is rubato's band-limited FFT
//! resampler, not torchaudio's windowed sinc, so the whole chain is close to the reference
//! code's but not equal to it.

pub mod cache;
mod level;
pub mod mel;
pub mod resample;
pub mod stats;
pub mod stft;

pub use cache::{CacheStatus, FeatureCache, load_or_build};
pub use mel::{Filterbank, MelNorm, MelScale};
pub use resample::{ResampleError, resample};
pub use stats::{ChannelStats, Moments};
pub use stft::{Normalization, Stft, StftConfig};

use aurl_gym::{Audio, TaskSpec};
use serde::{Deserialize, Serialize};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum FeatureError {
    #[error(transparent)]
    Resample(#[from] ResampleError),
    #[error(transparent)]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("{0}")]
    Input(String),
}

/// How long a clip is before resampling.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClipLength {
    /// This many seconds at the recording's rate.
    Seconds(f64),
    /// The task's `reference_clip_samples` (the reference code's per-task lengths).
    ReferencePerTask,
}

/// The mel filterbank's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MelConfig {
    pub n_mels: usize,
    pub f_min: f64,
    /// Top of the bank, Hz; `None`: half the filterbank's rate.
    pub f_max: Option<f64>,
    /// The rate the filterbank is built for; `None`: the signal's. The reference code's quirk
    /// is `Some(44100)` for an 11 kHz signal.
    pub filterbank_rate: Option<u32>,
    pub scale: MelScale,
    pub norm: MelNorm,
}

/// A named, complete recipe for features.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Preset {
    pub name: String,
    pub clip: ClipLength,
    /// Rate the clip is resampled to, Hz.
    pub rate: u32,
    pub stft: StftConfig,
    pub mel: MelConfig,
    /// `Some(floor)`: natural log of max(value, floor); `None`: the mel energies as they are.
    pub log_floor: Option<f64>,
}

/// The presets' names, as the command line takes them.
pub const PRESETS: [&str; 2] = ["paper", "reference-code"];

impl Preset {
    pub fn paper() -> Self {
        Self {
            name: "paper".into(),
            clip: ClipLength::Seconds(4.0),
            rate: 11_000,
            stft: StftConfig {
                n_fft: 400,
                win_length: 400,
                hop: 160,
                center: true,
                normalization: Normalization::None,
                power: 2.0,
            },
            mel: MelConfig {
                n_mels: 16,
                f_min: 0.0,
                f_max: None,
                filterbank_rate: None,
                scale: MelScale::Htk,
                norm: MelNorm::None,
            },
            log_floor: None,
        }
    }

    pub fn reference_code() -> Self {
        Self {
            name: "reference-code".into(),
            clip: ClipLength::ReferencePerTask,
            rate: 11_000,
            stft: StftConfig {
                hop: 200,
                normalization: Normalization::Window,
                ..Self::paper().stft
            },
            mel: MelConfig {
                filterbank_rate: Some(44_100),
                ..Self::paper().mel
            },
            log_floor: None,
        }
    }

    /// A preset by name (`PRESETS`).
    pub fn named(name: &str) -> Result<Self, FeatureError> {
        match name {
            "paper" => Ok(Self::paper()),
            "reference-code" | "reference" => Ok(Self::reference_code()),
            other => Err(FeatureError::Input(format!(
                "unknown feature preset {other:?}; the presets are {}",
                PRESETS.join(", ")
            ))),
        }
    }

    /// Samples a clip of `task` keeps at `recording_rate` before resampling.
    pub fn clip_samples(&self, task: &TaskSpec, recording_rate: u32) -> usize {
        match self.clip {
            ClipLength::Seconds(s) => (s * f64::from(recording_rate)).round() as usize,
            ClipLength::ReferencePerTask => task.reference_clip_samples,
        }
    }
}

/// A mel spectrogram for signals at one rate: the STFT and the filterbank, planned once.
pub struct MelSpectrogram {
    stft: Stft,
    filterbank: Filterbank,
    log_floor: Option<f64>,
}

impl MelSpectrogram {
    /// For signals at `rate` Hz.
    pub fn new(stft: StftConfig, mel: &MelConfig, rate: u32, log_floor: Option<f64>) -> Self {
        let stft = Stft::new(stft);
        let fb_rate = mel.filterbank_rate.unwrap_or(rate);
        let f_max = mel.f_max.unwrap_or(f64::from(fb_rate / 2));
        let filterbank = Filterbank::new(
            stft.bins(),
            mel.f_min,
            f_max,
            mel.n_mels,
            fb_rate,
            mel.scale,
            mel.norm,
        );
        Self {
            stft,
            filterbank,
            log_floor,
        }
    }

    pub fn n_mels(&self) -> usize {
        self.filterbank.n_mels()
    }

    pub fn frames(&self, len: usize) -> usize {
        self.stft.frames(len)
    }

    /// The `n_mels x frames` spectrogram of `signal` into `out` (row-major).
    pub fn compute_into(&self, signal: &[f32], out: &mut [f32]) -> Result<(), FeatureError> {
        if !self.stft.accepts(signal.len()) {
            return Err(FeatureError::Input(format!(
                "a signal of {} samples is too short for an STFT of {}",
                signal.len(),
                self.stft.config().n_fft
            )));
        }
        let frames = self.frames(signal.len());
        assert_eq!(
            out.len(),
            self.n_mels() * frames,
            "output of n_mels x frames"
        );
        let mut bands = vec![0.0; self.n_mels()];
        self.stft.for_each_frame(signal, |t, spectrum| {
            self.filterbank.apply(spectrum, &mut bands);
            for (m, &v) in bands.iter().enumerate() {
                let v = match self.log_floor {
                    Some(floor) => v.max(floor).ln(),
                    None => v,
                };
                out[m * frames + t] = v as f32;
            }
        });
        Ok(())
    }

    pub fn compute(&self, signal: &[f32]) -> Result<Vec<f32>, FeatureError> {
        let mut out = vec![0.0; self.n_mels() * self.frames(signal.len())];
        self.compute_into(signal, &mut out)?;
        Ok(out)
    }
}

/// A preset bound to a task: clip length, resampling and spectrogram, for its recordings.
pub struct Extractor {
    preset: Preset,
    channels: usize,
    clip_samples: usize,
    recording_rate: u32,
    mel: MelSpectrogram,
    resampled_len: usize,
}

impl Extractor {
    pub fn new(preset: &Preset, task: &TaskSpec, recording_rate: u32) -> Self {
        let clip_samples = preset.clip_samples(task, recording_rate);
        let resampled_len = if recording_rate == preset.rate {
            clip_samples
        } else {
            (clip_samples as u64 * u64::from(preset.rate)).div_ceil(u64::from(recording_rate))
                as usize
        };
        Self {
            preset: preset.clone(),
            channels: task.channels(),
            clip_samples,
            recording_rate,
            mel: MelSpectrogram::new(preset.stft, &preset.mel, preset.rate, preset.log_floor),
            resampled_len,
        }
    }

    pub fn preset(&self) -> &Preset {
        &self.preset
    }

    /// The features' shape: microphones, mel bands, frames.
    pub fn shape(&self) -> [usize; 3] {
        [
            self.channels,
            self.mel.n_mels(),
            self.mel.frames(self.resampled_len),
        ]
    }

    /// The features of one recording (`shape()`, row-major): its channels clipped or
    /// zero-padded to the preset's length, resampled, and transformed.
    pub fn extract(&self, audio: &Audio) -> Result<Vec<f32>, FeatureError> {
        if audio.sample_rate != self.recording_rate {
            return Err(FeatureError::Input(format!(
                "a recording at {} Hz; these features are for {} Hz",
                audio.sample_rate, self.recording_rate
            )));
        }
        if audio.channels.len() != self.channels {
            return Err(FeatureError::Input(format!(
                "{} channels; the task has {} microphones",
                audio.channels.len(),
                self.channels
            )));
        }
        let clipped: Vec<Vec<f32>> = audio
            .channels
            .iter()
            .map(|c| {
                let mut c = c[..c.len().min(self.clip_samples)].to_vec();
                c.resize(self.clip_samples, 0.0);
                c
            })
            .collect();
        let resampled = resample(&clipped, self.recording_rate, self.preset.rate)?;
        let [channels, n_mels, frames] = self.shape();
        let mut out = vec![0.0; channels * n_mels * frames];
        for (c, signal) in resampled.iter().enumerate() {
            if signal.len() != self.resampled_len {
                return Err(FeatureError::Input(format!(
                    "the resampler gave {} samples, {} expected",
                    signal.len(),
                    self.resampled_len
                )));
            }
            self.mel.compute_into(
                signal,
                &mut out[c * n_mels * frames..(c + 1) * n_mels * frames],
            )?;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aurl_gym::TaskId;

    #[test]
    fn presets_give_the_reference_codes_shapes() {
        let reference = Preset::reference_code();
        for (task, shape) in [
            (TaskId::Swatting, [2, 16, 113]),
            (TaskId::StrikingHorizontal, [2, 16, 113]),
            (TaskId::Rattling, [1, 16, 125]),
        ] {
            let e = Extractor::new(&reference, &task.spec(), 44_100);
            assert_eq!(e.shape(), shape, "{task:?}");
        }
        let paper = Extractor::new(&Preset::paper(), &TaskId::Shaking.spec(), 44_100);
        assert_eq!(paper.shape(), [1, 16, 276]);
        assert!(
            Preset::named("mfcc")
                .unwrap_err()
                .to_string()
                .contains("paper")
        );
    }

    #[test]
    fn extraction_checks_its_input_and_fills_the_shape() {
        let spec = TaskId::Swatting.spec();
        let e = Extractor::new(&Preset::reference_code(), &spec, 44_100);
        let tone: Vec<f32> = (0..50_000).map(|i| (i as f32 * 0.05).sin() * 0.1).collect();
        let audio = Audio {
            sample_rate: 44_100,
            channel_names: vec!["a".into(), "b".into()],
            channels: vec![tone.clone(), tone],
        };
        let f = e.extract(&audio).unwrap();
        assert_eq!(f.len(), 2 * 16 * 113);
        assert!(f.iter().all(|v| v.is_finite() && *v >= 0.0));
        let mono = Audio {
            channels: vec![audio.channels[0].clone()],
            channel_names: vec!["a".into()],
            ..audio.clone()
        };
        assert!(
            e.extract(&mono)
                .unwrap_err()
                .to_string()
                .contains("2 microphones")
        );
        let slow = Audio {
            sample_rate: 48_000,
            ..audio
        };
        assert!(
            e.extract(&slow)
                .unwrap_err()
                .to_string()
                .contains("48000 Hz")
        );
    }
}
