//! WAV files of [`Audio`]: what a dataset stores per episode and what `aurl listen` writes.
//!
//! Writing goes to a temporary file beside the target and is renamed into place only once
//! complete, so a crash never leaves a truncated WAV under the final name and never destroys
//! a file that was already there. Reading names the file and what is wrong with it.

use crate::episode::Audio;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// How samples are stored.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WavFormat {
    /// 16-bit PCM, as the real robot's sound card records (the dataset format).
    #[default]
    Pcm16,
    /// 32-bit float, for the unquantised signal.
    F32,
}

impl std::str::FromStr for WavFormat {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "pcm16" | "i16" => Ok(Self::Pcm16),
            "f32" | "float" => Ok(Self::F32),
            other => Err(format!("unknown WAV format {other:?} (pcm16 or f32)")),
        }
    }
}

#[derive(Debug, Error)]
pub enum WavError {
    #[error("{path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
    /// (The I/O error is part of the message, not a `source`, so that it is said once.)
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
}

fn invalid(path: &Path, reason: impl Into<String>) -> WavError {
    WavError::Invalid {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// Where a file is written before it is renamed to `path`: `.NAME.partial` beside it. Every
/// write-then-rename of the project uses this name, so that whoever resumes knows what an
/// interrupted write left behind.
pub fn partial_path(path: &Path) -> Option<PathBuf> {
    let mut name = std::ffi::OsString::from(".");
    name.push(path.file_name()?);
    name.push(".partial");
    Some(path.with_file_name(name))
}

/// The largest magnitude a 16-bit sample reaches, as a fraction of full scale: samples at or
/// beyond it are clipped.
pub const PCM16_FULL_SCALE: f32 = 32767.0 / 32768.0;

/// Rounds an f32 of magnitude below 2^22 to the nearest integer (ties to even) in plain float
/// arithmetic, by adding and subtracting 1.5 * 2^23: no libm call and no branch, which matters
/// at millions of samples a second (`round` is a libm call on baseline x86-64).
pub fn round_to_integer(x: f32) -> f32 {
    const ROUNDER: f32 = 12_582_912.0;
    (x + ROUNDER) - ROUNDER
}

/// Rounds a sample in [-1, 1] to the nearest of the 65 536 levels of 16-bit PCM, saturating.
pub fn quantize_pcm16(x: f32) -> i16 {
    round_to_integer((x * 32768.0).clamp(-32768.0, 32767.0)) as i16
}

/// Writes `audio` to `path` (write, then rename).
pub fn write_wav(path: &Path, audio: &Audio, format: WavFormat) -> Result<(), WavError> {
    if audio.channels.is_empty() {
        return Err(invalid(path, "audio has no channels"));
    }
    let len = audio.len();
    if let Some((i, c)) = audio
        .channels
        .iter()
        .enumerate()
        .find(|(_, c)| c.len() != len)
    {
        return Err(invalid(
            path,
            format!("channel {i} has {} samples, channel 0 has {len}", c.len()),
        ));
    }
    if let Some(i) = audio
        .channels
        .iter()
        .position(|c| c.iter().any(|x| !x.is_finite()))
    {
        return Err(invalid(
            path,
            format!("channel {i} holds a non-finite sample"),
        ));
    }
    let spec = hound::WavSpec {
        channels: audio.channels.len() as u16,
        sample_rate: audio.sample_rate,
        bits_per_sample: match format {
            WavFormat::Pcm16 => 16,
            WavFormat::F32 => 32,
        },
        sample_format: match format {
            WavFormat::Pcm16 => hound::SampleFormat::Int,
            WavFormat::F32 => hound::SampleFormat::Float,
        },
    };
    let tmp = partial_path(path).ok_or_else(|| invalid(path, "not a file path"))?;
    let io = |error: std::io::Error| WavError::Io {
        path: path.to_path_buf(),
        error,
    };
    let hound_err = |e: hound::Error| match e {
        hound::Error::IoError(e) => io(e),
        other => invalid(path, other.to_string()),
    };
    let result = (|| {
        let mut writer = hound::WavWriter::create(&tmp, spec).map_err(hound_err)?;
        match format {
            WavFormat::Pcm16 => {
                // hound's 16-bit writer buffers the block and writes it at once: some five
                // times faster than a checked write per sample.
                let mut block = writer.get_i16_writer((len * audio.channels.len()) as u32);
                for n in 0..len {
                    for channel in &audio.channels {
                        block.write_sample(quantize_pcm16(channel[n]));
                    }
                }
                block.flush().map_err(hound_err)?;
            }
            WavFormat::F32 => {
                for n in 0..len {
                    for channel in &audio.channels {
                        writer.write_sample(channel[n]).map_err(hound_err)?;
                    }
                }
            }
        }
        writer.finalize().map_err(hound_err)?;
        // Durable before it gets its final name.
        std::fs::File::open(&tmp)
            .and_then(|f| f.sync_all())
            .map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// What a WAV file's header says, checked against the file's size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WavInfo {
    pub sample_rate: u32,
    pub channels: usize,
    /// Samples per channel.
    pub frames: usize,
    pub format: WavFormat,
}

impl WavInfo {
    fn bytes_per_sample(&self) -> usize {
        match self.format {
            WavFormat::Pcm16 => 2,
            WavFormat::F32 => 4,
        }
    }
}

/// Opens a WAV file and checks its header (16-bit PCM or 32-bit float, at least one channel,
/// sample data as long as declared) without reading the samples; returns the header and the
/// reader positioned at the data.
fn open_wav(
    path: &Path,
) -> Result<(WavInfo, hound::WavReader<std::io::BufReader<std::fs::File>>), WavError> {
    let reader = hound::WavReader::open(path).map_err(|e| match e {
        hound::Error::IoError(error) => WavError::Io {
            path: path.to_path_buf(),
            error,
        },
        other => invalid(path, format!("not a readable WAV file: {other}")),
    })?;
    let spec = reader.spec();
    let channels = spec.channels as usize;
    if channels == 0 {
        return Err(invalid(path, "the header declares 0 channels"));
    }
    let format = match (spec.sample_format, spec.bits_per_sample) {
        (hound::SampleFormat::Int, 16) => WavFormat::Pcm16,
        (hound::SampleFormat::Float, 32) => WavFormat::F32,
        (format, bits) => {
            return Err(invalid(
                path,
                format!(
                    "unsupported sample format {format:?} with {bits} bits (16-bit PCM or 32-bit float)"
                ),
            ));
        }
    };
    let info = WavInfo {
        sample_rate: spec.sample_rate,
        channels,
        frames: reader.duration() as usize,
        format,
    };
    let size = info.frames * channels * info.bytes_per_sample();
    let file_size = std::fs::metadata(path)
        .map_err(|error| WavError::Io {
            path: path.to_path_buf(),
            error,
        })?
        .len();
    if size as u64 > file_size {
        return Err(invalid(
            path,
            format!(
                "truncated: the header declares {} frames x {channels} channels ({size} bytes of samples), the file has {file_size} bytes",
                info.frames
            ),
        ));
    }
    Ok((info, reader))
}

/// A WAV file's header, checked as [`read_wav`] checks it, without reading the samples.
pub fn probe_wav(path: &Path) -> Result<WavInfo, WavError> {
    open_wav(path).map(|(info, _)| info)
}

/// Reads a WAV file (16-bit PCM or 32-bit float) into [`Audio`] with samples in [-1, 1]; the
/// channels are named `ch0`, `ch1`, ... (a WAV file does not name them).
pub fn read_wav(path: &Path) -> Result<Audio, WavError> {
    let (info, reader) = open_wav(path)?;
    let (channels, declared) = (info.channels, info.frames);
    // hound has parsed the header and stopped at the data; decoding the data chunk in one
    // read is some ten times faster than its per-sample iterator.
    let mut data = vec![0u8; declared * channels * info.bytes_per_sample()];
    std::io::Read::read_exact(&mut reader.into_inner(), &mut data).map_err(|e| {
        invalid(
            path,
            format!(
                "truncated sample data (the header declares {declared} frames x {channels} channels): {e}"
            ),
        )
    })?;
    // Decoded straight into the channels, frame by frame.
    let mut out = vec![Vec::with_capacity(declared); channels];
    let width = info.bytes_per_sample();
    for frame in data.chunks_exact(width * channels) {
        for (c, b) in out.iter_mut().zip(frame.chunks_exact(width)) {
            c.push(match info.format {
                WavFormat::Pcm16 => f32::from(i16::from_le_bytes([b[0], b[1]])) / 32768.0,
                WavFormat::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            });
        }
    }
    // (16-bit samples are always finite.)
    if info.format == WavFormat::F32 {
        for (c, x) in out.iter().enumerate() {
            if let Some(i) = x.iter().position(|v| !v.is_finite()) {
                return Err(invalid(
                    path,
                    format!("sample {i} of channel {c} is not finite"),
                ));
            }
        }
    }
    Ok(Audio {
        sample_rate: info.sample_rate,
        channel_names: (0..channels).map(|c| format!("ch{c}")).collect(),
        channels: out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tone() -> Audio {
        let n = 4410;
        let ch = |f: f32| {
            (0..n)
                .map(|i| 0.5 * (std::f32::consts::TAU * f * i as f32 / 44100.0).sin())
                .collect()
        };
        Audio {
            sample_rate: 44100,
            channel_names: vec!["a".into(), "b".into()],
            channels: vec![ch(440.0), ch(1000.0)],
        }
    }

    #[test]
    fn pcm16_round_trip_is_within_half_a_level_and_f32_is_exact() {
        let dir = std::env::temp_dir().join(format!("aurl-wav-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let audio = tone();
        let path = dir.join("t16.wav");
        write_wav(&path, &audio, WavFormat::Pcm16).unwrap();
        let back = read_wav(&path).unwrap();
        assert_eq!(back.sample_rate, 44100);
        assert_eq!(back.channels.len(), 2);
        for (a, b) in audio.channels.iter().zip(&back.channels) {
            assert_eq!(a.len(), b.len());
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() <= 0.5 / 32768.0 + 1e-7);
            }
        }
        let path = dir.join("t32.wav");
        write_wav(&path, &audio, WavFormat::F32).unwrap();
        assert_eq!(read_wav(&path).unwrap().channels, audio.channels);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_truncated_file_is_an_error_naming_it_and_a_failed_write_keeps_the_old_file() {
        let dir = std::env::temp_dir().join(format!("aurl-wav-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("clip.wav");
        write_wav(&path, &tone(), WavFormat::Pcm16).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let cut = dir.join("cut.wav");
        std::fs::write(&cut, &bytes[..bytes.len() - 1001]).unwrap();
        let err = read_wav(&cut).unwrap_err().to_string();
        assert!(err.contains("cut.wav"), "{err}");
        std::fs::write(&cut, b"RIFF....not a wave").unwrap();
        assert!(read_wav(&cut).unwrap_err().to_string().contains("cut.wav"));
        // A non-finite sample refuses the write and leaves the good file as it was.
        let mut bad = tone();
        bad.channels[1][7] = f32::NAN;
        let err = write_wav(&path, &bad, WavFormat::Pcm16).unwrap_err();
        assert!(err.to_string().contains("channel 1"), "{err}");
        assert_eq!(std::fs::read(&path).unwrap(), bytes);
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            2,
            "no partial file left"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn quantization_saturates_at_full_scale() {
        assert_eq!(quantize_pcm16(1.5), i16::MAX);
        assert_eq!(quantize_pcm16(-1.5), i16::MIN);
        assert_eq!(quantize_pcm16(0.5), 16384);
    }
}
