//! WAV files of [`Audio`]: what a dataset stores per episode and what `aurl listen` writes.
//!
//! A WAV is encoded in memory ([`encode_wav`]) and written to a temporary file beside the
//! target, synced, then renamed into place ([`write_atomic`]), so a crash never leaves a
//! truncated WAV under the final name and never destroys a file that was already there; the
//! caller can checksum the very bytes that were written. Reading ([`decode_wav`],
//! [`read_wav`]) names the file and what is wrong with it.

use crate::episode::Audio;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use thiserror::Error;

/// How samples are stored.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WavFormat {
    /// 16-bit PCM, as the real robot's sound card records (the dataset format).
    #[default]
    #[serde(alias = "i16")]
    Pcm16,
    /// 32-bit float, for the unquantised signal.
    #[serde(alias = "float")]
    F32,
}

impl WavFormat {
    /// Bytes of one sample of one channel.
    pub fn bytes_per_sample(self) -> usize {
        match self {
            WavFormat::Pcm16 => 2,
            WavFormat::F32 => 4,
        }
    }
}

/// By serde's names (`pcm16`, alias `i16`; `f32`, alias `float`).
impl std::str::FromStr for WavFormat {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        crate::parse_name(s)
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

/// Where a file is written before it is renamed to `path`: `.NAME.PID-N.partial` beside it,
/// unique to this process and write, so that two writers never share (or delete) each other's
/// temporaries. Every write-then-rename of the project uses this name, so that whoever resumes
/// knows what an interrupted write left behind (`.*.partial`).
pub fn partial_path(path: &Path) -> Option<PathBuf> {
    static WRITES: AtomicU64 = AtomicU64::new(0);
    let n = WRITES.fetch_add(1, Ordering::Relaxed);
    let mut name = std::ffi::OsString::from(".");
    name.push(path.file_name()?);
    name.push(format!(".{}-{n}.partial", std::process::id()));
    Some(path.with_file_name(name))
}

/// Whether a file name is one [`partial_path`] makes.
pub fn is_partial_name(name: &str) -> bool {
    name.starts_with('.') && name.ends_with(".partial")
}

/// Writes `bytes` to `path` through a temporary file in the same directory, synced, then
/// renamed: readers see the old file or the whole new one, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_renamed(path, bytes, true)
}

/// [`write_atomic`] without the sync: readers still see the old file or the whole new one, but
/// after a power loss the file may be empty or short. For writers that sync the filesystem
/// themselves, in the background, and verify what they find on resuming (the collector).
pub fn write_atomic_unsynced(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_renamed(path, bytes, false)
}

fn write_renamed(path: &Path, bytes: &[u8], sync: bool) -> std::io::Result<()> {
    let tmp = partial_path(path)
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file path"))?;
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        if sync {
            file.sync_all()?;
        }
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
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

/// The bytes of `audio` as a WAV file: the audio must have at least one channel, channels of
/// one length, and finite samples.
pub fn encode_wav(audio: &Audio, format: WavFormat) -> Result<Vec<u8>, String> {
    if audio.channels.is_empty() {
        return Err("audio has no channels".into());
    }
    let channels = u16::try_from(audio.channels.len()).map_err(|_| {
        format!(
            "{} channels; a WAV holds at most 65535",
            audio.channels.len()
        )
    })?;
    let len = audio.len();
    if let Some((i, c)) = audio
        .channels
        .iter()
        .enumerate()
        .find(|(_, c)| c.len() != len)
    {
        return Err(format!(
            "channel {i} has {} samples, channel 0 has {len}",
            c.len()
        ));
    }
    if let Some(i) = audio
        .channels
        .iter()
        .position(|c| c.iter().any(|x| !x.is_finite()))
    {
        return Err(format!("channel {i} holds a non-finite sample"));
    }
    let width = format.bytes_per_sample();
    let data_bytes = len
        .checked_mul(audio.channels.len() * width)
        .and_then(|n| u32::try_from(n).ok())
        .filter(|&n| n <= u32::MAX - 44)
        .ok_or_else(|| format!("{len} samples x {channels} channels do not fit a WAV file"))?;
    let spec = hound::WavSpec {
        channels,
        sample_rate: audio.sample_rate,
        bits_per_sample: (width * 8) as u16,
        sample_format: match format {
            WavFormat::Pcm16 => hound::SampleFormat::Int,
            WavFormat::F32 => hound::SampleFormat::Float,
        },
    };
    let mut bytes = Vec::with_capacity(data_bytes as usize + 64);
    let result = (|| -> Result<(), hound::Error> {
        let mut writer = hound::WavWriter::new(std::io::Cursor::new(&mut bytes), spec)?;
        match format {
            WavFormat::Pcm16 => {
                // hound's 16-bit writer buffers the block and writes it at once: some five
                // times faster than a checked write per sample.
                let mut block = writer.get_i16_writer(data_bytes / 2);
                for n in 0..len {
                    for channel in &audio.channels {
                        block.write_sample(quantize_pcm16(channel[n]));
                    }
                }
                block.flush()?;
            }
            WavFormat::F32 => {
                for n in 0..len {
                    for channel in &audio.channels {
                        writer.write_sample(channel[n])?;
                    }
                }
            }
        }
        writer.finalize()
    })();
    result.map_err(|e| e.to_string())?;
    Ok(bytes)
}

/// The size in bytes of the file [`encode_wav`] writes for `frames` samples on each of
/// `channels` channels: hound's header (44 bytes, or 68 for WAVE_FORMAT_EXTENSIBLE beyond two
/// channels or 16 bits), measured by encoding an empty clip, and the samples.
pub fn wav_file_bytes(channels: usize, frames: usize, format: WavFormat) -> u64 {
    let empty = Audio {
        sample_rate: 44_100,
        channel_names: vec![String::new(); channels],
        channels: vec![Vec::new(); channels],
    };
    let header = encode_wav(&empty, format).map_or(0, |b| b.len() as u64);
    header + frames as u64 * channels as u64 * format.bytes_per_sample() as u64
}

/// Writes `audio` to `path` (encode, write, then rename).
pub fn write_wav(path: &Path, audio: &Audio, format: WavFormat) -> Result<(), WavError> {
    let bytes = encode_wav(audio, format).map_err(|reason| invalid(path, reason))?;
    write_atomic(path, &bytes).map_err(|error| WavError::Io {
        path: path.to_path_buf(),
        error,
    })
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
        self.format.bytes_per_sample()
    }
}

