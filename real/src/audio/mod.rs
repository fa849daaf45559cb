//! The contact microphones, as the real backend hears them: a sound card that never stops
//! recording ([`AudioSource`]), blocks stamped on a clock, and a [`Recorder`] that keeps the
//! last seconds so that an episode's clip can be cut out afterwards, aligned to the program's
//! start as RTDE saw it (the controller's clock), not to when the client happened to send it.
//!
//! Sources: [`stream::StreamSource`] (the emulated controller's sound card, stamped on the
//! controller's own clock), [`file::FileSource`] (a WAV played as a sound card, for tests and
//! replays) and, with the `cpal` feature, [`capture::CpalSource`] (a real sound card through
//! ALSA, stamped on the host's clock).

#[cfg(feature = "cpal")]
pub mod capture;
pub mod file;
mod recorder;
pub mod stream;

pub use recorder::{ClockMap, Recorder};

use std::time::{Duration, Instant};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum AudioError {
    #[error("sound card {device}: {detail}")]
    Device { device: String, detail: String },
    #[error("sound card stream: {0}")]
    Io(#[from] std::io::Error),
    #[error("sound card stream: {0}")]
    Malformed(String),
    #[error(
        "the sound card records {found} at {rate} Hz; the task needs {needed} channels ({names}) at {wanted} Hz"
    )]
    Mismatch {
        found: usize,
        rate: u32,
        needed: usize,
        names: String,
        wanted: u32,
    },
    #[error(
        "the recording has a gap of {missing} samples at {at_s:.3} s: the sound card dropped audio"
    )]
    Gap { at_s: f64, missing: i64 },
    #[error(
        "the clip from {start_s:.3} s to {end_s:.3} s (controller time) is not in the recording, which holds {have_from_s:.3} ... {have_to_s:.3} s"
    )]
    NotRecorded {
        start_s: f64,
        end_s: f64,
        have_from_s: f64,
        have_to_s: f64,
    },
    #[error("the sound card stopped: {0}")]
    Stopped(String),
}

/// Where the microphones' sound card is.
#[derive(Clone, Debug, PartialEq)]
pub enum AudioInput {
    /// The emulated controller's sound card, on its host at this port.
    Twin { port: u16 },
    /// A WAV file played as a sound card.
    File(std::path::PathBuf),
    /// A sound card of this computer by its name (ALSA's `hw:2,0`, or cpal's device name);
    /// needs the `cpal` feature.
    Device(String),
}

impl AudioInput {
    /// Opens it; a twin's card is on `host`.
    pub fn open(&self, host: &str, timeout: Duration) -> Result<Box<dyn AudioSource>, AudioError> {
        Ok(match self {
            AudioInput::Twin { port } => {
                let address = std::net::ToSocketAddrs::to_socket_addrs(&(host, *port))
                    .ok()
                    .and_then(|mut a| a.next())
                    .ok_or_else(|| AudioError::Device {
                        device: format!("{host}:{port}"),
                        detail: "the address resolves to nothing".into(),
                    })?;
                Box::new(stream::StreamSource::connect(address, timeout)?)
            }
            AudioInput::File(path) => Box::new(file::FileSource::open(path)?),
            #[cfg(feature = "cpal")]
            AudioInput::Device(name) => Box::new(capture::CpalSource::open(name)?),
            #[cfg(not(feature = "cpal"))]
            AudioInput::Device(name) => {
                return Err(AudioError::Device {
                    device: name.clone(),
                    detail: "this aurl was built without sound card capture: rebuild it with `--features cpal` (ALSA's headers: Debian's libasound2-dev)".into(),
                });
            }
        })
    }
}

/// How loud each channel is over a stretch of recording.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Level {
    pub channel: String,
    pub peak_dbfs: f64,
    pub rms_dbfs: f64,
}

/// Records `seconds` from `source` and measures each channel: what `aurl robot check` says of
/// the microphones (a dead channel reads -inf, a clipping one 0 dBFS).
pub fn levels(source: &mut dyn AudioSource, seconds: f64) -> Result<Vec<Level>, AudioError> {
    let names = source.channel_names();
    let n = names.len().max(1);
    let want = (seconds * f64::from(source.sample_rate())) as usize * n;
    let mut samples = Vec::with_capacity(want);
    let started = std::time::Instant::now();
    while samples.len() < want {
        if started.elapsed().as_secs_f64() > seconds + 5.0 {
            return Err(AudioError::Stopped(format!(
                "{} delivered {} of {} samples in {:.1} s",
                source.describe(),
                samples.len(),
                want,
                started.elapsed().as_secs_f64()
            )));
        }
        if let Some(block) = source.next_block(Duration::from_millis(200))? {
            samples.extend(block.samples);
        }
    }
    let db = |x: f64| 20.0 * x.log10();
    Ok(names
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let values = samples.iter().skip(c).step_by(n).map(|&x| f64::from(x));
            let (peak, sum, count) = values.fold((0.0f64, 0.0, 0usize), |(p, s, k), x| {
                (p.max(x.abs()), s + x * x, k + 1)
            });
            Level {
                channel: name.clone(),
                peak_dbfs: db(peak),
                rms_dbfs: db((sum / count.max(1) as f64).sqrt()),
            }
        })
        .collect())
}

/// When a block's first sample was recorded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stamp {
    /// The controller's clock, s: a sound card of the emulated controller.
    Controller(f64),
    /// The host's clock: a sound card of this computer.
    Host(Instant),
}

/// Samples of every channel, interleaved frame by frame.
#[derive(Clone, Debug, PartialEq)]
pub struct AudioBlock {
    pub start: Stamp,
    pub samples: Vec<f32>,
}

/// A sound card that records from when it is opened until it is dropped.
pub trait AudioSource: Send {
    fn sample_rate(&self) -> u32;
    /// The channels' names, as the source knows them (a card's "capture_1", the twin's sites).
    fn channel_names(&self) -> Vec<String>;
    /// The next block, waiting at most `timeout`; `None` if none came by then.
    fn next_block(&mut self, timeout: Duration) -> Result<Option<AudioBlock>, AudioError>;
    /// What it is, for logs and the dataset ("twin 127.0.0.1:30010", "hw:2,0").
    fn describe(&self) -> String;
}
