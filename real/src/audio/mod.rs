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
