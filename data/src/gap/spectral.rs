//! Spectral figures of a clip and between two clips: where the sound's energy sits
//! (the centroid), how far two spectrograms are at several resolutions (the multi-scale
//! spectral distance of neural audio synthesis, DDSP's loss), and how far the paper's mel
//! features are (what the encoder sees).

use crate::features::{Extractor, FeatureError, Normalization, Preset, Stft, StftConfig};
use aurl_gym::{Audio, TaskSpec};

/// The FFT sizes of the multi-scale distance (DDSP's), each hopped by a quarter of itself.
pub const SCALES: [usize; 6] = [2048, 1024, 512, 256, 128, 64];
/// The magnitude floor under the logarithm, re a full-scale sine's (-100 dB).
pub const LOG_FLOOR: f64 = 1e-5;
/// The power floor of the mel features in dB, re full scale (-100 dB).
pub const MEL_FLOOR: f64 = 1e-10;
/// The FFT size of the centroid's spectrum.
const CENTROID_FFT: usize = 2048;

fn magnitude_stft(n_fft: usize) -> Stft {
    Stft::new(StftConfig {
        n_fft,
        win_length: n_fft,
        hop: n_fft / 4,
        center: true,
        normalization: Normalization::None,
        power: 1.0,
    })
}

/// The clip's spectral centroid, Hz: the power-weighted mean frequency over the whole clip and
/// every microphone. `None` for silence.
pub fn centroid_hz(audio: &Audio) -> Option<f64> {
    let stft = magnitude_stft(CENTROID_FFT);
    let bin_hz = f64::from(audio.sample_rate) / CENTROID_FFT as f64;
    let (mut weighted, mut total) = (0.0, 0.0);
    for channel in &audio.channels {
        if !stft.accepts(channel.len()) {
            return None;
        }
        stft.for_each_frame(channel, |_, bins| {
            for (k, &m) in bins.iter().enumerate() {
                weighted += k as f64 * bin_hz * m * m;
                total += m * m;
            }
        });
    }
    (total > 0.0).then(|| weighted / total)
}

/// Each microphone's RMS level over the clip, dB re full scale
/// ([`super::onsets::SILENCE_DB`] for digital silence).
pub fn rms_dbfs(audio: &Audio) -> Vec<f64> {
    audio
        .channels
        .iter()
        .map(|c| {
            let energy =
                c.iter().map(|&x| f64::from(x) * f64::from(x)).sum::<f64>() / c.len().max(1) as f64;
            super::onsets::to_db(energy)
        })
        .collect()
}

/// The multi-scale spectral distance between two clips of one rate and length: over the
/// [`SCALES`] and the microphones, the mean of the magnitude spectrograms' L1 difference
/// relative to their summed magnitude (0 equal, 1 disjoint) plus the mean absolute difference
/// of their logarithms (nepers, floored at [`LOG_FLOOR`] of a full-scale sine's magnitude).
/// The first term weighs the loud parts, the second the quiet ones.
pub fn multiscale_distance(a: &Audio, b: &Audio) -> Result<f64, FeatureError> {
    same_shape(a, b)?;
    let mut total = 0.0;
    let mut terms = 0usize;
    for n_fft in SCALES {
        let stft = magnitude_stft(n_fft);
        // A full-scale sine's peak magnitude with this window is n_fft / 4.
        let floor = LOG_FLOOR * n_fft as f64 / 4.0;
        for (x, y) in a.channels.iter().zip(&b.channels) {
            if !stft.accepts(x.len()) {
                continue;
            }
            let mut spectra_a = Vec::new();
            stft.for_each_frame(x, |_, bins| spectra_a.extend_from_slice(bins));
            let (mut difference, mut sum, mut log_difference) = (0.0, 0.0, 0.0);
            let mut i = 0;
            stft.for_each_frame(y, |_, bins| {
                for &m in bins {
                    let n = spectra_a[i];
                    difference += (n - m).abs();
                    sum += n + m;
                    log_difference += (n.max(floor).ln() - m.max(floor).ln()).abs();
                    i += 1;
                }
            });
            let relative = if sum > 0.0 { difference / sum } else { 0.0 };
            total += relative + log_difference / spectra_a.len() as f64;
            terms += 1;
        }
    }
    if terms == 0 {
        return Err(FeatureError::Input(format!(
            "clips of {} samples are too short for a spectral distance",
            a.len()
        )));
    }
    Ok(total / terms as f64)
}

