//! Property test of a recording handed to a model: WAV files of any sample values (the
//! boundaries of full scale, f32's limits, NaN and the infinities among them), rate (the
//! resampler's bounds and beyond, 0 Hz), length (none, a few samples, longer than the clip)
//! and channel count, read with every permission, never panic. Each is refused with an error
//! that names the file, or comes out as the model's clip exactly, within full scale, and its
//! features are computed.

use aurl_data::features::{Extractor, Preset};
use aurl_data::recording::{Allowed, RecordingFormat, read_for_model};
use aurl_gym::{Audio, TaskId, WavFormat, encode_wav};
use proptest::prelude::*;

const RATES: [u32; 10] = [
    0,
    1,
    7_999,
    8_000,
    11_025,
    44_100,
    48_000,
    384_000,
    384_001,
    4_000_000_000,
];

const VALUES: [f32; 12] = [
    0.0,
    0.5,
    1.0,
    -1.0,
    1.000_001,
    -1.000_001,
    1e30,
    1e38,
    f32::MAX,
    f32::MIN_POSITIVE,
    f32::INFINITY,
    f32::NAN,
];

/// A WAV of `channels` x `frames`, written at 44.1 kHz and its header's rate then set to
/// `rate` (a writer refuses or overflows at the extremes; a hostile file need not).
fn hostile_wav(rate: u32, channels: usize, frames: usize, values: &[f32], pcm: bool) -> Vec<u8> {
    let audio = Audio {
        sample_rate: 44_100,
        channel_names: vec![String::new(); channels],
        channels: (0..channels)
            .map(|c| {
                (0..frames)
                    .map(|i| values[(i + c) % values.len()])
                    .map(|v| if v.is_finite() { v } else { 0.25 })
                    .collect()
            })
            .collect(),
    };
    let format = if pcm {
        WavFormat::Pcm16
    } else {
        WavFormat::F32
    };
    let mut bytes = encode_wav(&audio, format).unwrap();
    let block_align = u32::from(u16::from_le_bytes([bytes[32], bytes[33]]));
    bytes[24..28].copy_from_slice(&rate.to_le_bytes());
    bytes[28..32].copy_from_slice(&rate.wrapping_mul(block_align).to_le_bytes());
    // The encoder refuses non-finite samples: they are written into the data afterwards.
    if !pcm {
        let start = bytes.len() - frames * channels * 4;
        for (k, v) in values.iter().enumerate() {
            if !v.is_finite() && k < frames * channels {
                bytes[start + 4 * k..start + 4 * k + 4].copy_from_slice(&v.to_le_bytes());
            }
        }
    }
    bytes
}

/// Full scale and within it: what a recording may hold.
const GOOD: [f32; 5] = [0.0, 0.5, 1.0, -1.0, -0.25];

#[test]
fn hostile_recordings_are_refused_by_name_or_come_out_as_the_models_clip() {
    let dir = std::env::temp_dir().join(format!("aurl-recording-prop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("hostile.wav");
    // Shaking's one microphone; a short clip keeps the cases fast.
    let spec = TaskId::Shaking.spec();
    let format = RecordingFormat {
        sample_rate: 44_100,
        channels: 1,
        frames: 4_410,
    };
    let case = (
        prop_oneof![3 => Just(44_100u32), 2 => prop::sample::select(RATES.to_vec())],
        prop_oneof![2 => Just(1usize), 1 => 2usize..4],
        prop::sample::select(vec![0usize, 1, 10, 400, 4_410, 9_000]),
        prop_oneof![
            3 => prop::collection::vec(prop::sample::select(GOOD.to_vec()), 1..6),
            2 => prop::collection::vec(prop::sample::select(VALUES.to_vec()), 1..6),
        ],
        any::<bool>(),
        any::<(bool, bool)>(),
    );
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(256));
    let read = std::cell::Cell::new(0usize);
    runner
        .run(
            &case,
            |(rate, channels, frames, values, pcm, (resample, fit_length))| {
                std::fs::write(&path, hostile_wav(rate, channels, frames, &values, pcm)).unwrap();
                match read_for_model(
                    &path,
                    &format,
                    Allowed {
                        resample,
                        fit_length,
                    },
                ) {
                    Ok((audio, adjustments)) => {
                        read.set(read.get() + 1);
                        prop_assert_eq!(audio.sample_rate, 44_100);
                        prop_assert_eq!(audio.channels.len(), 1);
                        prop_assert_eq!(audio.len(), 4_410);
                        prop_assert!(audio.channels[0].iter().all(|x| x.is_finite()));
                        prop_assert!(resample || adjustments.resampled_from.is_none());
                        prop_assert!(
                            fit_length
                                || (adjustments.padded_frames == 0
                                    && adjustments.trimmed_frames == 0)
                        );
                        let extractor = Extractor::new(&Preset::paper(), &spec, audio.sample_rate);
                        let features = extractor.extract(&audio).unwrap();
                        prop_assert!(features.iter().all(|v| v.is_finite()));
                    }
                    Err(e) => prop_assert!(e.to_string().contains("hostile.wav"), "{}", e),
                }
                Ok(())
            },
        )
        .unwrap();
    // Both outcomes were exercised, not only refusals.
    assert!(read.get() >= 16, "only {} of 256 cases read", read.get());
}
