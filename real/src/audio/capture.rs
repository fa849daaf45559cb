//! A sound card of this computer through cpal (ALSA on Linux): the contact microphones'
//! USB interface. Each callback's block is stamped on the host's clock at the instant cpal says
//! it was captured (the callback's instant less the capture-to-callback delay), so that the
//! recorder can map it onto the controller's clock. The stream lives on a thread of its own
//! (cpal's streams are not `Send` on every platform) and hands blocks over a channel.
//!
//! CI builds it (`cargo xtask lint` checks the `cpal` feature) but cannot run it: its machines
//! have no sound card, and ALSA lists no input device there, not even `null`.

use super::{AudioBlock, AudioError, AudioSource, Stamp};
use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The rate aurl's datasets are recorded at, asked of the card first.
const WANTED_RATE: u32 = aurl_gym::SAMPLE_RATE;

pub struct CpalSource {
    blocks: mpsc::Receiver<Result<AudioBlock, String>>,
    stop: Option<mpsc::Sender<()>>,
    name: String,
    rate: u32,
    channels: usize,
}

impl CpalSource {
    /// Opens the input device called `name` ("default" for the system's default), at 44.1 kHz
    /// if it can, with all its channels.
    pub fn open(name: &str) -> Result<CpalSource, AudioError> {
        let fail = |detail: String| AudioError::Device {
            device: name.to_string(),
            detail,
        };
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(u32, usize), String>>();
        let (block_tx, blocks) = mpsc::channel();
        let (stop, stop_rx) = mpsc::channel::<()>();
        let wanted = name.to_string();
        std::thread::Builder::new()
            .name("aurl-sound-card".into())
            .spawn(move || {
                let stream = match open_stream(&wanted, block_tx) {
                    Ok((stream, rate, channels)) => {
                        let _ = ready_tx.send(Ok((rate, channels)));
                        stream
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                // Until the source is dropped.
                let _ = stop_rx.recv();
                drop(stream);
            })
            .map_err(|e| fail(e.to_string()))?;
        let (rate, channels) = ready_rx
            .recv()
            .map_err(|_| fail("the sound card's thread ended".into()))?
            .map_err(fail)?;
        Ok(CpalSource {
            blocks,
            stop: Some(stop),
            name: name.to_string(),
            rate,
            channels,
        })
    }
}

type Opened = (cpal::Stream, u32, usize);

fn open_stream(
    name: &str,
    blocks: mpsc::Sender<Result<AudioBlock, String>>,
) -> Result<Opened, String> {
    let host = cpal::default_host();
    let device = if name == "default" {
        host.default_input_device()
            .ok_or("the system has no default input device")?
    } else {
        let devices = host.input_devices().map_err(|e| e.to_string())?;
        let mut names = Vec::new();
        let mut found = None;
        for d in devices {
            let n = d.name().unwrap_or_default();
            if n == name {
                found = Some(d);
                break;
            }
            names.push(n);
        }
        found.ok_or_else(|| {
            if names.is_empty() {
                "this machine has no input devices".to_string()
            } else {
                format!(
                    "no input device of that name; there are: {}",
                    names.join(", ")
                )
            }
        })?
    };
    // 44.1 kHz in a format cpal converts, with the most channels; else the card's default.
    let config = device
        .supported_input_configs()
        .map_err(|e| e.to_string())?
        .filter(|c| {
            c.min_sample_rate().0 <= WANTED_RATE
                && WANTED_RATE <= c.max_sample_rate().0
                && matches!(
                    c.sample_format(),
                    cpal::SampleFormat::F32 | cpal::SampleFormat::I16
                )
        })
        .max_by_key(|c| c.channels())
        .map(|c| c.with_sample_rate(cpal::SampleRate(WANTED_RATE)))
        .map_or_else(
            || device.default_input_config().map_err(|e| e.to_string()),
            Ok,
        )?;
    let rate = config.sample_rate().0;
    let channels = usize::from(config.channels());
    let format = config.sample_format();
    let stream_config: cpal::StreamConfig = config.into();
    let errors = blocks.clone();
    let on_error = move |e: cpal::StreamError| {
        let _ = errors.send(Err(e.to_string()));
    };
    // The host's instant of the first sample: now, less how long ago cpal says it was captured.
    let stamp = |info: &cpal::InputCallbackInfo| {
        let t = info.timestamp();
        let delay = t.callback.duration_since(&t.capture).unwrap_or_default();
        Stamp::Host(
            Instant::now()
                .checked_sub(delay)
                .unwrap_or_else(Instant::now),
        )
    };
    let stream = match format {
        cpal::SampleFormat::F32 => device.build_input_stream(
            &stream_config,
            move |data: &[f32], info| {
                let _ = blocks.send(Ok(AudioBlock {
                    start: stamp(info),
                    samples: data.to_vec(),
                }));
            },
            on_error,
            None,
        ),
        cpal::SampleFormat::I16 => device.build_input_stream(
            &stream_config,
            move |data: &[i16], info| {
                let _ = blocks.send(Ok(AudioBlock {
                    start: stamp(info),
                    samples: data.iter().map(|&x| f32::from(x) / 32768.0).collect(),
                }));
            },
            on_error,
            None,
        ),
        other => {
            return Err(format!(
                "samples of format {other:?} (aurl reads f32 and i16)"
            ));
        }
    }
    .map_err(|e| e.to_string())?;
    stream.play().map_err(|e| e.to_string())?;
    Ok((stream, rate, channels))
}

impl AudioSource for CpalSource {
    fn sample_rate(&self) -> u32 {
        self.rate
    }

    fn channel_names(&self) -> Vec<String> {
        (1..=self.channels)
            .map(|k| format!("capture_{k}"))
            .collect()
    }

    fn describe(&self) -> String {
        format!("sound card {}", self.name)
    }

    fn next_block(&mut self, timeout: Duration) -> Result<Option<AudioBlock>, AudioError> {
        match self.blocks.recv_timeout(timeout) {
            Ok(Ok(block)) => Ok(Some(block)),
            Ok(Err(why)) => Err(AudioError::Stopped(why)),
            Err(mpsc::RecvTimeoutError::Timeout) => Ok(None),
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                Err(AudioError::Stopped("the sound card's stream ended".into()))
            }
        }
    }
}

impl Drop for CpalSource {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
    }
}
