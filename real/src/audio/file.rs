//! A WAV file played as a sound card: in real time from when it is opened, silence after its
//! end, stamped on the host's clock as a real card's blocks are. For tests of the host-clock
//! path and for replaying a session's recording through the backend.

use super::{AudioBlock, AudioError, AudioSource, Stamp};
use aurl_gym::Audio;
use std::path::Path;
use std::time::{Duration, Instant};

pub struct FileSource {
    audio: Audio,
    name: String,
    opened: Instant,
    next: usize,
    block: usize,
}

impl FileSource {
    pub fn open(path: &Path) -> Result<FileSource, AudioError> {
        let audio = aurl_gym::wav::read_wav(path).map_err(|e| AudioError::Device {
            device: path.display().to_string(),
            detail: e.to_string(),
        })?;
        Ok(Self::from_audio(audio, path.display().to_string()))
    }

    pub fn from_audio(audio: Audio, name: String) -> FileSource {
        let block = (audio.sample_rate as usize / 100).max(1);
        FileSource {
            audio,
            name,
            opened: Instant::now(),
            next: 0,
            block,
        }
    }
}

impl AudioSource for FileSource {
    fn sample_rate(&self) -> u32 {
        self.audio.sample_rate
    }

    fn channel_names(&self) -> Vec<String> {
        self.audio.channel_names.clone()
    }

    fn describe(&self) -> String {
        format!("file {}", self.name)
    }

    fn next_block(&mut self, timeout: Duration) -> Result<Option<AudioBlock>, AudioError> {
        let rate = f64::from(self.audio.sample_rate);
        let start = self.opened + Duration::from_secs_f64(self.next as f64 / rate);
        let due = start + Duration::from_secs_f64(self.block as f64 / rate);
        let now = Instant::now();
        if due > now + timeout {
            std::thread::sleep(timeout);
            return Ok(None);
        }
        std::thread::sleep(due.saturating_duration_since(now));
        let n = self.audio.channels.len();
        let mut samples = Vec::with_capacity(self.block * n);
        for i in self.next..self.next + self.block {
            for c in &self.audio.channels {
                samples.push(c.get(i).copied().unwrap_or(0.0));
            }
        }
        self.next += self.block;
        Ok(Some(AudioBlock {
            start: Stamp::Host(start),
            samples,
        }))
    }
}
