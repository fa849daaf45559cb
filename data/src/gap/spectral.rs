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
    Ok(multiscale_distances(&[a], &[b])?[0][0])
}

/// A clip's magnitude spectrogram at one scale and microphone, with its floored logarithm.
struct Spectra {
    magnitude: Vec<f64>,
    log: Vec<f64>,
}

impl Spectra {
    fn of(stft: &Stft, signal: &[f32], floor: f64) -> Self {
        let mut magnitude = Vec::new();
        stft.for_each_frame(signal, |_, bins| magnitude.extend_from_slice(bins));
        let log = magnitude.iter().map(|m| m.max(floor).ln()).collect();
        Spectra { magnitude, log }
    }
}

/// [`multiscale_distance`] of every clip of `a` against every clip of `b` (all of one rate,
/// channel count and length), `[i][j]` for `a[i]` against `b[j]`: each clip's spectrograms
/// made once rather than once a pair, with the same sums in the same order.
pub fn multiscale_distances(a: &[&Audio], b: &[&Audio]) -> Result<Vec<Vec<f64>>, FeatureError> {
    let Some(first) = a.first() else {
        return Ok(Vec::new());
    };
    for clip in a.iter().chain(b) {
        same_shape(first, clip)?;
    }
    let mut total = vec![vec![0.0; b.len()]; a.len()];
    let mut terms = 0usize;
    for n_fft in SCALES {
        let stft = magnitude_stft(n_fft);
        // A full-scale sine's peak magnitude with this window is n_fft / 4.
        let floor = LOG_FLOOR * n_fft as f64 / 4.0;
        for channel in 0..first.channels.len() {
            if !stft.accepts(first.channels[channel].len()) {
                continue;
            }
            let spectra = |clips: &[&Audio]| -> Vec<Spectra> {
                clips
                    .iter()
                    .map(|c| Spectra::of(&stft, &c.channels[channel], floor))
                    .collect()
            };
            let (of_a, of_b) = (spectra(a), spectra(b));
            for (x, row) in of_a.iter().zip(&mut total) {
                for (y, cell) in of_b.iter().zip(row.iter_mut()) {
                    let (mut difference, mut sum, mut log_difference) = (0.0, 0.0, 0.0);
                    for i in 0..x.magnitude.len() {
                        let (n, m) = (x.magnitude[i], y.magnitude[i]);
                        difference += (n - m).abs();
                        sum += n + m;
                        log_difference += (x.log[i] - y.log[i]).abs();
                    }
                    let relative = if sum > 0.0 { difference / sum } else { 0.0 };
                    *cell += relative + log_difference / x.magnitude.len() as f64;
                }
            }
            terms += 1;
        }
    }
    if terms == 0 {
        return Err(FeatureError::Input(format!(
            "clips of {} samples are too short for a spectral distance",
            first.len()
        )));
    }
    for cell in total.iter_mut().flatten() {
        *cell /= terms as f64;
    }
    Ok(total)
}

/// The mean absolute difference between two clips' features in the paper's preset, in dB
/// (each mel band's power floored at [`MEL_FLOOR`]): how different the two sound to the
/// encoder. The clips may be of different rates; each is clipped or padded and resampled as
/// the preset says.
pub fn log_mel_l1_db(a: &Audio, b: &Audio, spec: &TaskSpec) -> Result<f64, FeatureError> {
    log_mel_l1_db_between(&log_mel(a, spec)?, &log_mel(b, spec)?)
}

/// A clip's features in the paper's preset, in dB (each mel band's power floored at
/// [`MEL_FLOOR`]), for [`log_mel_l1_db_between`].
pub fn log_mel(audio: &Audio, spec: &TaskSpec) -> Result<Vec<f64>, FeatureError> {
    let features = Extractor::new(&Preset::paper(), spec, audio.sample_rate).extract(audio)?;
    Ok(features
        .iter()
        .map(|&v| 10.0 * f64::from(v).max(MEL_FLOOR).log10())
        .collect())
}

/// [`log_mel_l1_db`] of two clips' [`log_mel`] features.
pub fn log_mel_l1_db_between(a: &[f64], b: &[f64]) -> Result<f64, FeatureError> {
    if a.len() != b.len() {
        return Err(FeatureError::Input(format!(
            "features of {} and {} values",
            a.len(),
            b.len()
        )));
    }
    Ok(a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>() / a.len() as f64)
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

    /// The distances of several clips against several, made together, are each pair's own to
    /// the bit: nothing of one pair's sums leaks into another's.
    #[test]
    fn distances_made_together_are_each_pair_s_own() {
        let clips: Vec<Audio> = [(440.0, 0.5), (880.0, 0.25), (660.0, 0.1)]
            .iter()
            .map(|&(f, a)| tone(f, a, 2))
            .collect();
        let refs: Vec<&Audio> = clips.iter().collect();
        let together = multiscale_distances(&refs[..2], &refs).unwrap();
        for (i, row) in together.iter().enumerate() {
            for (j, d) in row.iter().enumerate() {
                let alone = multiscale_distances(&[refs[i]], &[refs[j]]).unwrap()[0][0];
                assert_eq!(d.to_bits(), alone.to_bits(), "clip {i} against {j}");
            }
        }
        assert_eq!(together[1][1], 0.0);
        assert!(together[0][2] > 0.0);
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
