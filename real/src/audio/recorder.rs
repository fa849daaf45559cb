//! Keeps what a sound card recorded since the episode began, on one timeline: the first block's
//! stamp plus the count of samples since (a sound card's own clock is steadier than the
//! callbacks that deliver it), with every gap detected, so that a clip is cut out exactly where
//! the controller's clock says the program ran.

use super::{AudioError, AudioSource, Stamp};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The host's clock against the controller's: `controller = host - offset`, the offset the
/// smallest of (arrival on the host) - (the package's controller timestamp) over the last
/// [`CLOCK_WINDOW_S`], that is the package that came fastest lately. A window, not all time:
/// the two clocks drift apart (50 ppm is 2.5 s a day), and the minimum of all time would hold
/// on to an offset long gone.
#[derive(Clone, Debug)]
pub struct ClockMap {
    reference: Instant,
    /// (host seconds, offset) of the packages in the window, offsets increasing: the first is
    /// the window's minimum.
    window: std::collections::VecDeque<(f64, f64)>,
}

/// How far back the fastest package is looked for, s.
pub const CLOCK_WINDOW_S: f64 = 10.0;

impl Default for ClockMap {
    fn default() -> Self {
        ClockMap {
            reference: Instant::now(),
            window: std::collections::VecDeque::new(),
        }
    }
}

impl ClockMap {
    /// A package stamped `controller_s` arrived at `arrival`.
    pub fn observe(&mut self, controller_s: f64, arrival: Instant) {
        let host = self.host_seconds(arrival);
        let offset = host - controller_s;
        // A monotone queue: what is older and larger than a newer offset can never be the
        // minimum again.
        while self.window.back().is_some_and(|&(_, o)| o >= offset) {
            self.window.pop_back();
        }
        self.window.push_back((host, offset));
        while self
            .window
            .front()
            .is_some_and(|&(h, _)| h < host - CLOCK_WINDOW_S)
        {
            self.window.pop_front();
        }
    }

    fn offset(&self) -> Option<f64> {
        self.window.front().map(|&(_, o)| o)
    }

    fn host_seconds(&self, at: Instant) -> f64 {
        if at >= self.reference {
            at.duration_since(self.reference).as_secs_f64()
        } else {
            -self.reference.duration_since(at).as_secs_f64()
        }
    }

    /// The controller's time of `stamp`; `None` for a host stamp before any package came.
    pub fn controller_time(&self, stamp: Stamp) -> Option<f64> {
        match stamp {
            Stamp::Controller(t) => Some(t),
            Stamp::Host(at) => self.offset().map(|o| self.host_seconds(at) - o),
        }
    }
}

/// A host stamp may arrive this much later than the samples before it say, s, before it counts
/// as a gap: callbacks come in bursts.
const HOST_STAMP_SLACK_S: f64 = 0.05;
/// The most a recording keeps, s; the oldest goes first.
const MAX_SECONDS: f64 = 120.0;

#[derive(Default)]
struct Buffer {
    /// The stamp of `channels[..][0]`.
    anchor: Option<Stamp>,
    /// The latest block's stamp and the index of its first sample.
    latest: Option<(Stamp, usize)>,
    channels: Vec<Vec<f32>>,
    gap: Option<(f64, i64)>,
    failed: Option<String>,
}

/// Records a source on its own thread from creation until dropped.
pub struct Recorder {
    buffer: Arc<Mutex<Buffer>>,
    rate: u32,
    names: Vec<String>,
    describe: String,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// The recording, also where a panic poisoned its lock: the buffer then says the recording
/// failed, which every reader reports (a clip refused with the reason, never a panic of the
/// robot's thread).
fn locked(buffer: &Mutex<Buffer>) -> MutexGuard<'_, Buffer> {
    buffer.lock().unwrap_or_else(|poisoned| {
        let mut b = poisoned.into_inner();
        b.failed
            .get_or_insert_with(|| "the recording's thread panicked while holding it".into());
        b
    })
}