/// Parses and checks a WAV header (16-bit PCM or 32-bit float, at least one channel, sample
/// data as long as declared within the `size` bytes of the whole file) from `reader`, leaving
/// it at the sample data.
fn parse_header<R: std::io::Read>(
    reader: R,
    size: u64,
) -> Result<(WavInfo, hound::WavReader<R>), String> {
    // A canonical header is 44 bytes; hound's "Failed to read enough bytes" would not say that.
    const HEADER_BYTES: u64 = 44;
    let reader = hound::WavReader::new(reader).map_err(|e| match e {
        _ if size < HEADER_BYTES => {
            format!(
                "{size} bytes: too short for a WAV file (its header alone takes {HEADER_BYTES})"
            )
        }
        hound::Error::IoError(error) => error.to_string(),
        other => format!("not a readable WAV file ({size} bytes): {other}"),
    })?;
    let spec = reader.spec();
    let channels = spec.channels as usize;
    if channels == 0 {
        return Err("the header declares 0 channels".into());
    }
    let format = match (spec.sample_format, spec.bits_per_sample) {
        (hound::SampleFormat::Int, 16) => WavFormat::Pcm16,
        (hound::SampleFormat::Float, 32) => WavFormat::F32,
        (format, bits) => {
            return Err(format!(
                "unsupported sample format {format:?} with {bits} bits (16-bit PCM or 32-bit float)"
            ));
        }
    };
    let info = WavInfo {
        sample_rate: spec.sample_rate,
        channels,
        frames: reader.duration() as usize,
        format,
    };
    if info.sample_rate == 0 {
        return Err("the header declares a sample rate of 0 Hz".into());
    }
    let data = info.frames as u64 * channels as u64 * info.bytes_per_sample() as u64;
    if data > size {
        return Err(format!(
            "truncated: the header declares {} frames x {channels} channels ({data} bytes of samples), the file has {size} bytes",
            info.frames
        ));
    }
    Ok((info, reader))
}