/// The mean absolute difference between two clips' features in the paper's preset, in dB
/// (each mel band's power floored at [`MEL_FLOOR`]): how different the two sound to the
/// encoder. The clips may be of different rates; each is clipped or padded and resampled as
/// the preset says.
pub fn log_mel_l1_db(a: &Audio, b: &Audio, spec: &TaskSpec) -> Result<f64, FeatureError> {
    let preset = Preset::paper();
    let fa = Extractor::new(&preset, spec, a.sample_rate).extract(a)?;
    let fb = Extractor::new(&preset, spec, b.sample_rate).extract(b)?;
    if fa.len() != fb.len() {
        return Err(FeatureError::Input(format!(
            "features of {} and {} values",
            fa.len(),
            fb.len()
        )));
    }
    let db = |v: f32| 10.0 * f64::from(v).max(MEL_FLOOR).log10();
    Ok(fa
        .iter()
        .zip(&fb)
        .map(|(&x, &y)| (db(x) - db(y)).abs())
        .sum::<f64>()
        / fa.len() as f64)
}

fn same_shape(a: &Audio, b: &Audio) -> Result<(), FeatureError> {
    if a.sample_rate != b.sample_rate || a.channels.len() != b.channels.len() || a.len() != b.len()
    {
        return Err(FeatureError::Input(format!(
            "clips of {} Hz x {} channels x {} samples and {} Hz x {} x {}; bring them to one \
             shape first",
            a.sample_rate,
            a.channels.len(),
            a.len(),
            b.sample_rate,
            b.channels.len(),
            b.len()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use aurl_gym::TaskId;

    fn tone(frequency: f64, amplitude: f32, channels: usize) -> Audio {
        let rate = 44_100;
        let signal: Vec<f32> = (0..rate as usize)
            .map(|n| {
                amplitude
                    * (std::f64::consts::TAU * frequency * n as f64 / f64::from(rate)).sin() as f32
            })
            .collect();
        Audio {
            sample_rate: rate,
            channel_names: vec![String::new(); channels],
            channels: vec![signal; channels],
        }
    }

    #[test]
    fn a_tones_centroid_is_its_frequency_and_silence_has_none() {
        let c = centroid_hz(&tone(1000.0, 0.5, 2)).unwrap();
        assert!((c - 1000.0).abs() < 25.0, "{c}");
        assert_eq!(centroid_hz(&tone(1000.0, 0.0, 1)), None);
    }

    #[test]
    fn rms_of_a_full_scale_sine_is_minus_3_db() {
        let rms = rms_dbfs(&tone(440.0, 1.0, 2));
        for r in rms {
            assert!((r + 3.0103).abs() < 0.01, "{r}");
        }
    }

    #[test]
    fn spectral_distances_are_zero_for_one_clip_and_grow_with_the_difference() {
        let a = tone(1000.0, 0.5, 2);
        assert_eq!(multiscale_distance(&a, &a).unwrap(), 0.0);
        let near = multiscale_distance(&a, &tone(1000.0, 0.4, 2)).unwrap();
        let far = multiscale_distance(&a, &tone(3000.0, 0.5, 2)).unwrap();
        assert!(0.0 < near && near < far, "{near} {far}");
        // Symmetric.
        let back = multiscale_distance(&tone(3000.0, 0.5, 2), &a).unwrap();
        assert!((far - back).abs() < 1e-9 * far);
    }

    #[test]
    fn halving_the_amplitude_moves_every_mel_band_by_6_db() {
        let spec = TaskId::Shaking.spec();
        let noise = |amplitude: f32| {
            let mut state = 0x2545_f491_4f6c_dd1du64;
            let signal: Vec<f32> = (0..4 * 44_100)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    amplitude * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) as f32
                })
                .collect();
            Audio {
                sample_rate: 44_100,
                channel_names: vec![String::new(); spec.channels()],
                channels: vec![signal; spec.channels()],
            }
        };
        assert_eq!(log_mel_l1_db(&noise(0.5), &noise(0.5), &spec).unwrap(), 0.0);
        let half = log_mel_l1_db(&noise(0.5), &noise(0.25), &spec).unwrap();
        assert!((half - 20.0 * 2f64.log10()).abs() < 1e-3, "{half}");
    }

    #[test]
    fn clips_of_other_shapes_are_refused_by_name() {
        let mut b = tone(1000.0, 0.5, 2);
        b.sample_rate = 48_000;
        let e = multiscale_distance(&tone(1000.0, 0.5, 2), &b).unwrap_err();
        assert!(e.to_string().contains("48000 Hz"), "{e}");
    }
}