impl Recorder {
    pub fn start(mut source: Box<dyn AudioSource>) -> Recorder {
        let rate = source.sample_rate();
        let names = source.channel_names();
        let describe = source.describe();
        let n = names.len().max(1);
        let buffer = Arc::new(Mutex::new(Buffer {
            channels: vec![Vec::new(); n],
            ..Buffer::default()
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let buffer = Arc::clone(&buffer);
            let stop = Arc::clone(&stop);
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    match source.next_block(Duration::from_millis(50)) {
                        Ok(None) => {}
                        Ok(Some(block)) => push(&mut locked(&buffer), block, rate, n),
                        Err(e) => {
                            locked(&buffer).failed = Some(e.to_string());
                            return;
                        }
                    }
                }
            })
        };
        Recorder {
            buffer,
            rate,
            names,
            describe,
            stop,
            thread: Some(thread),
        }
    }

    pub fn sample_rate(&self) -> u32 {
        self.rate
    }

    pub fn channel_names(&self) -> &[String] {
        &self.names
    }

    pub fn describe(&self) -> &str {
        &self.describe
    }

    /// Keeps only the last `keep_s` seconds (what comes before an episode's first motion) and
    /// takes the timeline from the latest block's stamp, so that a sound card's drift against
    /// the host never adds up over a session; after a gap, keeps nothing.
    pub fn restart(&self, keep_s: f64) -> Result<(), AudioError> {
        let mut b = locked(&self.buffer);
        if let Some(why) = &b.failed {
            return Err(AudioError::Stopped(why.clone()));
        }
        let len = b.channels[0].len();
        let keep = ((keep_s.max(0.0) * f64::from(self.rate)) as usize).min(len);
        let drop = len - keep;
        match (b.gap, b.latest) {
            (None, Some((stamp, index))) if index >= drop => {
                for c in &mut b.channels {
                    c.drain(..drop);
                }
                let back = Duration::from_secs_f64((index - drop) as f64 / f64::from(self.rate));
                b.anchor = Some(match stamp {
                    Stamp::Controller(t) => Stamp::Controller(t - back.as_secs_f64()),
                    Stamp::Host(t) => Stamp::Host(t.checked_sub(back).unwrap_or(t)),
                });
                b.latest = Some((stamp, index - drop));
            }
            _ => {
                b.anchor = None;
                b.latest = None;
                b.gap = None;
                for c in &mut b.channels {
                    c.clear();
                }
            }
        }
        Ok(())
    }

    /// The controller time from which audio is held, if any is.
    pub fn recorded_from(&self, clock: &ClockMap) -> Option<f64> {
        let b = locked(&self.buffer);
        clock.controller_time(b.anchor?)
    }

    /// The controller time up to which audio has been recorded, if any has.
    pub fn recorded_until(&self, clock: &ClockMap) -> Option<f64> {
        let b = locked(&self.buffer);
        let start = clock.controller_time(b.anchor?)?;
        Some(start + b.channels[0].len() as f64 / f64::from(self.rate))
    }

    /// `frames` samples of every channel from controller time `start_s`, the sample nearest it
    /// first.
    pub fn clip(
        &self,
        clock: &ClockMap,
        start_s: f64,
        frames: usize,
    ) -> Result<Vec<Vec<f32>>, AudioError> {
        let b = locked(&self.buffer);
        if let Some(why) = &b.failed {
            return Err(AudioError::Stopped(why.clone()));
        }
        let rate = f64::from(self.rate);
        let end_s = start_s + frames as f64 / rate;
        let anchor = b.anchor.and_then(|a| clock.controller_time(a));
        let have = b.channels[0].len();
        let not_recorded = |from: f64| AudioError::NotRecorded {
            start_s,
            end_s,
            have_from_s: from,
            have_to_s: from + have as f64 / rate,
        };
        let Some(from) = anchor else {
            return Err(not_recorded(f64::NAN));
        };
        let first = ((start_s - from) * rate).round();
        if first < 0.0 || first as usize + frames > have {
            return Err(not_recorded(from));
        }
        if let Some((at_s, missing)) = b.gap {
            return Err(AudioError::Gap { at_s, missing });
        }
        let first = first as usize;
        Ok(b.channels
            .iter()
            .map(|c| c[first..first + frames].to_vec())
            .collect())
    }
}