/// A WAV file's header, checked as [`read_wav`] checks it, without reading the samples.
pub fn probe_wav(path: &Path) -> Result<WavInfo, WavError> {
    let io = |error| WavError::Io {
        path: path.to_path_buf(),
        error,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    parse_header(std::io::BufReader::new(file), size)
        .map(|(info, _)| info)
        .map_err(|reason| invalid(path, reason))
}

/// Reads a WAV file (16-bit PCM or 32-bit float) into [`Audio`], as [`decode_wav`] does, reading
/// only its header and the sample data it declares (whatever chunks follow).
pub fn read_wav(path: &Path) -> Result<Audio, WavError> {
    read_wav_with(path, |_| Ok(usize::MAX)).map(|(audio, _)| audio)
}

/// Reads a WAV file's header, lets `frames_to_read` check it (the channel count, the rate)
/// before any sample is read and say how many frames to read from the start, then reads at
/// most that many: a caller that needs four seconds of a one-hour file reads four seconds.
/// A refusal from `frames_to_read` becomes the error, naming the file.
pub fn read_wav_with(
    path: &Path,
    frames_to_read: impl FnOnce(&WavInfo) -> Result<usize, String>,
) -> Result<(Audio, WavInfo), WavError> {
    use std::io::Read;
    let io = |error| WavError::Io {
        path: path.to_path_buf(),
        error,
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    // Unbuffered, so that hound leaves the file exactly at the sample data.
    let (info, _) = parse_header(&mut file, size).map_err(|reason| invalid(path, reason))?;
    let frames = frames_to_read(&info)
        .map_err(|reason| invalid(path, reason))?
        .min(info.frames);
    let data_len = frames * info.channels * info.bytes_per_sample();
    let mut data = vec![0u8; data_len];
    file.read_exact(&mut data).map_err(|e| {
        invalid(
            path,
            format!(
                "truncated sample data (the header declares {} frames x {} channels): {e}",
                info.frames, info.channels
            ),
        )
    })?;
    let audio = decode_samples(&info, &data).map_err(|reason| invalid(path, reason))?;
    Ok((audio, info))
}

/// Decodes the bytes of a WAV file (16-bit PCM or 32-bit float) into [`Audio`] with samples in
/// [-1, 1]; the channels are named `ch0`, `ch1`, ... (a WAV file does not name them). Reading
/// the bytes first lets a caller checksum exactly what it decodes.
pub fn decode_wav(bytes: &[u8]) -> Result<Audio, String> {
    let (info, reader) = parse_header(std::io::Cursor::new(bytes), bytes.len() as u64)?;
    // hound has parsed the header and stopped at the data; decoding the data chunk in place is
    // some ten times faster than its per-sample iterator.
    let start = reader.into_inner().position() as usize;
    let width = info.bytes_per_sample();
    let channels = info.channels;
    let declared = info.frames;
    let data = bytes
        .get(start..)
        .and_then(|rest| rest.get(..declared * channels * width))
        .ok_or_else(|| {
            format!(
                "truncated sample data (the header declares {declared} frames x {channels} channels, the file has {} bytes after its header)",
                bytes.len().saturating_sub(start)
            )
        })?;
    decode_samples(&info, data)
}

/// The samples of `data` (the data chunk `info` describes, or its first frames) as [`Audio`].
fn decode_samples(info: &WavInfo, data: &[u8]) -> Result<Audio, String> {
    let (channels, width) = (info.channels, info.bytes_per_sample());
    // Decoded straight into the channels, frame by frame (`data` may hold fewer frames than
    // the header declares: a prefix that a caller asked for).
    let mut out = vec![Vec::with_capacity(data.len() / (width * channels)); channels];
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
                return Err(format!("sample {i} of channel {c} is not finite"));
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
        let err = read_wav(&cut).unwrap_err().to_string();
        assert!(
            err.contains("cut.wav") && err.contains("too short for a WAV file"),
            "{err}"
        );
        std::fs::write(&cut, &bytes[..100]).unwrap();
        let err = probe_wav(&cut).unwrap_err().to_string();
        assert!(
            err.contains("cut.wav") && err.contains("truncated"),
            "{err}"
        );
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
    fn the_file_size_is_what_encoding_writes_and_trailing_chunks_are_not_read() {
        for channels in 1..=4 {
            for format in [WavFormat::Pcm16, WavFormat::F32] {
                let audio = Audio {
                    sample_rate: 44100,
                    channel_names: vec![String::new(); channels],
                    channels: vec![vec![0.25; 1000]; channels],
                };
                let bytes = encode_wav(&audio, format).unwrap();
                assert_eq!(wav_file_bytes(channels, 1000, format), bytes.len() as u64);
            }
        }
        let dir = std::env::temp_dir().join(format!("aurl-wav-tail-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("tail.wav");
        let mut bytes = encode_wav(&tone(), WavFormat::Pcm16).unwrap();
        // A LIST chunk after the data, as some recorders append.
        bytes.extend(b"LIST\x04\0\0\0INFO");
        std::fs::write(&path, &bytes).unwrap();
        assert_eq!(
            read_wav(&path).unwrap().channels,
            decode_wav(&bytes).unwrap().channels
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