fn push(b: &mut Buffer, block: super::AudioBlock, rate: u32, n: usize) {
    let rate = f64::from(rate);
    b.latest = Some((block.start, b.channels[0].len()));
    match b.anchor {
        None => b.anchor = Some(block.start),
        Some(anchor) => {
            // Where the block says it starts against where the samples so far end.
            let expected = b.channels[0].len() as f64;
            let said = match (anchor, block.start) {
                (Stamp::Controller(a), Stamp::Controller(s)) => Some(((s - a) * rate, 0.5)),
                (Stamp::Host(a), Stamp::Host(s)) => s
                    .checked_duration_since(a)
                    .map(|d| (d.as_secs_f64() * rate, HOST_STAMP_SLACK_S * rate)),
                _ => None,
            };
            match said {
                Some((at, slack)) if at - expected > slack && b.gap.is_none() => {
                    b.gap = Some((expected / rate, (at - expected).round() as i64));
                }
                None if b.gap.is_none() => b.gap = Some((expected / rate, 0)),
                _ => {}
            }
        }
    }
    for (k, x) in block.samples.iter().enumerate() {
        b.channels[k % n].push(*x);
    }
    let most = (MAX_SECONDS * rate) as usize;
    let len = b.channels[0].len();
    if len > most {
        let drop = len - most;
        for c in &mut b.channels {
            c.drain(..drop);
        }
        b.latest = b.latest.map(|(s, i)| (s, i.saturating_sub(drop)));
        b.anchor = b.anchor.map(|a| match a {
            Stamp::Controller(t) => Stamp::Controller(t + drop as f64 / rate),
            Stamp::Host(t) => Stamp::Host(t + Duration::from_secs_f64(drop as f64 / rate)),
        });
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::audio::AudioBlock;

    /// A recorder of `b` at 1 kHz on two channels, with no thread.
    fn recorder_of(b: Buffer) -> Recorder {
        Recorder {
            buffer: Arc::new(Mutex::new(b)),
            rate: 1000,
            names: vec!["a".into(), "b".into()],
            describe: "test".into(),
            stop: Arc::new(AtomicBool::new(true)),
            thread: None,
        }
    }

    fn block(t: f64, frames: usize, value: f32) -> AudioBlock {
        AudioBlock {
            start: Stamp::Controller(t),
            samples: vec![value; frames * 2],
        }
    }

    #[test]
    fn a_clip_is_cut_where_the_controller_s_clock_says() {
        let mut b = Buffer {
            channels: vec![Vec::new(); 2],
            ..Buffer::default()
        };
        // 1 kHz: blocks of 100 samples from t = 10 s, the third one louder.
        for k in 0..5 {
            push(&mut b, block(10.0 + 0.1 * k as f64, 100, k as f32), 1000, 2);
        }
        assert_eq!(b.gap, None);
        assert_eq!(b.channels[0].len(), 500);
        let r = recorder_of(b);
        let clock = ClockMap::default();
        let clip = r.clip(&clock, 10.2, 100).unwrap();
        assert!(clip[1].iter().all(|&x| x == 2.0));
        let clip = r.clip(&clock, 10.15, 100).unwrap();
        assert_eq!((clip[0][0], clip[0][49], clip[0][50]), (1.0, 1.0, 2.0));
        assert!(matches!(
            r.clip(&clock, 10.45, 100),
            Err(AudioError::NotRecorded { .. })
        ));
        assert!(matches!(
            r.clip(&clock, 9.9, 100),
            Err(AudioError::NotRecorded { .. })
        ));
    }

    /// A thread that panicked while holding the recording poisons its lock: the clip is then
    /// refused, saying so, and nothing panics on the robot's side.
    #[test]
    fn a_poisoned_recording_refuses_its_clip_instead_of_panicking() {
        let mut b = Buffer {
            channels: vec![Vec::new(); 2],
            ..Buffer::default()
        };
        push(&mut b, block(10.0, 1000, 0.5), 1000, 2);
        let r = recorder_of(b);
        let buffer = Arc::clone(&r.buffer);
        let _ = std::thread::spawn(move || {
            let _held = buffer.lock().unwrap();
            panic!("the callback fails while holding the recording");
        })
        .join();
        assert!(r.buffer.is_poisoned());
        let clock = ClockMap::default();
        let err = r.clip(&clock, 10.2, 100).unwrap_err().to_string();
        assert!(err.contains("panicked"), "{err}");
        assert!(r.restart(1.0).is_err());
    }

    #[test]
    fn a_dropped_block_is_a_gap_that_no_clip_hides() {
        let mut b = Buffer {
            channels: vec![Vec::new(); 2],
            ..Buffer::default()
        };
        push(&mut b, block(0.0, 100, 0.0), 1000, 2);
        push(&mut b, block(0.2, 100, 0.0), 1000, 2);
        assert_eq!(b.gap, Some((0.1, 100)));
    }

    #[test]
    fn host_stamps_map_through_the_fastest_package() {
        let mut clock = ClockMap::default();
        let t0 = Instant::now();
        // Packages stamped 5.0 and 5.1 s arrive 3 ms and 1 ms late against the host's clock.
        clock.observe(5.0, t0 + Duration::from_millis(3));
        clock.observe(5.1, t0 + Duration::from_millis(101));
        let at = clock
            .controller_time(Stamp::Host(t0 + Duration::from_millis(501)))
            .unwrap();
        assert!((at - 5.5).abs() < 1e-9, "{at}");
        // Eleven seconds on the host's clock have gone by in only 10.9 of the controller's:
        // the fastest package of the last ten seconds sets the offset, not the one of long ago.
        clock.observe(16.0, t0 + Duration::from_millis(11_201));
        let at = clock
            .controller_time(Stamp::Host(t0 + Duration::from_millis(11_201)))
            .unwrap();
        assert!((at - 16.0).abs() < 1e-9, "{at}");
        assert_eq!(ClockMap::default().controller_time(Stamp::Host(t0)), None);
    }
}
